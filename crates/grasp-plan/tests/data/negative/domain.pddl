; A hand may only grasp when it holds nothing, written as a negative precondition
; (not (busy ?h)) instead of a positive (free ?h) fact; the goal has negative literals too.
(define (domain tidy-negative)
  (:requirements :strips :typing :negative-preconditions)
  (:types
    hand - agent
    cup plate - movable
    table tray - static)
  (:predicates
    (busy ?h - hand)
    (holding ?h - hand ?o - movable)
    (on ?o - movable ?s - static)
    (dirty ?o - movable))
  (:action grasp
    :parameters (?h - hand ?o - movable ?s - static)
    :precondition (and (on ?o ?s) (not (busy ?h)))
    :effect (and (holding ?h ?o) (busy ?h) (not (on ?o ?s))))
  (:action release
    :parameters (?h - hand ?o - movable ?s - static)
    :precondition (and (holding ?h ?o) (not (dirty ?o)))
    :effect (and (on ?o ?s) (not (busy ?h)) (not (holding ?h ?o))))
  (:action wipe
    :parameters (?h - hand ?o - movable)
    :precondition (and (holding ?h ?o) (dirty ?o))
    :effect (not (dirty ?o))))
