; Boiling water at the paper's size (Zamani et al. 2018, Table 1 and Appendix): only the robot, the
; kettle, the sink, its knob, the stove and burner 2 take part. Burners 1, 3 and 4 are constants of
; the domain, so they exist, but here nothing can stand on them and they have no knob, so no
; action touches them.
(define (problem boil-water-paper)
  (:domain kitchen)
  (:objects kettle - item)
  (:init
    (on kettle sink)
    (container kettle)
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (has_knob stovefire2)
    (supports sink on)
    (supports stovefire2 on)
    (liquid water))
  ; the paper's goal: the state S8 its annotated sequence ends in (Table 1)
  (:goal (and (state kettle water)
              (on kettle stovefire2)
              (state stove stovefire2)
              (near robot stove))))
