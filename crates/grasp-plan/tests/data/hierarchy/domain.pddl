; A four-level type hierarchy: schemas take parameters of intermediate types (utensil,
; container, movable, static) and must be instantiated with objects of the leaf types.
; A constant of the domain is used by an action.
(define (domain hierarchy)
  (:requirements :strips :typing)
  (:types
    movable static - thing
    utensil container - movable
    fork knife - utensil
    cup bowl - container
    table shelf - static
    hand - agent)
  (:constants
    drawer_1 - static)
  (:predicates
    (on ?m - movable ?s - static)
    (in ?u - utensil ?c - container)
    (stored ?m - movable))
  (:action move
    :parameters (?h - hand ?m - movable ?from - static ?to - static)
    :precondition (on ?m ?from)
    :effect (and (on ?m ?to) (not (on ?m ?from))))
  (:action drop_into
    :parameters (?h - hand ?u - utensil ?c - container ?s - static)
    :precondition (and (on ?u ?s) (on ?c ?s))
    :effect (and (in ?u ?c) (not (on ?u ?s))))
  (:action store
    :parameters (?h - hand ?c - container)
    :precondition (on ?c drawer_1)
    :effect (stored ?c)))
