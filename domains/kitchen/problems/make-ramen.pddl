; Making ramen: the paper's second task. Fill the bowl at the sink, add the ramen, heat it in the
; microwave.
(define (problem make-ramen)
  (:domain kitchen)
  (:objects bowl ramen_pack - item
            microwave table - appliance
            ramen - status)
  (:init
    (on bowl sink)
    (on ramen_pack table)
    (container bowl)
    (provides ramen_pack ramen)
    (has_door microwave) (heater microwave) (supports microwave in)
    (supports table on)
    ; the kitchen's fixtures
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (has_knob stovefire1) (has_knob stovefire2) (has_knob stovefire3) (has_knob stovefire4)
    (supports sink on)
    (supports stovefire1 on) (supports stovefire2 on) (supports stovefire3 on) (supports stovefire4 on)
    (liquid water) (liquid coffee))
  (:goal (and (state bowl water)
              (state bowl ramen)
              (state bowl hot)
              (in bowl microwave)
              (not (state sink_knob tap_on)))))
