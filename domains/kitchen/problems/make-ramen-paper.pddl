; Making ramen at the paper's size: only what the task needs takes part (the robot, a bowl, a ramen
; pack on a table, the sink and its knob, a microwave). The stove and its burners are constants of
; the domain, so they exist, but here nothing can stand on them and no burner has a knob.
(define (problem make-ramen-paper)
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
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (supports sink on)
    (liquid water))
  (:goal (and (state bowl water)
              (state bowl ramen)
              (state bowl hot)
              (in bowl microwave)
              (not (state sink_knob tap_on)))))
