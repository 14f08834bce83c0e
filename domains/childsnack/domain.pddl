; Childsnack: make sandwiches in the kitchen, put them on trays, carry the trays to the tables and
; serve every waiting child; children allergic to gluten get gluten-free sandwiches only.
; Formulation: the STRIPS childsnack of IPC 2014 (make-sandwich with and without gluten, put-on-tray,
; serve with and without gluten, move-tray), typed, with hyphenated names and a tray moving only
; to another place.
(define (domain childsnack)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types child bread-portion content-portion sandwich tray place)
  (:constants kitchen - place)
  (:predicates (at-kitchen-bread ?b - bread-portion)
               (at-kitchen-content ?c - content-portion)
               (at-kitchen-sandwich ?s - sandwich)
               (no-gluten-bread ?b - bread-portion)
               (no-gluten-content ?c - content-portion)
               (ontray ?s - sandwich ?t - tray)
               (no-gluten-sandwich ?s - sandwich)
               (allergic-gluten ?c - child)
               (not-allergic-gluten ?c - child)
               (served ?c - child)
               (waiting ?c - child ?p - place)
               (at ?t - tray ?p - place)
               (notexist ?s - sandwich))

  (:action make-sandwich-no-gluten
    :parameters (?s - sandwich ?b - bread-portion ?c - content-portion)
    :precondition (and (at-kitchen-bread ?b) (at-kitchen-content ?c)
                       (no-gluten-bread ?b) (no-gluten-content ?c) (notexist ?s))
    :effect (and (not (at-kitchen-bread ?b)) (not (at-kitchen-content ?c))
                 (at-kitchen-sandwich ?s) (no-gluten-sandwich ?s) (not (notexist ?s))))

  (:action make-sandwich
    :parameters (?s - sandwich ?b - bread-portion ?c - content-portion)
    :precondition (and (at-kitchen-bread ?b) (at-kitchen-content ?c) (notexist ?s))
    :effect (and (not (at-kitchen-bread ?b)) (not (at-kitchen-content ?c))
                 (at-kitchen-sandwich ?s) (not (notexist ?s))))

  (:action put-on-tray
    :parameters (?s - sandwich ?t - tray)
    :precondition (and (at-kitchen-sandwich ?s) (at ?t kitchen))
    :effect (and (not (at-kitchen-sandwich ?s)) (ontray ?s ?t)))

  (:action serve-sandwich-no-gluten
    :parameters (?s - sandwich ?c - child ?t - tray ?p - place)
    :precondition (and (allergic-gluten ?c) (ontray ?s ?t) (waiting ?c ?p)
                       (no-gluten-sandwich ?s) (at ?t ?p))
    :effect (and (not (ontray ?s ?t)) (served ?c)))

  (:action serve-sandwich
    :parameters (?s - sandwich ?c - child ?t - tray ?p - place)
    :precondition (and (not-allergic-gluten ?c) (waiting ?c ?p) (ontray ?s ?t) (at ?t ?p))
    :effect (and (not (ontray ?s ?t)) (served ?c)))

  (:action move-tray
    :parameters (?t - tray ?from - place ?to - place)
    :precondition (and (at ?t ?from) (not (= ?from ?to)))
    :effect (and (not (at ?t ?from)) (at ?t ?to))))
