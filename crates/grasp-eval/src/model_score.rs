//! Scoring a learned domain against a reference one with the syntactic measures of
//! the action-model-learning literature (as in the SAM papers and Aineto et al.):
//! for each action and each part (positive preconditions, negative preconditions,
//! add effects, delete effects), true positives, false positives and false
//! negatives of the learned literals against the reference's, then precision and
//! recall pooled over all actions (micro) and averaged per matched pair (macro).
//!
//! Schemas are matched by what they do, not by name: a learned schema is paired with
//! every reference schema of the same trigger predicate (when both say one) whose add
//! effects it unifies with. Unifying maps the learned parameters into the reference's,
//! one to one, with comparable types (one a subtype of the other in either domain's
//! hierarchy), so that the learned add effects become exactly the reference's. A learned
//! `?o - movable` schema thus pairs with the reference's knife, fork and spoon schemas
//! of that destination, and learned per-class schemas with a reference lifted to the
//! kind. Within a pair, every literal is compared after renaming the learned variables
//! by that mapping (parameters the add effects do not fix are mapped in order to unused
//! reference parameters of comparable type), so `(inside ?o ?plate)` and
//! `(inside ?x ?p)` agree whatever the variables are called. A learned schema without
//! a reference counterpart counts only false positives, a reference schema that no
//! learned one matches only false negatives.
//!
//! The simulated dinner table's true domain, to score against, ships with the simulator
//! (`grasp_sim::dinner::REFERENCE`, `crates/grasp-sim/data/dinner_reference.pddl`).

use grasp_domain::{Atom, Domain, Literal, Schema};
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

/// The score of one matched pair, or of a schema only one side has.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionScore {
    /// The learned schema's name, or the reference's when only the reference has it.
    pub action: String,
    /// The reference schema it is matched with, when `found_in` is `both`.
    pub matched: Option<String>,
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
    /// One score per matched pair (learned order, then reference order), then one per
    /// reference schema nothing matched.
    pub actions: Vec<ActionScore>,
    /// One summary per part, in [`PARTS`] order.
    pub parts: Vec<PartSummary>,
    /// All parts pooled.
    pub total: Counts,
}

type Canon = (String, Vec<String>);

/// Most schemas a domain may have to be scored: every learned schema is unified with
/// every reference one (learned domains have a few dozen).
pub const MAX_SCHEMAS: usize = 1000;

/// Most matched pairs of a learned and a reference schema: each pair is scored and kept
/// (domains of look-alike schemas pair with the square of their number; learned
/// domains against the dinner table's reference pair in the tens).
pub const MAX_PAIRS: usize = 10_000;

/// Why two domains were not scored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScoreError {
    /// A domain has more than [`MAX_SCHEMAS`] schemas.
    #[error(
        "the {side} domain has {schemas} schemas, more than the bound of {MAX_SCHEMAS} for scoring"
    )]
    TooManySchemas {
        /// `learned` or `reference`.
        side: &'static str,
        /// Its schemas.
        schemas: usize,
    },
    /// More than [`MAX_PAIRS`] pairs of a learned and a reference schema matched.
    #[error("more than {MAX_PAIRS} pairs of a learned and a reference schema match (each learned schema pairs with every reference schema it unifies with): above the bound of {MAX_PAIRS} for scoring")]
    TooManyPairs,
}

/// Most parameters a schema may have to be unified (the search is exponential in them;
/// learned and reference schemas have two or three).
const MAX_UNIFY_PARAMS: usize = 8;

/// Whether a learned parameter type and a reference one are comparable: one is the
/// other or below it, in either domain's hierarchy.
fn comparable(learned: &Domain, reference: &Domain, lt: &str, rt: &str) -> bool {
    learned.is_subtype(lt, rt)
        || learned.is_subtype(rt, lt)
        || reference.is_subtype(lt, rt)
        || reference.is_subtype(rt, lt)
}

/// The add effects of a schema with its variables renamed by `map` (`None` when one is
/// not mapped).
fn renamed(atoms: &[&Atom], map: &BTreeMap<&str, &str>) -> Option<BTreeSet<Canon>> {
    atoms
        .iter()
        .map(|a| {
            let args = a
                .args
                .iter()
                .map(|t| {
                    if t.starts_with('?') {
                        map.get(t.as_str()).map(|s| s.to_string())
                    } else {
                        Some(t.clone())
                    }
                })
                .collect::<Option<Vec<_>>>()?;
            Some((a.predicate.clone(), args))
        })
        .collect()
}

/// A one-to-one mapping of `l`'s parameters into `r`'s under which `l`'s add effects
/// (and trigger, when both have one) are exactly `r`'s, or `None`.
fn unify<'a>(
    ld: &Domain,
    rd: &Domain,
    l: &'a Schema,
    r: &'a Schema,
) -> Option<BTreeMap<&'a str, &'a str>> {
    if l.parameters.len() > MAX_UNIFY_PARAMS || r.parameters.len() > MAX_UNIFY_PARAMS {
        return None;
    }
    if let (Some(lt), Some(rt)) = (&l.trigger, &r.trigger) {
        if lt.predicate != rt.predicate || lt.args.len() != rt.args.len() {
            return None;
        }
    }
    let l_add: Vec<&Atom> = l.add().collect();
    let r_add: BTreeSet<Canon> = r
        .add()
        .map(|a| (a.predicate.clone(), a.args.clone()))
        .collect();
    // the learned parameters the add effects (and trigger) name, in order
    let mut fixed: Vec<&str> = Vec::new();
    for a in l_add.iter().copied().chain(l.trigger.as_ref()) {
        for t in &a.args {
            if t.starts_with('?') && !fixed.contains(&t.as_str()) {
                fixed.push(t);
            }
        }
    }
    fn search<'a>(
        k: usize,
        fixed: &[&'a str],
        ctx: &(&Domain, &Domain, &'a Schema, &'a Schema),
        map: &mut BTreeMap<&'a str, &'a str>,
        done: &dyn Fn(&BTreeMap<&'a str, &'a str>) -> bool,
    ) -> bool {
        if k == fixed.len() {
            return done(map);
        }
        let (ld, rd, l, r) = *ctx;
        let lt = l.param_type(fixed[k]).unwrap_or(grasp_domain::OBJECT);
        for p in &r.parameters {
            if map.values().any(|v| *v == p.name) || !comparable(ld, rd, lt, &p.ty) {
                continue;
            }
            map.insert(fixed[k], &p.name);
            if search(k + 1, fixed, ctx, map, done) {
                return true;
            }
            map.remove(fixed[k]);
        }
        false
    }
    let done = |m: &BTreeMap<&str, &str>| -> bool {
        if renamed(&l_add, m).as_ref() != Some(&r_add) {
            return false;
        }
        match (&l.trigger, &r.trigger) {
            (Some(lt), Some(rt)) => renamed(&[lt], m)
                .is_some_and(|s| s.contains(&(rt.predicate.clone(), rt.args.clone()))),
            _ => true,
        }
    };
    let mut map = BTreeMap::new();
    if !search(0, &fixed, &(ld, rd, l, r), &mut map, &done) {
        return None;
    }
    // the other parameters, in order, to unused comparable ones
    for p in &l.parameters {
        if map.contains_key(p.name.as_str()) {
            continue;
        }
        if let Some(q) = r
            .parameters
            .iter()
            .find(|q| !map.values().any(|v| *v == q.name) && comparable(ld, rd, &p.ty, &q.ty))
        {
            map.insert(&p.name, &q.name);
        }
    }
    Some(map)
}

/// The four parts of a schema as sets of literals, variables renamed by `map` (an
/// unmapped variable keeps its name with a `learned:` prefix, so it matches nothing).
fn parts(a: &Schema, map: Option<&BTreeMap<&str, &str>>) -> [BTreeSet<Canon>; 4] {
    let lit = |l: &Literal| -> Canon {
        let args = l
            .atom
            .args
            .iter()
            .map(|t| match map {
                Some(m) if t.starts_with('?') => m
                    .get(t.as_str())
                    .map_or_else(|| format!("learned:{t}"), |s| s.to_string()),
                _ => t.clone(),
            })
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

fn compare(l: &[BTreeSet<Canon>; 4], r: &[BTreeSet<Canon>; 4]) -> [Counts; 4] {
    let mut c = [Counts::default(); 4];
    for i in 0..4 {
        c[i] = Counts {
            tp: l[i].intersection(&r[i]).count(),
            fp: l[i].difference(&r[i]).count(),
            fn_: r[i].difference(&l[i]).count(),
        };
    }
    c
}

/// Scores `learned` against `reference`.
///
/// # Errors
///
/// When a domain has more than [`MAX_SCHEMAS`] schemas, or more than [`MAX_PAIRS`]
/// pairs match (the scores of the pairs are kept, so their number bounds the memory).
pub fn score(learned: &Domain, reference: &Domain) -> Result<ModelScore, ScoreError> {
    for (side, d) in [("learned", learned), ("reference", reference)] {
        if d.actions.len() > MAX_SCHEMAS {
            return Err(ScoreError::TooManySchemas {
                side,
                schemas: d.actions.len(),
            });
        }
    }
    let empty: [BTreeSet<Canon>; 4] = Default::default();
    let mut actions = Vec::new();
    let mut matched_ref = vec![false; reference.actions.len()];
    let mut pairs = 0usize;
    for l in &learned.actions {
        let mut any = false;
        for (ri, r) in reference.actions.iter().enumerate() {
            let Some(map) = unify(learned, reference, l, r) else {
                continue;
            };
            any = true;
            matched_ref[ri] = true;
            pairs += 1;
            if pairs > MAX_PAIRS {
                return Err(ScoreError::TooManyPairs);
            }
            actions.push(ActionScore {
                action: l.name.clone(),
                matched: Some(r.name.clone()),
                found_in: "both",
                parts: compare(&parts(l, Some(&map)), &parts(r, None)),
            });
        }
        if !any {
            actions.push(ActionScore {
                action: l.name.clone(),
                matched: None,
                found_in: "learned",
                parts: compare(&parts(l, None), &empty),
            });
        }
    }
    for (r, _) in reference
        .actions
        .iter()
        .zip(&matched_ref)
        .filter(|(_, m)| !**m)
    {
        actions.push(ActionScore {
            action: r.name.clone(),
            matched: None,
            found_in: "reference",
            parts: compare(&empty, &parts(r, None)),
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
    Ok(ModelScore {
        actions,
        parts,
        total,
    })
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
        )
        .unwrap();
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
        let s = score(&r, &r).unwrap();
        assert_eq!(s.total.fp + s.total.fn_, 0);
    }

    const HEAD: &str = "(define (domain d) (:requirements :strips :typing :negative-preconditions)
      (:types agent movable static - object fork knife spoon - movable hand - agent
        plate - static)
      (:predicates (below ?x ?y) (inside ?x ?y) (left_of ?x ?y))";

    #[test]
    fn schemas_match_by_effects_across_liftings() {
        // Reference lifted per kind, learned per class under other names and variables:
        // both knife and spoon schemas pair with the one reference schema to the left.
        let reference = format!(
            "{HEAD} (:action to_left :parameters (?a - hand ?o - movable ?p - plate)
               :precondition (not (left_of ?o ?p))
               :effect (and (left_of ?o ?p) (not (below ?o ?p)) (not (inside ?o ?p))))
             (:action to_inside :parameters (?a - hand ?o - movable ?p - plate)
               :precondition (not (inside ?o ?p))
               :effect (and (inside ?o ?p) (not (below ?o ?p)) (not (left_of ?o ?p)))))"
        );
        let learned = format!(
            "{HEAD} (:action holding_knife_left_of :parameters (?h - hand ?k - knife ?q - plate)
               :precondition (below ?k ?q) :effect (and (left_of ?k ?q) (not (below ?k ?q))))
             (:action holding_spoon_left_of :parameters (?s - spoon ?q - plate ?h - hand)
               :precondition (not (left_of ?s ?q))
               :effect (and (left_of ?s ?q) (not (below ?s ?q)) (not (inside ?s ?q)))))"
        );
        let (r, l) = (
            grasp_plan::parse_domain(&reference).unwrap(),
            grasp_plan::parse_domain(&learned).unwrap(),
        );
        let s = score(&l, &r).unwrap();
        let pairs: Vec<(&str, Option<&str>, &str)> = s
            .actions
            .iter()
            .map(|a| (a.action.as_str(), a.matched.as_deref(), a.found_in))
            .collect();
        assert_eq!(
            pairs,
            [
                ("holding_knife_left_of", Some("to_left"), "both"),
                ("holding_spoon_left_of", Some("to_left"), "both"),
                ("to_inside", None, "reference"),
            ]
        );
        let c = |tp, fp, fn_| Counts { tp, fp, fn_ };
        // knife: pre_pos below is extra, pre_neg left_of missed, one delete missed
        assert_eq!(
            s.actions[0].parts,
            [c(0, 1, 0), c(0, 0, 1), c(1, 0, 0), c(1, 0, 1)]
        );
        // spoon: all right, its parameters in another order
        assert_eq!(
            s.actions[1].parts,
            [c(0, 0, 0), c(1, 0, 0), c(1, 0, 0), c(2, 0, 0)]
        );
        assert_eq!(
            s.actions[2].parts,
            [c(0, 0, 0), c(0, 0, 1), c(0, 0, 1), c(0, 0, 2)]
        );
        // The other way round: a learned kind-level schema against per-class references
        // pairs with each of them.
        let s = score(&r, &l).unwrap();
        let both: Vec<_> = s.actions.iter().filter(|a| a.found_in == "both").collect();
        assert_eq!(both.len(), 2);
        assert!(both.iter().all(|a| a.action == "to_left"));
        assert_eq!(
            s.actions.iter().filter(|a| a.found_in == "learned").count(),
            1
        );
    }

    #[test]
    fn triggers_and_types_must_agree() {
        let r = grasp_plan::parse_domain(&format!(
            "{HEAD} (:action put :parameters (?a - hand ?o - knife ?p - plate)
               ; trigger: (holding ?a ?o)
               :precondition (and) :effect (inside ?o ?p)))"
        ))
        .unwrap();
        // same effect, another trigger; same effect on a spoon: neither matches
        for other in [
            "; trigger: (pushing ?a ?o)\n :parameters (?a - hand ?o - knife ?p - plate)",
            "; trigger: (holding ?a ?o)\n :parameters (?a - hand ?o - spoon ?p - plate)",
        ] {
            let l = grasp_plan::parse_domain(&format!(
                "{HEAD} (:action put {other} :precondition (and) :effect (inside ?o ?p)))"
            ))
            .unwrap();
            let s = score(&l, &r).unwrap();
            assert!(s.actions.iter().all(|a| a.found_in != "both"), "{other}");
        }
        let s = score(&r, &r).unwrap();
        assert_eq!(s.total.fp + s.total.fn_, 0);
    }

    /// `n` schemas that all do the same (move to the left of the plate), each with a
    /// precondition of its own: every one unifies with every one of another such domain.
    fn look_alike(n: usize) -> Domain {
        let acts: String = (0..n)
            .map(|i| {
                format!(
                    "(:action left_{i} :parameters (?a - hand ?o - knife ?p - plate)
                       :precondition (p{i} ?o) :effect (left_of ?o ?p))"
                )
            })
            .collect();
        let preds: String = (0..n).map(|i| format!("(p{i} ?x)")).collect();
        grasp_plan::parse_domain(&format!(
            "(define (domain d) (:requirements :strips :typing)
               (:types knife plate hand - object)
               (:predicates (left_of ?x ?y) {preds}) {acts})"
        ))
        .unwrap()
    }

    /// Issue 25 row 8: look-alike schemas pair with the square of their number, and
    /// every pair's score was kept (4 GB at 1,000 schemas a side, an abort at 2,000).
    /// Now the pairs and the schemas are bounded, each bound an error that names it.
    #[test]
    fn look_alike_schemas_are_bounded() {
        let d = look_alike(100);
        assert_eq!(score(&d, &d).unwrap().actions.len(), 100 * 100);
        let d = look_alike(101);
        let e = score(&d, &d).unwrap_err();
        assert_eq!(e, ScoreError::TooManyPairs);
        assert!(e.to_string().contains("above the bound of 10000"), "{e}");
        let big = look_alike(MAX_SCHEMAS + 1);
        let e = score(&big, &look_alike(1)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the learned domain has 1001 schemas, more than the bound of 1000 for scoring"
        );
        assert!(matches!(
            score(&look_alike(1), &big),
            Err(ScoreError::TooManySchemas {
                side: "reference",
                ..
            })
        ));
    }
}
