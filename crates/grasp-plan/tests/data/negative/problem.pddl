(define (problem wipe-and-stack)
  (:domain tidy-negative)
  (:objects
    hand_1 - hand
    cup_1 - cup
    plate_1 - plate
    table_1 - table
    tray_1 - tray)
  (:init
    (on cup_1 table_1)
    (on plate_1 table_1)
    (dirty plate_1))
  (:goal (and
    (on cup_1 tray_1)
    (on plate_1 tray_1)
    (not (dirty plate_1))
    (not (busy hand_1))
    (not (on cup_1 table_1)))))
