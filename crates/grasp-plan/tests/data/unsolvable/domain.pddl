; One key opens one box and is used up: the delete relaxation believes both boxes can be
; opened, so proving this unsolvable takes an exhaustive search, not just the heuristic.
(define (domain one-key)
  (:requirements :strips :typing)
  (:types box key)
  (:predicates
    (have ?k - key)
    (closed ?b - box)
    (open ?b - box))
  (:action unlock
    :parameters (?k - key ?b - box)
    :precondition (and (have ?k) (closed ?b))
    :effect (and (open ?b) (not (closed ?b)) (not (have ?k)))))
