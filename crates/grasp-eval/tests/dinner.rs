//! The domain scorers on the simulated dinner table (`grasp_sim::dinner`): its reference
//! domain against itself, its 27 transitions, and learned domains that move too much or
//! too little.

use grasp_eval::model_score;
use grasp_eval::transitions::{score, score_against, Transition, WrongMove};
use grasp_plan::parse_domain;
use grasp_sim::dinner;

fn tr(class: &str, from: &str, to: &str) -> Transition {
    Transition {
        class: class.into(),
        from: from.into(),
        to: to.into(),
    }
}

#[test]
fn the_shipped_reference_against_itself_is_perfect() {
    let d = parse_domain(dinner::REFERENCE).unwrap();
    let s = model_score::score(&d, &d).unwrap();
    assert_eq!(s.actions.len(), 3);
    assert_eq!(s.total.fp + s.total.fn_, 0);
}

#[test]
fn the_dinner_table_has_27_transitions() {
    let t = dinner::table_dynamics();
    assert_eq!(t.places, ["below", "left_of", "right_of", "inside"]);
    assert_eq!(t.targets, ["left_of", "right_of", "inside"]);
    let all = t.transitions();
    assert_eq!(all.len(), 27);
    assert!(all.contains(&tr("knife", "below", "inside")));
    assert!(!all.contains(&tr("knife", "inside", "inside")));
    assert!(!all.contains(&tr("knife", "inside", "below")));
}

#[test]
fn the_shipped_reference_allows_exactly_the_true_transitions() {
    let d = parse_domain(dinner::REFERENCE).unwrap();
    let s = score(&d, &dinner::table_dynamics()).unwrap();
    assert_eq!((s.tp, s.fp, s.fn_), (27, 0, 0), "{:?}", s.wrong);
    let m = s.summary();
    assert_eq!((m.precision, m.recall, m.f1), (1.0, 1.0, 1.0));
}

/// The dinner table's frame: types and predicates as grasp learns them.
const HEAD: &str = "(define (domain t) (:requirements :strips :typing :negative-preconditions)
  (:types agent movable static - object fork knife spoon - movable hand - agent plate - static)
  (:predicates (below ?x0 - object ?x1 - object) (inside ?x0 - object ?x1 - object)
    (left_of ?x0 - object ?x1 - object) (right_of ?x0 - object ?x1 - object))";

#[test]
fn a_missing_delete_leaves_the_object_in_two_places() {
    // One schema, knife only, to inside: from below only (positive precondition),
    // deleting below. Then the same without the delete.
    let good = format!(
        "{HEAD} (:action put_in :parameters (?a - hand ?o - knife ?p - plate)
           :precondition (below ?o ?p) :effect (and (inside ?o ?p) (not (below ?o ?p)))))"
    );
    let s = score(&parse_domain(&good).unwrap(), &dinner::table_dynamics()).unwrap();
    assert_eq!(s.allowed, [tr("knife", "below", "inside")]);
    assert_eq!((s.tp, s.fp, s.fn_), (1, 0, 26));
    let bad = good.replace("(and (inside ?o ?p) (not (below ?o ?p)))", "(inside ?o ?p)");
    let s = score(&parse_domain(&bad).unwrap(), &dinner::table_dynamics()).unwrap();
    assert_eq!((s.tp, s.fp, s.fn_), (0, 1, 27));
    assert_eq!(
        s.wrong,
        [WrongMove {
            class: "knife".into(),
            from: "below".into(),
            after: vec!["below".into(), "inside".into()],
            action: "(put_in hand_4 knife_2 plate_5)".into(),
        }]
    );
    let m = s.summary();
    assert_eq!((m.precision, m.recall, m.f1), (0.0, 0.0, 0.0));
}

#[test]
fn no_precondition_moves_from_everywhere_and_in_place() {
    // No precondition, deletes of all other places: from below, left, right the
    // spoon goes inside (3 TP); from inside it stays inside (from == to: 1 FP).
    let d = format!(
        "{HEAD} (:action in :parameters (?o - spoon ?p - plate) :precondition (and)
           :effect (and (inside ?o ?p) (not (below ?o ?p)) (not (left_of ?o ?p))
             (not (right_of ?o ?p)))))"
    );
    let s = score(&parse_domain(&d).unwrap(), &dinner::table_dynamics()).unwrap();
    assert_eq!(
        s.allowed,
        [
            tr("spoon", "below", "inside"),
            tr("spoon", "left_of", "inside"),
            tr("spoon", "right_of", "inside")
        ]
    );
    assert_eq!(s.fp, 1);
    assert_eq!(s.wrong[0].from, "inside");
    assert_eq!(s.wrong[0].after, ["inside"]);
    let m = s.summary();
    assert!((m.precision - 0.75).abs() < 1e-12);
    assert!((m.recall - 3.0 / 27.0).abs() < 1e-12);
    let f1 = 2.0 * 0.75 * (3.0 / 27.0) / (0.75 + 3.0 / 27.0);
    assert!((m.f1 - f1).abs() < 1e-12);
}

#[test]
fn kind_level_lifting_moves_every_class() {
    // `?o - movable` with a negative precondition, no agent parameter: every class,
    // from each of the three other places, to the left: 9 TP, no FP.
    let d = format!(
        "{HEAD} (:action left :parameters (?o - movable ?p - plate)
           :precondition (not (left_of ?o ?p))
           :effect (and (left_of ?o ?p) (not (below ?o ?p)) (not (inside ?o ?p))
             (not (right_of ?o ?p)))))"
    );
    let s = score(&parse_domain(&d).unwrap(), &dinner::table_dynamics()).unwrap();
    assert_eq!((s.tp, s.fp, s.fn_), (9, 0, 18), "{:?}", s.wrong);
    assert!(s
        .allowed
        .iter()
        .all(|t| t.to == "left_of" && t.from != "left_of"));
    // A class without its own type is still a movable: drop `fork` from the types.
    let d = d.replace("fork knife spoon - movable", "knife spoon - movable");
    let s = score(&parse_domain(&d).unwrap(), &dinner::table_dynamics()).unwrap();
    assert_eq!(s.tp, 9);
    // Per-class schemas for a class the domain has no type for, nor its kind: nothing.
    let d = "(define (domain t) (:requirements :strips :typing)
           (:types knife plate) (:predicates (below ?x ?y) (inside ?x ?y))
           (:action in :parameters (?o - knife ?p - plate) :precondition (below ?o ?p)
             :effect (and (inside ?o ?p) (not (below ?o ?p)))))";
    let s = score(&parse_domain(d).unwrap(), &dinner::table_dynamics()).unwrap();
    assert_eq!(s.allowed, [tr("knife", "below", "inside")]);
    assert_eq!(s.fp, 0);
}

#[test]
fn actions_that_do_not_move_the_object_are_not_moves() {
    // A schema that only deletes a place the knife is not at changes nothing.
    let d = format!(
        "{HEAD} (:action clear :parameters (?o - knife ?p - plate) :precondition (and)
           :effect (not (inside ?o ?p))))"
    );
    let s = score(&parse_domain(&d).unwrap(), &dinner::table_dynamics()).unwrap();
    // From inside, deleting inside leaves the knife nowhere: one wrong move.
    assert_eq!((s.tp, s.fp), (0, 1));
    assert_eq!(s.wrong[0].from, "inside");
    assert!(s.wrong[0].after.is_empty());
}

#[test]
fn against_a_reference_domain() {
    let r = parse_domain(dinner::REFERENCE).unwrap();
    let t = dinner::table_dynamics();
    let d = format!(
        "{HEAD} (:action in :parameters (?o - spoon ?p - plate) :precondition (and)
           :effect (and (inside ?o ?p) (not (below ?o ?p)) (not (left_of ?o ?p))
             (not (right_of ?o ?p)))))"
    );
    let d = parse_domain(&d).unwrap();
    assert_eq!(score_against(&d, &r, &t).unwrap(), score(&d, &t).unwrap());
    // Against a reference that only moves spoons inside, from anywhere else.
    let s = score_against(&r, &d, &t).unwrap();
    assert_eq!((s.tp, s.fn_), (3, 0));
    assert_eq!(s.fp, 24);
}

#[test]
fn an_invalid_domain_is_an_error() {
    let d = format!(
        "{HEAD} (:action in :parameters (?o - knife ?p - plate) :precondition (on ?o ?p)
           :effect (inside ?o ?p)))"
    );
    let e = score(&parse_domain(&d).unwrap(), &dinner::table_dynamics()).unwrap_err();
    assert!(e.to_string().contains("undeclared predicate `on`"), "{e}");
}
