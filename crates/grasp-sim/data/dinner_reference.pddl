; The true action model of the simulated dinner table, in the terms grasp learns:
; a hand (agent) picks fork, knife or spoon wherever it lies (below the plate in the
; loading area, left of, right of or inside the plate) and places it left of, right of
; or inside the plate. One action per object class and destination, named as grasp's
; SAM merging names them (trigger, object class, destination). Used by
; `grasp eval --reference` to score learned domains.
(define (domain dinner-table)
  (:requirements :strips :typing :negative-preconditions)
  (:types
    agent movable static - object
    fork knife spoon - movable
    hand - agent
    plate - static)
  (:predicates
    (below ?x0 - object ?x1 - object)
    (inside ?x0 - object ?x1 - object)
    (left_of ?x0 - object ?x1 - object)
    (right_of ?x0 - object ?x1 - object))
  (:action holding_fork_left_of
    :parameters (?a - hand ?o - fork ?plate - plate)
    :precondition (not (left_of ?o ?plate))
    :effect (and (left_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (right_of ?o ?plate))))
  (:action holding_fork_right_of
    :parameters (?a - hand ?o - fork ?plate - plate)
    :precondition (not (right_of ?o ?plate))
    :effect (and (right_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (left_of ?o ?plate))))
  (:action holding_fork_inside
    :parameters (?a - hand ?o - fork ?plate - plate)
    :precondition (not (inside ?o ?plate))
    :effect (and (inside ?o ?plate) (not (below ?o ?plate)) (not (left_of ?o ?plate)) (not (right_of ?o ?plate))))
  (:action holding_knife_left_of
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (not (left_of ?o ?plate))
    :effect (and (left_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (right_of ?o ?plate))))
  (:action holding_knife_right_of
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (not (right_of ?o ?plate))
    :effect (and (right_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (left_of ?o ?plate))))
  (:action holding_knife_inside
    :parameters (?a - hand ?o - knife ?plate - plate)
    :precondition (not (inside ?o ?plate))
    :effect (and (inside ?o ?plate) (not (below ?o ?plate)) (not (left_of ?o ?plate)) (not (right_of ?o ?plate))))
  (:action holding_spoon_left_of
    :parameters (?a - hand ?o - spoon ?plate - plate)
    :precondition (not (left_of ?o ?plate))
    :effect (and (left_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (right_of ?o ?plate))))
  (:action holding_spoon_right_of
    :parameters (?a - hand ?o - spoon ?plate - plate)
    :precondition (not (right_of ?o ?plate))
    :effect (and (right_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (left_of ?o ?plate))))
  (:action holding_spoon_inside
    :parameters (?a - hand ?o - spoon ?plate - plate)
    :precondition (not (inside ?o ?plate))
    :effect (and (inside ?o ?plate) (not (below ?o ?plate)) (not (left_of ?o ?plate)) (not (right_of ?o ?plate))))
)
