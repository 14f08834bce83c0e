; Making breakfast (a VEIL-500 kitchen objective): cereal and milk in a bowl on the table, the
; fridge shut again.
(define (problem make-breakfast)
  (:domain kitchen)
  (:objects bowl cereal_box milk_carton - item
            fridge table counter - appliance
            milk cereal - status)
  (:init
    (on bowl counter)
    (on cereal_box counter)
    (in milk_carton fridge)
    (container bowl) (container milk_carton)
    (state milk_carton milk)
    (provides cereal_box cereal)
    (liquid milk)
    (has_door fridge) (supports fridge in)
    (supports table on) (supports counter on)
    ; the kitchen's fixtures
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (has_knob stovefire1) (has_knob stovefire2) (has_knob stovefire3) (has_knob stovefire4)
    (supports sink on)
    (supports stovefire1 on) (supports stovefire2 on) (supports stovefire3 on) (supports stovefire4 on)
    (liquid water) (liquid coffee))
  (:goal (and (state bowl milk)
              (state bowl cereal)
              (on bowl table)
              (not (state fridge door_open)))))
