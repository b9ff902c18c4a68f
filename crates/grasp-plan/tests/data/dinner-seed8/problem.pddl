(define (problem grasp-demo)
  (:domain grasp)
  (:objects
    spoon_1 - spoon
    plate_2 - plate
    fork_3 - fork
    knife_4 - knife
    hand_5 - hand)
  (:init
    (below fork_3 plate_2)
    (below knife_4 plate_2)
    (below spoon_1 plate_2))
  (:goal (and
    (inside fork_3 plate_2)
    (left_of knife_4 plate_2)
    (left_of spoon_1 plate_2))))
