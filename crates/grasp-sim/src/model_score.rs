//! Scoring a learned domain against a reference one with the syntactic measures of
//! the action-model-learning literature (as in the SAM papers and Aineto et al.):
//! for each action and each part (positive preconditions, negative preconditions,
//! add effects, delete effects), true positives, false positives and false
//! negatives of the learned literals against the reference's, then precision and
//! recall pooled over all actions (micro) and averaged per action (macro).
//!
//! Actions are matched by name (grasp names schemas by trigger, object class and
//! effect, as the shipped reference does); a learned action without a reference
//! counterpart counts only false positives, a reference action never learned only
//! false negatives. Parameters are aligned by type and position: each variable is
//! renamed to its type and rank among the parameters of that type (`?o - knife`
//! becomes `knife#0`), so that `(inside ?o ?plate)` and `(inside ?x ?p)` agree
//! whatever the variables are called.

use grasp_domain::{Domain, Literal, Schema};

/// The true model of the simulated dinner table: pick any of fork, knife and spoon
/// from anywhere and place it left of, right of or inside the plate.
pub const DINNER_REFERENCE: &str = include_str!("../data/dinner_reference.pddl");
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// The four parts of an action that are scored.
pub const PARTS: [&str; 4] = ["pre_pos", "pre_neg", "add", "del"];

/// Counts of one part.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Learned literals the reference has too.
    pub tp: usize,
    /// Learned literals the reference does not have.
    pub fp: usize,
    /// Reference literals not learned (`fn` in JSON).
    #[serde(rename = "fn")]
    pub fn_: usize,
}

impl Counts {
    /// TP / (TP + FP); 1 when nothing was learned.
    pub fn precision(&self) -> f64 {
        ratio(self.tp, self.tp + self.fp)
    }
    /// TP / (TP + FN); 1 when the reference has nothing.
    pub fn recall(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }
    fn add(&mut self, o: &Counts) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        1.0
    } else {
        a as f64 / b as f64
    }
}

/// The score of one action.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionScore {
    /// The action's name, shared by the learned and the reference schema.
    pub action: String,
    /// `learned`, `reference` or `both`.
    pub found_in: &'static str,
    /// Per part, in [`PARTS`] order.
    pub parts: [Counts; 4],
}

/// Per part: micro (pooled) and macro (per action) precision and recall.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartSummary {
    /// The part, one of [`PARTS`].
    pub part: &'static str,
    /// The part's counts pooled over all actions.
    pub counts: Counts,
    /// Precision of the pooled counts.
    pub micro_precision: f64,
    /// Recall of the pooled counts.
    pub micro_recall: f64,
    /// Mean precision over the actions that have this part on either side (1 when
    /// none has).
    pub macro_precision: f64,
    /// Mean recall over the same actions.
    pub macro_recall: f64,
}

/// A learned domain scored against a reference ([`score`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelScore {
    /// One score per action name found in either domain, in name order.
    pub actions: Vec<ActionScore>,
    /// One summary per part, in [`PARTS`] order.
    pub parts: Vec<PartSummary>,
    /// All parts pooled.
    pub total: Counts,
}

type Canon = (String, Vec<String>);

/// The four parts of an action as sets of canonical literals.
fn canon(a: &Schema) -> [BTreeSet<Canon>; 4] {
    let mut rank: BTreeMap<String, usize> = BTreeMap::new();
    let mut names: BTreeMap<String, String> = BTreeMap::new();
    for p in &a.parameters {
        let ty = p.ty.clone();
        let r = rank.entry(ty.clone()).or_default();
        names.insert(p.name.clone(), format!("{ty}#{r}"));
        *r += 1;
    }
    let lit = |l: &Literal| -> Canon {
        let args = l
            .atom
            .args
            .iter()
            .map(|t| names.get(t).cloned().unwrap_or_else(|| t.clone()))
            .collect();
        (l.atom.predicate.clone(), args)
    };
    let mut out: [BTreeSet<Canon>; 4] = Default::default();
    for l in &a.precondition {
        out[if l.positive { 0 } else { 1 }].insert(lit(l));
    }
    for l in &a.effect {
        out[if l.positive { 2 } else { 3 }].insert(lit(l));
    }
    out
}

/// Scores `learned` against `reference`.
pub fn score(learned: &Domain, reference: &Domain) -> ModelScore {
    let by_name = |d: &Domain| -> BTreeMap<String, [BTreeSet<Canon>; 4]> {
        d.actions
            .iter()
            .map(|a| (a.name.clone(), canon(a)))
            .collect()
    };
    let (l, r) = (by_name(learned), by_name(reference));
    let names: BTreeSet<&String> = l.keys().chain(r.keys()).collect();
    let empty: [BTreeSet<Canon>; 4] = Default::default();
    let mut actions = Vec::new();
    for n in names {
        let (la, ra) = (l.get(n), r.get(n));
        let found_in = match (la, ra) {
            (Some(_), Some(_)) => "both",
            (Some(_), None) => "learned",
            _ => "reference",
        };
        let (la, ra) = (la.unwrap_or(&empty), ra.unwrap_or(&empty));
        let mut parts = [Counts::default(); 4];
        for i in 0..4 {
            parts[i] = Counts {
                tp: la[i].intersection(&ra[i]).count(),
                fp: la[i].difference(&ra[i]).count(),
                fn_: ra[i].difference(&la[i]).count(),
            };
        }
        actions.push(ActionScore {
            action: n.clone(),
            found_in,
            parts,
        });
    }
    let mut total = Counts::default();
    let parts = (0..4)
        .map(|i| {
            let mut c = Counts::default();
            for a in &actions {
                c.add(&a.parts[i]);
            }
            total.add(&c);
            // Macro: the mean over the actions that have this part on either side.
            let per: Vec<&Counts> = actions
                .iter()
                .map(|a| &a.parts[i])
                .filter(|c| c.tp + c.fp + c.fn_ > 0)
                .collect();
            let mean = |f: &dyn Fn(&Counts) -> f64| {
                if per.is_empty() {
                    1.0
                } else {
                    per.iter().map(|c| f(c)).sum::<f64>() / per.len() as f64
                }
            };
            PartSummary {
                part: PARTS[i],
                counts: c,
                micro_precision: c.precision(),
                micro_recall: c.recall(),
                macro_precision: mean(&|c| c.precision()),
                macro_recall: mean(&|c| c.recall()),
            }
        })
        .collect();
    ModelScore {
        actions,
        parts,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const REF: &str = "(define (domain d) (:requirements :strips :typing :negative-preconditions)
      (:types knife plate hand - object)
      (:predicates (below ?x ?y) (inside ?x ?y) (left_of ?x ?y))
      (:action move_in :parameters (?a - hand ?o - knife ?p - plate)
        :precondition (not (inside ?o ?p))
        :effect (and (inside ?o ?p) (not (below ?o ?p)) (not (left_of ?o ?p))))
      (:action move_left :parameters (?a - hand ?o - knife ?p - plate)
        :precondition (not (left_of ?o ?p))
        :effect (and (left_of ?o ?p) (not (below ?o ?p)))))";

    #[test]
    fn counts_by_part_with_variables_aligned_by_type() {
        // Learned: move_in from below only (a precondition too many, a delete too
        // few, the negative precondition missed), variables named otherwise;
        // move_left never learned; an extra action.
        let learned = "(define (domain d) (:requirements :strips :typing)
          (:types knife plate hand - object)
          (:predicates (below ?x ?y) (inside ?x ?y) (left_of ?x ?y))
          (:action move_in :parameters (?h - hand ?k - knife ?q - plate)
            :precondition (below ?k ?q)
            :effect (and (inside ?k ?q) (not (below ?k ?q))))
          (:action extra :parameters (?k - knife ?q - plate)
            :precondition (and)
            :effect (below ?k ?q)))";
        let s = score(
            &grasp_plan::parse_domain(learned).unwrap(),
            &grasp_plan::parse_domain(REF).unwrap(),
        );
        let a = |n: &str| s.actions.iter().find(|a| a.action == n).unwrap();
        let mi = a("move_in");
        assert_eq!(mi.found_in, "both");
        assert_eq!(
            mi.parts[0],
            Counts {
                tp: 0,
                fp: 1,
                fn_: 0
            },
            "pre_pos"
        );
        assert_eq!(
            mi.parts[1],
            Counts {
                tp: 0,
                fp: 0,
                fn_: 1
            },
            "pre_neg"
        );
        assert_eq!(
            mi.parts[2],
            Counts {
                tp: 1,
                fp: 0,
                fn_: 0
            },
            "add"
        );
        assert_eq!(
            mi.parts[3],
            Counts {
                tp: 1,
                fp: 0,
                fn_: 1
            },
            "del"
        );
        assert_eq!(a("move_left").found_in, "reference");
        assert_eq!(
            a("move_left").parts[2],
            Counts {
                tp: 0,
                fp: 0,
                fn_: 1
            }
        );
        assert_eq!(
            a("extra").parts[2],
            Counts {
                tp: 0,
                fp: 1,
                fn_: 0
            }
        );
        let add = &s.parts[2];
        assert_eq!(
            add.counts,
            Counts {
                tp: 1,
                fp: 1,
                fn_: 1
            }
        );
        assert!((add.micro_precision - 0.5).abs() < 1e-12);
        // macro over move_in (1, 1), move_left (1 by convention, 0), extra (0, 1)
        assert!(
            (add.macro_precision - 2.0 / 3.0).abs() < 1e-12,
            "{}",
            add.macro_precision
        );
        assert!((add.macro_recall - 2.0 / 3.0).abs() < 1e-12);
        // a domain scored against itself is perfect
        let r = grasp_plan::parse_domain(REF).unwrap();
        let s = score(&r, &r);
        assert_eq!(s.total.fp + s.total.fn_, 0);
    }
}
