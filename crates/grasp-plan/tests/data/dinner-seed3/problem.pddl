(define (problem grasp-demo)
  (:domain grasp)
  (:objects
    spoon_1 - spoon
    plate_2 - plate
    fork_3 - fork
    hand_4 - hand
    knife_5 - knife)
  (:init
    (below fork_3 plate_2)
    (below knife_5 plate_2)
    (below spoon_1 plate_2))
  (:goal (and
    (left_of fork_3 plate_2)
    (left_of knife_5 plate_2)
    (left_of spoon_1 plate_2))))
