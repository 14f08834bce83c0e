; Two parcels at the depot, one for each of two shops.
(define (problem two-parcels)
  (:domain courier)
  (:objects depot shop1 shop2 - place p1 p2 - parcel)
  (:init (bag-at depot) (at p1 depot) (at p2 depot))
  (:goal (and (at p1 shop1) (at p2 shop2) (not (in-bag p1)) (not (in-bag p2)))))
