; Three parcels in three places, each to go one place on, and the bag back at the depot.
(define (problem round-trip)
  (:domain courier)
  (:objects depot shop1 shop2 - place p1 p2 p3 - parcel)
  (:init (bag-at depot) (at p1 depot) (at p2 shop1) (at p3 shop2))
  (:goal (and (at p1 shop1) (at p2 shop2) (at p3 depot) (bag-at depot)
              (not (in-bag p1)) (not (in-bag p2)) (not (in-bag p3)))))
