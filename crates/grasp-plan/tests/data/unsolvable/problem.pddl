(define (problem two-boxes)
  (:domain one-key)
  (:objects
    key_1 - key
    box_1 box_2 - box)
  (:init
    (have key_1)
    (closed box_1)
    (closed box_2))
  (:goal (and
    (open box_1)
    (open box_2))))
