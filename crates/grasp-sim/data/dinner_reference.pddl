; The true action model of the simulated dinner table, in the terms grasp learns:
; a hand (agent) picks any movable object (fork, knife or spoon) wherever it lies
; (below the plate in the loading area, left of, right of or inside the plate) and
; places it left of, right of or inside the plate, somewhere else than it was. One
; action per destination, lifted to the object's kind (`?o - movable`, the classes
; its subtypes): the place it goes to must not hold yet, it holds after, and the
; other three places do not. Used by `grasp eval --reference` and `grasp bench
; models` to score learned domains; schemas are matched by their trigger and
; effects, not by name.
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
  (:action holding_left_of
    ; trigger: (holding ?a ?o)
    :parameters (?a - hand ?o - movable ?plate - plate)
    :precondition (not (left_of ?o ?plate))
    :effect (and (left_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (right_of ?o ?plate))))
  (:action holding_right_of
    ; trigger: (holding ?a ?o)
    :parameters (?a - hand ?o - movable ?plate - plate)
    :precondition (not (right_of ?o ?plate))
    :effect (and (right_of ?o ?plate) (not (below ?o ?plate)) (not (inside ?o ?plate)) (not (left_of ?o ?plate))))
  (:action holding_inside
    ; trigger: (holding ?a ?o)
    :parameters (?a - hand ?o - movable ?plate - plate)
    :precondition (not (inside ?o ?plate))
    :effect (and (inside ?o ?plate) (not (below ?o ?plate)) (not (left_of ?o ?plate)) (not (right_of ?o ?plate))))
)
