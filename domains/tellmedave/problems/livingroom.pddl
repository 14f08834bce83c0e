; A small Tell-Me-Dave living room written for hybrid (not one of the corpus's rooms): a TV with
; two of its buttons, an Xbox and a disc, a loveseat, a coffee table, a garbage bin and what the
; living-room objectives move around. Small on purpose: the
; cross-check against unified-planning grounds it in tests.
(define (problem livingroom)
  (:domain tellmedave)
  (:objects loveseat_1 coffeetable_1 tv_1 tv_1powerbutton tv_1volumeupbutton - thing
            xbox_1 cd_1 book_1 beer_1 bagofchips_1 bowl_1 garbagebin_1 - item)
  (:init
    (on xbox_1 coffeetable_1) (on cd_1 coffeetable_1) (on book_1 loveseat_1) (on beer_1 loveseat_1)
    (on bowl_1 coffeetable_1)
    (state tv_1 channel3) (state cd_1 cd) (state bagofchips_1 chips)
    (supports loveseat_1 on) (supports coffeetable_1 on) (supports garbagebin_1 on) (supports garbagebin_1 in)
    (openable bagofchips_1)
    ; the TV
    (part_of tv_1powerbutton tv_1) (power_button tv_1powerbutton) (controls tv_1powerbutton tv_1)
    (part_of tv_1volumeupbutton tv_1) (volume_up_button tv_1volumeupbutton) (controls tv_1volumeupbutton tv_1)
    (next_channel channel1 channel2) (next_channel channel2 channel3) (next_channel channel3 channel4)
    (next_channel channel4 channel5) (next_channel channel5 channel6) (next_channel channel6 channel1))
  (:goal (and (state tv_1 switched_on) (state xbox_1 cd))))
