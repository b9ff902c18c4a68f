(define (problem clear-the-table)
  (:domain kitchen)
  (:objects
    hand_1 - hand
    cup_1 cup_2 - cup
    bowl_1 - bowl
    shelf_1 - shelf
    table_1 - table
    sink_1 - sink)
  (:init
    (free hand_1)
    (at cup_1 table_1)
    (at cup_2 table_1)
    (at bowl_1 table_1))
  (:goal (and
    (at cup_1 sink_1)
    (at cup_2 shelf_1)
    (at bowl_1 sink_1))))
