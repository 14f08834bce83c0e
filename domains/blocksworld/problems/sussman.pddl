; The Sussman anomaly: c on a, b on the table; the goal a on b on c.
(define (problem sussman)
  (:domain blocksworld)
  (:objects a b c - block)
  (:init (ontable a) (ontable b) (on c a) (clear b) (clear c) (handempty))
  (:goal (and (on a b) (on b c))))
