; Boiling water: the paper's first task (Table 1). The kettle stands on the sink; the goal is the
; state that the annotated minimal sequence ends in, with the tap turned off again.
(define (problem boil-water)
  (:domain kitchen)
  (:objects kettle - item)
  (:init
    (on kettle sink)
    (container kettle)
    ; the kitchen's fixtures
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (has_knob stovefire1) (has_knob stovefire2) (has_knob stovefire3) (has_knob stovefire4)
    (supports sink on)
    (supports stovefire1 on) (supports stovefire2 on) (supports stovefire3 on) (supports stovefire4 on)
    (liquid water) (liquid coffee))
  (:goal (and (state kettle water)
              (on kettle stovefire2)
              (state stove stovefire2)
              (near robot stove)
              (not (state sink_knob tap_on)))))
