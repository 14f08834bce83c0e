; Cleaning the kitchen (a VEIL-500 kitchen objective): rubbish into the bin, the dirty mug into
; the sink.
(define (problem clean-kitchen)
  (:domain kitchen)
  (:objects can wrapper mug - item
            garbage_bin table - appliance)
  (:init
    (on can table)
    (on wrapper table)
    (on mug table)
    (container mug)
    (supports garbage_bin in)
    (supports table on)
    ; the kitchen's fixtures
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (has_knob stovefire1) (has_knob stovefire2) (has_knob stovefire3) (has_knob stovefire4)
    (supports sink on)
    (supports stovefire1 on) (supports stovefire2 on) (supports stovefire3 on) (supports stovefire4 on)
    (liquid water) (liquid coffee))
  (:goal (and (in can garbage_bin)
              (in wrapper garbage_bin)
              (on mug sink))))
