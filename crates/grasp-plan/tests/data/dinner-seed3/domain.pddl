(define (domain grasp)
  (:requirements :strips :typing :negative-preconditions)
  (:types
    agent movable static - object
    fork knife spoon - movable
    hand - agent
    plate - static)
  (:predicates
    (below ?x0 - object ?x1 - object)
    (inside ?x0 - object ?x1 - object)
    (left_of ?x0 - object ?x1 - object))
  (:action holding_knife_left_of_plate
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (below ?o ?plate)
    :effect (and
      (left_of ?o ?plate)
      (not (below ?o ?plate))))
  (:action holding_knife_inside_plate
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (left_of ?o ?plate)
    :effect (and
      (inside ?o ?plate)
      (not (left_of ?o ?plate))))
  (:action holding_fork_left_of_plate
    :parameters (?a - hand ?o - fork ?plate - plate)
    :precondition (below ?o ?plate)
    :effect (and
      (left_of ?o ?plate)
      (not (below ?o ?plate))))
  (:action holding_spoon_left_of_plate
    :parameters (?a - hand ?o - spoon ?plate - plate)
    :precondition (below ?o ?plate)
    :effect (and
      (left_of ?o ?plate)
      (not (below ?o ?plate))))
  (:action holding_knife_left_of_plate_2
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (inside ?o ?plate)
    :effect (and
      (left_of ?o ?plate)
      (not (inside ?o ?plate))))
)
