; A truck on weighted roads: action costs (total-cost, a static cost function, constant costs).
; The shortest plan and the cheapest plan differ.
(define (domain roads)
  (:requirements :strips :typing :action-costs)
  (:types place package truck)
  (:predicates (road ?from ?to - place) (at ?t - truck ?p - place)
               (in ?k - package ?p - place) (carried ?k - package ?t - truck))
  (:functions (total-cost) - number (road-length ?from ?to - place) - number)
  (:action drive
    :parameters (?t - truck ?from ?to - place)
    :precondition (and (at ?t ?from) (road ?from ?to))
    :effect (and (not (at ?t ?from)) (at ?t ?to) (increase (total-cost) (road-length ?from ?to))))
  (:action load
    :parameters (?k - package ?t - truck ?p - place)
    :precondition (and (at ?t ?p) (in ?k ?p))
    :effect (and (not (in ?k ?p)) (carried ?k ?t) (increase (total-cost) 2)))
  (:action unload
    :parameters (?k - package ?t - truck ?p - place)
    :precondition (and (at ?t ?p) (carried ?k ?t))
    :effect (and (not (carried ?k ?t)) (in ?k ?p) (increase (total-cost) 1))))
