(define (problem grasp-demo)
  (:domain grasp)
  (:objects
    hand_1 - hand
    knife_2 - knife
    fork_3 - fork
    plate_4 - plate
    spoon_5 - spoon)
  (:init
    (below fork_3 plate_4)
    (below knife_2 plate_4)
    (below spoon_5 plate_4))
  (:goal (and
    (inside knife_2 plate_4))))
