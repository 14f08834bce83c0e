; Visitall: a robot on a grid of cells must visit every cell.
; Formulation: the STRIPS visitall of IPC 2011 (one move action over a static connected relation), typed.
(define (domain visitall)
  (:requirements :strips :typing)
  (:types place)
  (:predicates (connected ?from - place ?to - place)
               (at-robot ?p - place)
               (visited ?p - place))

  (:action move
    :parameters (?from - place ?to - place)
    :precondition (and (at-robot ?from) (connected ?from ?to))
    :effect (and (at-robot ?to) (visited ?to) (not (at-robot ?from)))))
