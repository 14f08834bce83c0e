; Courier: a bag carried between places takes its contents along (a conditional effect over
; everything in it). Parcels go in and out of the bag; the bag cannot carry what is already at
; the destination. Exercises typing, negative preconditions, equality, forall and when.
(define (domain courier)
  (:requirements :typing :negative-preconditions :equality :conditional-effects)
  (:types place parcel)
  (:predicates (bag-at ?p - place)
               (at ?x - parcel ?p - place)
               (in-bag ?x - parcel))

  (:action carry
    :parameters (?from - place ?to - place)
    :precondition (and (bag-at ?from) (not (= ?from ?to)))
    :effect (and (bag-at ?to) (not (bag-at ?from))
                 (forall (?x - parcel)
                   (when (in-bag ?x) (and (at ?x ?to) (not (at ?x ?from)))))))

  (:action put-in
    :parameters (?x - parcel ?p - place)
    :precondition (and (at ?x ?p) (bag-at ?p) (not (in-bag ?x)))
    :effect (in-bag ?x))

  (:action take-out
    :parameters (?x - parcel)
    :precondition (in-bag ?x)
    :effect (not (in-bag ?x))))
