; Making affogato (a VEIL-500 kitchen objective): coffee from the machine poured over ice cream
; taken from the fridge, fridge shut again.
(define (problem make-affogato)
  (:domain kitchen)
  (:objects cup icecream_tub - item
            fridge coffee_machine counter - appliance
            icecream - status)
  (:init
    (on cup counter)
    (in icecream_tub fridge)
    (container cup)
    (provides icecream_tub icecream)
    (has_door fridge) (supports fridge in)
    (brewer coffee_machine) (supports coffee_machine on)
    (supports counter on)
    ; the kitchen's fixtures
    (part_of sink_knob sink)
    (part_of stovefire1 stove) (part_of stovefire2 stove) (part_of stovefire3 stove) (part_of stovefire4 stove)
    (has_knob stovefire1) (has_knob stovefire2) (has_knob stovefire3) (has_knob stovefire4)
    (supports sink on)
    (supports stovefire1 on) (supports stovefire2 on) (supports stovefire3 on) (supports stovefire4 on)
    (liquid water) (liquid coffee))
  (:goal (and (state cup coffee)
              (state cup icecream)
              (not (state fridge door_open)))))
