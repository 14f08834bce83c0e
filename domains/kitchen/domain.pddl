; hybrid's kitchen: a typed PDDL domain written for hybrid, following the semantics of the
; Tell-Me-Dave kitchen simulator (Misra et al., RSS 2014) as used by Zamani et al. (2018).
; Names follow the paper's Table 1 (move_to, grasp, keep, turn_sink_knob, turn_stove_fire2);
; docs/kitchen.md maps them to the paper's and to Tell-Me-Dave's.
;
; The robot is near at most one thing at a time and can hold several items. Fixtures that every
; kitchen has (sink, its knob, a stove with four burners) are domain constants; problems add
; appliances (microwave, fridge, table, ...) and items, and list the static facts that say what
; each fixture can do.

(define (domain kitchen)
  (:requirements :typing :negative-preconditions :disjunctive-preconditions :equality
                 :existential-preconditions :universal-preconditions :conditional-effects)

  (:types
    agent thing status preposition - object
    item fixture - thing
    appliance burner control - fixture)

  (:constants
    robot - agent
    sink stove - appliance
    sink_knob - control
    stovefire1 stovefire2 stovefire3 stovefire4 - burner
    on in - preposition
    water tap_on door_open hot coffee - status)

  (:predicates
    ; fluents: the paper's four relations, plus in
    (near ?a - agent ?t - thing)
    (on ?x - item ?t - thing)
    (in ?x - item ?t - thing)
    (grasping ?a - agent ?x - thing)
    (state ?t - thing ?v - object)        ; (state kettle water), (state stove stovefire2)
    ; static facts: what each thing is and can do
    (part_of ?part - thing ?whole - fixture)
    (supports ?t - thing ?rel - preposition)
    (container ?x - item)
    (has_door ?t - thing)
    (has_knob ?b - burner)                ; the stove has a knob for this burner
    (heater ?a - appliance)
    (brewer ?a - appliance)
    (liquid ?v - status)
    (provides ?x - item ?v - status))

  ; Go to a thing; the robot is then near it and nothing else. Parts (a burner, the sink knob)
  ; are reached by going to their whole.
  (:action move_to
    :parameters (?t - thing)
    :precondition (and (not (near robot ?t))
                       (not (grasping robot ?t))
                       (forall (?w - fixture) (not (part_of ?t ?w))))
    :effect (and (near robot ?t)
                 (forall (?other - thing)
                   (when (not (= ?other ?t)) (not (near robot ?other))))))

  ; Pick up an item that is near and not shut away behind a closed door.
  (:action grasp
    :parameters (?x - item)
    :precondition (and (near robot ?x)
                       (not (grasping robot ?x))
                       (not (exists (?a - appliance)
                              (and (in ?x ?a) (has_door ?a) (not (state ?a door_open))))))
    :effect (and (grasping robot ?x)
                 (not (near robot ?x))
                 (forall (?t - thing) (and (not (on ?x ?t)) (not (in ?x ?t))))))

  ; Put a held item on or in a thing: (keep kettle stovefire2 on). A burner is reached from the
  ; stove; an appliance with a door must be open. Under a running tap a container fills with
  ; water; on a lit burner an item gets hot.
  (:action keep
    :parameters (?x - item ?t - thing ?rel - preposition)
    :precondition (and (grasping robot ?x)
                       (supports ?t ?rel)
                       (or (near robot ?t)
                           (exists (?w - fixture) (and (part_of ?t ?w) (near robot ?w))))
                       (imply (has_door ?t) (state ?t door_open)))
    :effect (and (not (grasping robot ?x))
                 (when (= ?rel on) (on ?x ?t))
                 (when (= ?rel in) (in ?x ?t))
                 (when (and (= ?t sink) (state sink_knob tap_on) (container ?x)) (state ?x water))
                 (forall (?b - burner)
                   (when (and (= ?t ?b) (state stove ?b)) (state ?x hot)))))

  ; The sink knob toggles the tap; turning it on fills the containers standing on the sink.
  (:action turn_sink_knob
    :parameters ()
    :precondition (near robot sink)
    :effect (and (when (not (state sink_knob tap_on)) (state sink_knob tap_on))
                 (when (state sink_knob tap_on) (not (state sink_knob tap_on)))
                 (forall (?x - item)
                   (when (and (not (state sink_knob tap_on)) (on ?x sink) (container ?x))
                         (state ?x water)))))

  ; Each stove knob toggles its burner (the problem says which burners have a knob); lighting
  ; it heats what stands on it.
  (:action turn_stove_fire1
    :parameters ()
    :precondition (and (near robot stove) (has_knob stovefire1))
    :effect (and (when (not (state stove stovefire1)) (state stove stovefire1))
                 (when (state stove stovefire1) (not (state stove stovefire1)))
                 (forall (?x - item)
                   (when (and (not (state stove stovefire1)) (on ?x stovefire1)) (state ?x hot)))))

  (:action turn_stove_fire2
    :parameters ()
    :precondition (and (near robot stove) (has_knob stovefire2))
    :effect (and (when (not (state stove stovefire2)) (state stove stovefire2))
                 (when (state stove stovefire2) (not (state stove stovefire2)))
                 (forall (?x - item)
                   (when (and (not (state stove stovefire2)) (on ?x stovefire2)) (state ?x hot)))))

  (:action turn_stove_fire3
    :parameters ()
    :precondition (and (near robot stove) (has_knob stovefire3))
    :effect (and (when (not (state stove stovefire3)) (state stove stovefire3))
                 (when (state stove stovefire3) (not (state stove stovefire3)))
                 (forall (?x - item)
                   (when (and (not (state stove stovefire3)) (on ?x stovefire3)) (state ?x hot)))))

  (:action turn_stove_fire4
    :parameters ()
    :precondition (and (near robot stove) (has_knob stovefire4))
    :effect (and (when (not (state stove stovefire4)) (state stove stovefire4))
                 (when (state stove stovefire4) (not (state stove stovefire4)))
                 (forall (?x - item)
                   (when (and (not (state stove stovefire4)) (on ?x stovefire4)) (state ?x hot)))))

  (:action open
    :parameters (?a - appliance)
    :precondition (and (near robot ?a) (has_door ?a) (not (state ?a door_open)))
    :effect (state ?a door_open))

  (:action close
    :parameters (?a - appliance)
    :precondition (and (near robot ?a) (state ?a door_open))
    :effect (not (state ?a door_open)))

  ; A microwave (heater) heats what is in it with the door shut; a coffee machine (brewer)
  ; fills the container standing on it with coffee.
  (:action press_button
    :parameters (?a - appliance)
    :precondition (and (near robot ?a) (or (heater ?a) (brewer ?a)))
    :effect (and (forall (?x - item)
                   (when (and (heater ?a) (in ?x ?a) (not (state ?a door_open))) (state ?x hot)))
                 (forall (?x - item)
                   (when (and (brewer ?a) (on ?x ?a) (container ?x)) (state ?x coffee)))))

  ; Pour the liquids of one held item into another held container (the source keeps its own).
  (:action pour
    :parameters (?from - item ?to - item)
    :precondition (and (grasping robot ?from) (grasping robot ?to) (not (= ?from ?to)) (container ?to)
                       (exists (?v - status) (and (liquid ?v) (state ?from ?v))))
    :effect (forall (?v - status)
              (when (and (liquid ?v) (state ?from ?v)) (state ?to ?v))))

  ; Add a held ingredient (ramen, ice cream, cereal) to a held container; it ends up in it.
  (:action add
    :parameters (?x - item ?to - item)
    :precondition (and (grasping robot ?x) (grasping robot ?to) (not (= ?x ?to)) (container ?to)
                       (exists (?v - status) (provides ?x ?v)))
    :effect (and (not (grasping robot ?x))
                 (in ?x ?to)
                 (forall (?v - status) (when (provides ?x ?v) (state ?to ?v)))))
)
