//! Transition-level scoring of a learned domain: which pick-and-place moves it allows,
//! against the true dynamics of a table (the simulated dinner table's, for `grasp eval
//! --reference`).
//!
//! Literal-level scores ([`crate::model_score`]) count the preconditions and effects a
//! learner got right, but two domains with the same counts can behave very differently: a
//! missing delete leaves an object in two places at once, a missing precondition lets an
//! action fire where it should not, a schema lifted to the object's kind moves classes it
//! was never shown with. What a planner or the orchestrator sees is the set of moves a
//! domain allows, so this scorer measures that set.
//!
//! A table's truth is a [`TableDynamics`]; the simulated dinner table's
//! (`grasp_sim::dinner::table_dynamics`): a hand picks any of fork, knife and spoon from
//! any place (the loading area below the plate, left of, right of or inside the plate) and
//! puts it left of, right of or inside the plate, somewhere else than it was: 3 classes x 9
//! = 27 transitions `(class, from, to)`.
//!
//! For each class `c` and from-place `f` the scorer builds one state: an object of class `c`
//! at `f` relative to the plate, the other objects in the loading area (below the plate),
//! the hand holding nothing. It grounds the learned domain over those objects with
//! [`grasp_plan::ground`], applies every ground action applicable in that state that moves
//! the object (adds one of its place relations to the plate, or deletes one that holds),
//! and reads the object's place relations after. Exactly `{t}` with `t` a target place
//! other than `f` is an allowed transition: a true positive. Anything else (two places at
//! once, no place, the place it was already at, `below` as a destination) is a false
//! positive, counted once per distinct `(class, from, places after)`. Recall is TP / 27,
//! precision TP / (TP + FP) (1 when the domain allows nothing), F1 their harmonic mean (0
//! when TP is 0).
//!
//! Objects and types come from the domain: an object of class `c` gets the PDDL type of
//! `c` ([`grasp_domain::class_type`]) when the domain declares it, else the type of its
//! kind (`movable`, `agent`, `static`) when that is declared, so a domain lifted per class
//! (`?o - knife`) and one lifted per kind (`?o - movable`, classes as subtypes) are scored
//! alike; a class the domain has no type for cannot be moved (its transitions are false
//! negatives). Place relations of predicates the domain does not declare are left out of
//! the state. Schemas with or without an agent parameter, with or without negative
//! preconditions, are grounded as they are.

use grasp_domain::{class_types, object_name, Atom, Domain, ObjectKind, Problem};
use grasp_domain::{TypedName, OBJECT};
use grasp_plan::PlanError;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// Bound on the ground actions of one scoring state: learned domains ground to a few
/// dozen; a domain that grounds to more is refused rather than allowed to fill memory.
pub const MAX_GROUND_ACTIONS: usize = 100_000;

/// Why a domain could not be scored.
#[derive(Debug, thiserror::Error)]
pub enum TransitionError {
    /// Grounding the domain over one scoring state failed (the domain does not check, or
    /// grounds to more than [`MAX_GROUND_ACTIONS`]).
    /// (The planner's text is in the message, so it is not also the `source`: a
    /// printer of the chain would say it twice.)
    #[error("grounding the domain with a {class} {from} the plate: {error}")]
    Ground {
        /// The class of the object placed.
        class: String,
        /// Where it was placed.
        from: String,
        /// Why (boxed: a planner error carries its diagnostics and search statistics).
        error: Box<PlanError>,
    },
}

/// The true pick-and-place dynamics of a table: classes that can be moved, the places
/// relative to one support object, and the places an object can be put.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TableDynamics {
    /// Class labels of the objects that can be moved.
    pub movables: Vec<String>,
    /// Class label of the agent.
    pub agent: String,
    /// Class label of the object places are relative to.
    pub support: String,
    /// Every place an object can be at, as the PDDL predicate `(place ?obj ?support)`;
    /// the first is where the objects not moved rest (the dinner table's loading area).
    pub places: Vec<String>,
    /// The places an object can be put (a subset of `places`).
    pub targets: Vec<String>,
}

impl TableDynamics {
    /// The true transitions: every movable class from every place to every target
    /// other than that place, sorted.
    pub fn transitions(&self) -> BTreeSet<Transition> {
        let mut out = BTreeSet::new();
        for c in &self.movables {
            for f in &self.places {
                for t in self.targets.iter().filter(|t| *t != f) {
                    out.insert(Transition {
                        class: c.clone(),
                        from: f.clone(),
                        to: t.clone(),
                    });
                }
            }
        }
        out
    }
}

/// A move of an object of one class from one place to another.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub struct Transition {
    /// The object's class label.
    pub class: String,
    /// The place before (a predicate of [`TableDynamics::places`]).
    pub from: String,
    /// The place after.
    pub to: String,
}

/// A move a domain allows that the table's dynamics do not: the object ends up in
/// `after` (two places, none, or where it was).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub struct WrongMove {
    /// The object's class label.
    pub class: String,
    /// The place before.
    pub from: String,
    /// Its place relations to the support after, in [`TableDynamics::places`] order.
    pub after: Vec<String>,
    /// The first ground action (in the domain's order) that does it, `(schema arg ...)`.
    pub action: String,
}

/// Transition-level counts, and which transitions they are.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TransitionScore {
    /// True transitions the domain allows.
    pub tp: usize,
    /// Distinct wrong moves the domain allows.
    pub fp: usize,
    /// True transitions the domain does not allow (`fn` in JSON).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// The true transitions allowed, sorted.
    pub allowed: Vec<Transition>,
    /// The true transitions not allowed, sorted.
    pub missed: Vec<Transition>,
    /// The wrong moves, sorted.
    pub wrong: Vec<WrongMove>,
}

/// Transition counts pooled over several domains, with their precision, recall and F1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct TransitionSummary {
    /// True positives, pooled.
    pub tp: usize,
    /// False positives, pooled.
    pub fp: usize,
    /// False negatives, pooled (`fn` in JSON).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// TP / (TP + FP), 1 when nothing was allowed.
    pub precision: f64,
    /// TP / (TP + FN).
    pub recall: f64,
    /// Harmonic mean of precision and recall, 0 when TP is 0.
    pub f1: f64,
}

impl TransitionSummary {
    /// Adds one domain's counts.
    pub fn add(&mut self, s: &TransitionScore) {
        self.tp += s.tp;
        self.fp += s.fp;
        self.fn_ += s.fn_;
        self.update();
    }

    fn update(&mut self) {
        let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
        self.precision = ratio(self.tp, self.tp + self.fp);
        self.recall = ratio(self.tp, self.tp + self.fn_);
        self.f1 = if self.tp == 0 {
            0.0
        } else {
            2.0 * self.precision * self.recall / (self.precision + self.recall)
        };
    }
}

impl TransitionScore {
    /// Precision, recall and F1 of this domain alone.
    pub fn summary(&self) -> TransitionSummary {
        let mut s = TransitionSummary::default();
        s.add(self);
        s
    }
}

/// The PDDL type an object of class `label` and kind `kind` gets in `domain`: its class
/// type when declared, else its kind's type when declared.
fn object_type(
    domain: &Domain,
    types: &BTreeMap<String, String>,
    label: &str,
    kind: ObjectKind,
) -> Option<String> {
    let declared = |t: &str| t == OBJECT || domain.types.iter().any(|d| d.name == t);
    let class = types.get(label)?;
    if declared(class) {
        Some(class.clone())
    } else if declared(kind.type_name()) {
        Some(kind.type_name().to_owned())
    } else {
        None
    }
}

/// Scores `domain` against the true dynamics `truth` (see the module comment).
///
/// # Errors
///
/// [`TransitionError::Ground`] when the domain cannot be grounded over a scoring state
/// (it does not pass the planner's checks, or grounds to more than
/// [`MAX_GROUND_ACTIONS`]).
pub fn score(domain: &Domain, truth: &TableDynamics) -> Result<TransitionScore, TransitionError> {
    score_expected(domain, truth, &truth.transitions())
}

/// Scores `domain` against the moves a `reference` domain allows on the same table
/// (objects, places and states of `table`; the reference's moves that leave the object
/// in exactly one other place are the truth). The shipped dinner reference allows the
/// table's 27 transitions, so against it this is [`score`].
///
/// # Errors
///
/// [`TransitionError::Ground`] when `domain` or `reference` cannot be grounded over a
/// scoring state.
pub fn score_against(
    domain: &Domain,
    reference: &Domain,
    table: &TableDynamics,
) -> Result<TransitionScore, TransitionError> {
    let mut universe = BTreeSet::new();
    for c in &table.movables {
        for f in &table.places {
            for t in table.places.iter().filter(|t| *t != f) {
                universe.insert(Transition {
                    class: c.clone(),
                    from: f.clone(),
                    to: t.clone(),
                });
            }
        }
    }
    let truth: BTreeSet<Transition> = score_expected(reference, table, &universe)?
        .allowed
        .into_iter()
        .collect();
    score_expected(domain, table, &truth)
}

/// Scores `domain` on `truth`'s table against the transitions `expected`.
fn score_expected(
    domain: &Domain,
    truth: &TableDynamics,
    expected: &BTreeSet<Transition>,
) -> Result<TransitionScore, TransitionError> {
    let labels = truth
        .movables
        .iter()
        .chain([&truth.agent, &truth.support])
        .map(String::as_str);
    let types = class_types(labels);
    // One object per class: movables, then the agent, then the support.
    let mut objects: Vec<TypedName> = Vec::new();
    let mut movable_obj: BTreeMap<&str, String> = BTreeMap::new();
    let mut id = 0u64;
    let mut add_object = |label: &str, kind| -> Option<String> {
        id += 1;
        let ty = object_type(domain, &types, label, kind)?;
        let name = object_name(Some(label), id);
        objects.push(TypedName::new(name.clone(), ty));
        Some(name)
    };
    for c in &truth.movables {
        if let Some(o) = add_object(c, ObjectKind::Movable) {
            movable_obj.insert(c, o);
        }
    }
    add_object(&truth.agent, ObjectKind::Agent);
    let support = add_object(&truth.support, ObjectKind::Static);

    let mut allowed: BTreeSet<Transition> = BTreeSet::new();
    let mut wrong: BTreeMap<(String, String, Vec<String>), String> = BTreeMap::new();
    let declared: BTreeSet<&str> = domain.predicates.iter().map(|p| p.name.as_str()).collect();
    if let Some(support) = &support {
        for c in &truth.movables {
            let Some(obj) = movable_obj.get(c.as_str()) else {
                continue;
            };
            for f in &truth.places {
                let below = &truth.places[0];
                let init: Vec<Atom> = movable_obj
                    .values()
                    .map(|o| {
                        let place = if o == obj { f } else { below };
                        Atom::binary(place.clone(), o.clone(), support.clone())
                    })
                    .filter(|a| declared.contains(a.predicate.as_str()))
                    .collect();
                let problem = Problem {
                    name: "transitions".into(),
                    domain: domain.name.clone(),
                    requirements: Vec::new(),
                    objects: objects.clone(),
                    init: init.clone(),
                    goal: Vec::new(),
                };
                let task =
                    grasp_plan::ground(domain, &problem, MAX_GROUND_ACTIONS).map_err(|error| {
                        TransitionError::Ground {
                            class: c.clone(),
                            from: f.clone(),
                            error: Box::new(error),
                        }
                    })?;
                // fact id -> (predicate, args) by name, to read states in the problem's terms
                let fact = |id: u32| -> (String, Vec<String>) {
                    let f = &task.facts[id as usize];
                    (
                        task.predicate_names[f.predicate as usize].clone(),
                        f.args
                            .iter()
                            .map(|&a| task.object_names[a as usize].clone())
                            .collect(),
                    )
                };
                let place_of_obj = |(p, args): &(String, Vec<String>)| -> bool {
                    truth.places.contains(p) && args[..] == [obj.clone(), support.clone()]
                };
                let init_names: BTreeSet<(String, Vec<String>)> = init
                    .iter()
                    .map(|a| (a.predicate.clone(), a.args.clone()))
                    .collect();
                for (i, a) in task.actions.iter().enumerate() {
                    let applicable = a.pre_pos.iter().all(|f| task.init.binary_search(f).is_ok())
                        && !a.pre_neg.iter().any(|f| task.init.binary_search(f).is_ok());
                    if !applicable {
                        continue;
                    }
                    let adds: Vec<_> = a.add.iter().map(|&f| fact(f)).collect();
                    let dels: Vec<_> = a.del.iter().map(|&f| fact(f)).collect();
                    let moves = adds.iter().any(place_of_obj)
                        || dels
                            .iter()
                            .any(|d| place_of_obj(d) && init_names.contains(d));
                    if !moves {
                        continue;
                    }
                    let mut after = init_names.clone();
                    for d in &dels {
                        after.remove(d);
                    }
                    after.extend(adds);
                    let places: Vec<String> = truth
                        .places
                        .iter()
                        .filter(|p| {
                            after.contains(&((*p).clone(), vec![obj.clone(), support.clone()]))
                        })
                        .cloned()
                        .collect();
                    let t = match places.as_slice() {
                        [t] => Some(Transition {
                            class: c.clone(),
                            from: f.clone(),
                            to: t.clone(),
                        }),
                        _ => None,
                    };
                    match t {
                        Some(t) if expected.contains(&t) => {
                            allowed.insert(t);
                        }
                        _ => {
                            wrong
                                .entry((c.clone(), f.clone(), places))
                                .or_insert_with(|| task.action_name(i as u32));
                        }
                    }
                }
            }
        }
    }
    let missed: Vec<Transition> = expected.difference(&allowed).cloned().collect();
    let wrong: Vec<WrongMove> = wrong
        .into_iter()
        .map(|((class, from, after), action)| WrongMove {
            class,
            from,
            after,
            action,
        })
        .collect();
    Ok(TransitionScore {
        tp: allowed.len(),
        fp: wrong.len(),
        fn_: missed.len(),
        allowed: allowed.into_iter().collect(),
        missed,
        wrong,
    })
}
