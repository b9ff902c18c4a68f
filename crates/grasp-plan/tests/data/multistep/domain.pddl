; One hand moves objects between places; it must pick each object up before putting it
; down, so every relocation takes two steps and the hand is a shared resource.
(define (domain kitchen)
  (:requirements :strips :typing)
  (:types
    hand - agent
    cup bowl - movable
    shelf table sink - place)
  (:predicates
    (free ?h - hand)
    (holding ?h - hand ?o - movable)
    (at ?o - movable ?p - place))
  (:action pick
    :parameters (?h - hand ?o - movable ?p - place)
    :precondition (and (free ?h) (at ?o ?p))
    :effect (and (holding ?h ?o) (not (free ?h)) (not (at ?o ?p))))
  (:action put
    :parameters (?h - hand ?o - movable ?p - place)
    :precondition (holding ?h ?o)
    :effect (and (at ?o ?p) (free ?h) (not (holding ?h ?o)))))
