; hybrid's Tell-Me-Dave world: the full action set of the Tell-Me-Dave simulator (Misra et al.,
; RSS 2014) for both of its rooms, the kitchen and the living room, written for hybrid in typed,
; standard PDDL after the semantics of the corpus's domainKnowledge.pddl (which is not standard
; PDDL: no types, undeclared constants, `when` inside `when`, overloaded action names).
;
; One schema stands for each family of the original's object-specific actions: `turn ?k` for
; turn_SinkKnob and turn_StoveKnob_1..4, `keep ?x ?t ?rel` for keep_On_Sink, keep_In_Microwave,
; keep_On_StoveFire1..4 and the generic keep, `press_button ?b` for the microwave, fridge, TV
; and remote power buttons, and so on. What each thing is and can do is a static fact of the
; problem (part_of, supports, controls, heats, water_tap, ...), so the same domain serves every
; room; docs/veil500.md maps the corpus's action words to these schemas.
;
; Not domains/kitchen: that domain's schema list is the paper's action group (13 schemas), and
; the learner's paper-size problems must keep their grounded tasks; see docs/veil500.md.

(define (domain tellmedave)
  (:requirements :typing :negative-preconditions :disjunctive-preconditions :equality
                 :existential-preconditions :universal-preconditions :conditional-effects)

  (:types
    agent thing status preposition - object
    item - thing                     ; what the robot can grasp
    substance channel - status)      ; what pours and squeezes carry; the TV's channels

  (:constants
    robot - agent
    on in - preposition
    water coffee coke energydrink canadadry icecream chocolate vanilla salt ramen egg chips - substance
    channel1 channel2 channel3 channel4 channel5 channel6 - channel
    switched_on open hot volume cd scoops_left fork spoon - status)

  (:predicates
    ; fluents
    (near ?a - agent ?t - thing)
    (on ?x - item ?t - thing)
    (in ?x - item ?t - thing)
    (grasping ?a - agent ?x - thing)     ; only items are ever grasped
    (state ?t - thing ?v - status)        ; (state kettle water), (state stoveknob_2 switched_on)
    ; static facts: what each thing is and can do
    (part_of ?part - thing ?whole - thing)      ; a burner, knob, button or door of a fixture
    (supports ?t - thing ?rel - preposition)    ; things can be kept on / in it
    (has_door ?t - thing)                       ; reached through a door (fridge, microwave)
    (closes ?door - thing ?t - thing)           ; this door (or lid) closes that thing
    (openable ?t - thing)
    (turnable ?k - thing)                       ; a knob
    (controls ?switch - thing ?t - thing)       ; a knob or button and what it works
    (heats ?t - thing)                          ; a burner: heats what stands on it when lit
    (heats_inside ?t - thing)                   ; a microwave: heats what is in it, door shut
    (water_tap ?t - thing)                      ; the sink: fills what stands on it when running
    (dispenses_water ?t - thing)                ; the fridge: fills what the robot holds
    (power_button ?b - thing)
    (channel_up_button ?b - thing)
    (channel_down_button ?b - thing)
    (volume_up_button ?b - thing)
    (volume_down_button ?b - thing)
    (mute_button ?b - thing)
    (next_channel ?c - channel ?d - channel)
    (provides ?x - item ?v - substance)         ; an ingredient: salt, a ramen pack, an egg
    (goes_in ?x - item)                         ; an ingredient that ends up in the dish
    (squeezable ?x - item)
    (cutlery ?x - item ?v - status))            ; a fork or spoon, and the status it gives a dish

  ; Go to a thing: the robot is then near it, and near the fixture it is part of (a burner's
  ; stove). As in domainKnowledge.pddl, there is no precondition and the robot stays near what it
  ; was near before: the original's moveto negates (Near ?o ?other), not (Near Robot ?other),
  ; and the corpus's sequences rely on it (docs/veil500.md).
  (:action move_to
    :parameters (?t - thing)
    :precondition (and)
    :effect (and (near robot ?t)
                 (forall (?w - thing) (when (part_of ?t ?w) (near robot ?w)))))

  ; Pick up an item that is near. As in Tell-Me-Dave, the item leaves whatever it was on or in
  ; (even a closed fridge: the original does not check doors here), and what was on or in it is
  ; no longer so.
  (:action grasp
    :parameters (?x - item)
    :precondition (and (near robot ?x) (not (grasping robot ?x)))
    :effect (and (grasping robot ?x)
                 (forall (?t - thing) (and (not (on ?x ?t)) (not (in ?x ?t))))
                 (forall (?y - item) (and (not (on ?y ?x)) (not (in ?y ?x))))))

  ; Let go of a held item (Tell-Me-Dave does not make it land anywhere).
  (:action release
    :parameters (?x - item)
    :precondition (grasping robot ?x)
    :effect (not (grasping robot ?x)))

  ; Put a held item on or in a thing that is near (a burner is reached from the stove) or held
  ; (a garbage bag): (keep kettle stovefire_2 on). Through a door, one door must be open. Under
  ; a running tap the item fills with water and cools; on a lit burner it gets hot.
  (:action keep
    :parameters (?x - item ?t - thing ?rel - preposition)
    :precondition (and (grasping robot ?x)
                       (not (= ?x ?t))
                       (supports ?t ?rel)
                       (or (near robot ?t)
                           (grasping robot ?t)
                           (exists (?w - thing) (and (part_of ?t ?w) (near robot ?w))))
                       (imply (has_door ?t) (exists (?d - thing) (and (closes ?d ?t) (state ?d open)))))
    :effect (and (not (grasping robot ?x))
                 (when (= ?rel on) (on ?x ?t))
                 (when (= ?rel in) (in ?x ?t))
                 (forall (?k - thing)
                   (when (and (controls ?k ?t) (state ?k switched_on) (water_tap ?t))
                         (and (state ?x water) (not (state ?x hot)))))
                 (forall (?k - thing)
                   (when (and (controls ?k ?t) (state ?k switched_on) (heats ?t)) (state ?x hot)))))

  ; Turn a knob (the sink's, a burner's), reached from its fixture: it toggles. Turning it on
  ; fills what stands on the sink with water, or heats what stands on the burner.
  (:action turn
    :parameters (?k - thing)
    :precondition (and (turnable ?k)
                       (or (near robot ?k) (exists (?w - thing) (and (part_of ?k ?w) (near robot ?w)))))
    :effect (and (when (not (state ?k switched_on)) (state ?k switched_on))
                 (when (state ?k switched_on) (not (state ?k switched_on)))
                 (forall (?t - thing ?x - item)
                   (when (and (not (state ?k switched_on)) (controls ?k ?t) (water_tap ?t) (on ?x ?t))
                         (and (state ?x water) (not (state ?x hot)))))
                 (forall (?t - thing ?x - item)
                   (when (and (not (state ?k switched_on)) (controls ?k ?t) (heats ?t) (on ?x ?t))
                         (state ?x hot)))))

  ; Open a door or a lid (the microwave, a fridge door, a bag of chips) that is near or held.
  ; Opening a door switches off what it closes (the microwave, the fridge's water dispenser).
  (:action open
    :parameters (?t - thing)
    :precondition (and (openable ?t)
                       (not (state ?t open))
                       (or (near robot ?t)
                           (grasping robot ?t)
                           (exists (?w - thing) (and (part_of ?t ?w) (near robot ?w)))))
    :effect (and (state ?t open)
                 (forall (?a - thing) (when (closes ?t ?a) (not (state ?a switched_on))))))

  (:action close
    :parameters (?t - thing)
    :precondition (and (openable ?t)
                       (state ?t open)
                       (or (near robot ?t)
                           (grasping robot ?t)
                           (exists (?w - thing) (and (part_of ?t ?w) (near robot ?w)))))
    :effect (not (state ?t open)))

  ; Buttons are reached from the device they are part of (near it) or on a held remote; each
  ; works what it controls. A power button toggles it: the microwave heats what is in it (door
  ; shut), the fridge's dispenser fills the held items with water, the TV goes on or off.
  (:action press_button
    :parameters (?b - thing)
    :precondition (and (power_button ?b)
                       (or (near robot ?b)
                           (exists (?w - thing) (and (part_of ?b ?w) (or (near robot ?w) (grasping robot ?w))))))
    :effect (forall (?d - thing)
              (and (when (and (controls ?b ?d) (not (state ?d switched_on))) (state ?d switched_on))
                   (when (and (controls ?b ?d) (state ?d switched_on)) (not (state ?d switched_on)))
                   (forall (?x - item)
                     (when (and (controls ?b ?d) (not (state ?d switched_on)) (heats_inside ?d) (in ?x ?d)
                                (not (exists (?door - thing) (and (closes ?door ?d) (state ?door open)))))
                           (state ?x hot)))
                   (forall (?x - item)
                     (when (and (controls ?b ?d) (not (state ?d switched_on)) (dispenses_water ?d)
                                (grasping robot ?x))
                           (state ?x water))))))

  ; The TV's channel buttons step through channels 1..6 (and round), when it is on.
  (:action press_channel_up
    :parameters (?b - thing)
    :precondition (and (channel_up_button ?b)
                       (or (near robot ?b)
                           (exists (?w - thing) (and (part_of ?b ?w) (or (near robot ?w) (grasping robot ?w))))))
    :effect (forall (?d - thing ?c - channel ?n - channel)
              (when (and (controls ?b ?d) (state ?d switched_on) (state ?d ?c) (next_channel ?c ?n))
                    (and (not (state ?d ?c)) (state ?d ?n)))))

  (:action press_channel_down
    :parameters (?b - thing)
    :precondition (and (channel_down_button ?b)
                       (or (near robot ?b)
                           (exists (?w - thing) (and (part_of ?b ?w) (or (near robot ?w) (grasping robot ?w))))))
    :effect (forall (?d - thing ?c - channel ?p - channel)
              (when (and (controls ?b ?d) (state ?d switched_on) (state ?d ?c) (next_channel ?p ?c))
                    (and (not (state ?d ?c)) (state ?d ?p)))))

  ; Volume: up makes the TV audible, down and mute make it quiet, when it is on.
  (:action press_volume_up
    :parameters (?b - thing)
    :precondition (and (volume_up_button ?b)
                       (or (near robot ?b)
                           (exists (?w - thing) (and (part_of ?b ?w) (or (near robot ?w) (grasping robot ?w))))))
    :effect (forall (?d - thing)
              (when (and (controls ?b ?d) (state ?d switched_on)) (state ?d volume))))

  (:action press_volume_down
    :parameters (?b - thing)
    :precondition (and (or (volume_down_button ?b) (mute_button ?b))
                       (or (near robot ?b)
                           (exists (?w - thing) (and (part_of ?b ?w) (or (near robot ?w) (grasping robot ?w))))))
    :effect (forall (?d - thing)
              (when (and (controls ?b ?d) (state ?d switched_on)) (not (state ?d volume)))))

  ; Pour everything out of a held item.
  (:action pour_out
    :parameters (?x - item)
    :precondition (grasping robot ?x)
    :effect (forall (?v - substance) (not (state ?x ?v))))

  ; Pour what one held item carries into another held item (the source keeps its own).
  (:action pour
    :parameters (?from - item ?to - item)
    :precondition (and (grasping robot ?from) (grasping robot ?to) (not (= ?from ?to)))
    :effect (forall (?v - substance) (when (state ?from ?v) (state ?to ?v))))

  ; Add a held ingredient to another held item: salt stays in the hand, a ramen pack or an egg
  ; goes into the dish.
  (:action add
    :parameters (?x - item ?to - item)
    :precondition (and (grasping robot ?x) (grasping robot ?to) (not (= ?x ?to))
                       (exists (?v - substance) (provides ?x ?v)))
    :effect (and (forall (?v - substance) (when (provides ?x ?v) (state ?to ?v)))
                 (when (goes_in ?x) (and (not (grasping robot ?x)) (in ?x ?to)))))

  ; Add the scoop of ice cream a held spoon carries to a dish (the original's add_IceCreamScoop
  ; names Spoon_1).
  (:action add_scoop
    :parameters (?spoon - item ?to - item)
    :precondition (and (grasping robot ?spoon) (cutlery ?spoon spoon) (state ?spoon scoops_left)
                       (not (= ?spoon ?to)))
    :effect (and (state ?to icecream) (not (state ?spoon scoops_left))))

  ; Scoop with one held item (a spoon) from another that has scoops left (the ice cream).
  (:action scoop
    :parameters (?x - item ?from - item)
    :precondition (and (grasping robot ?x) (grasping robot ?from) (not (= ?x ?from))
                       (state ?from scoops_left))
    :effect (state ?x scoops_left))

  ; Squeeze a held bottle (syrup) over another held item: its flavours go there.
  (:action squeeze
    :parameters (?x - item ?to - item)
    :precondition (and (grasping robot ?x) (grasping robot ?to) (not (= ?x ?to)) (squeezable ?x))
    :effect (forall (?v - substance) (when (state ?x ?v) (state ?to ?v))))

  ; Place a held fork or spoon in a dish that is near or held.
  (:action place
    :parameters (?x - item ?to - item)
    :precondition (and (grasping robot ?x) (not (= ?x ?to))
                       (or (near robot ?to) (grasping robot ?to))
                       (exists (?v - status) (cutlery ?x ?v)))
    :effect (and (not (grasping robot ?x))
                 (in ?x ?to)
                 (forall (?v - status) (when (cutlery ?x ?v) (state ?to ?v)))))

  ; Insert a held disc into another held item (the Xbox).
  (:action insert
    :parameters (?x - item ?into - item)
    :precondition (and (grasping robot ?x) (grasping robot ?into) (not (= ?x ?into)) (state ?x cd))
    :effect (and (state ?into cd) (not (grasping robot ?x)) (in ?x ?into)))
)
