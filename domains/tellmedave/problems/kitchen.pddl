; A small Tell-Me-Dave kitchen written for hybrid (not one of the corpus's rooms): the sink and its
; knob, a stove with one burner and its knob, a fridge with a door, and the items the kitchen
; objectives use (they start on no surface, as an item Tell-Me-Dave's release lets go of). The imported VEIL-500 rooms (`hybrid veil500 import`) state the same kinds of facts for
; 36 to 41 objects. Small on purpose: the cross-check against unified-planning grounds it in tests.
(define (problem kitchen)
  (:domain tellmedave)
  (:objects sink stove stovefire_1 sinkknob stoveknob_1 fridge fridgeleftdoor - thing
            kettle mug_1 bowl_1 spoon_1 icecream_1 ramen_1 boiledegg_1 - item)
  (:init
    (in icecream_1 fridge) (in boiledegg_1 fridge)
    (state mug_1 coffee) (state icecream_1 scoops_left)
    ; the sink and the stove
    (part_of sinkknob sink) (turnable sinkknob) (controls sinkknob sink) (water_tap sink)
    (supports sink on)
    (part_of stovefire_1 stove) (part_of stoveknob_1 stove) (turnable stoveknob_1)
    (controls stoveknob_1 stovefire_1) (heats stovefire_1) (supports stovefire_1 on)
    ; the fridge
    (part_of fridgeleftdoor fridge) (has_door fridge) (closes fridgeleftdoor fridge)
    (openable fridgeleftdoor) (supports fridge in)
    ; ingredients
    (provides ramen_1 ramen) (goes_in ramen_1) (provides boiledegg_1 egg) (goes_in boiledegg_1)
    (cutlery spoon_1 spoon))
  (:goal (and (state kettle water) (state kettle hot))))
