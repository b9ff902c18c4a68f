(define (problem put-away)
  (:domain hierarchy)
  (:objects
    hand_1 - hand
    fork_1 - fork
    knife_1 - knife
    cup_1 - cup
    bowl_1 - bowl
    table_1 - table
    shelf_1 - shelf)
  (:init
    (on fork_1 table_1)
    (on knife_1 shelf_1)
    (on cup_1 table_1)
    (on bowl_1 shelf_1))
  (:goal (and
    (in fork_1 cup_1)
    (in knife_1 cup_1)
    (stored cup_1)
    (on bowl_1 table_1))))
