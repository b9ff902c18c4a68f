//! How far one demonstration reaches: goals it never showed, planned with the domain
//! learned from it.
//!
//! For each seed, one dinner-table demonstration of `length` pick-and-places is learned
//! (Phase I, with the [`ModelConfig`] given). Goals are random arrangements of the
//! objects the demonstration moved, each at a place where the demonstration put
//! something (so every goal names only relations the demonstration showed), planned
//! from the demonstration's start (the learned problem's init) with grasp's planner.
//! Every plan found is then executed against the table's true dynamics: each step
//! must move the object it names to a place other than where it truly is, the
//! learned state after each step (the schema's effects) must agree with the true
//! places, and the goal must hold in the true state at the end. A plan that passes
//! is `valid`; one that does not is a wrong model, counted apart.

use crate::error::Result;
use crate::pipeline::learn_frames;
use grasp_core::{LayerTable, Vocab};
use grasp_domain::{Atom, Literal, Problem};
use grasp_learn::{LearnConfig, ModelConfig};
use grasp_plan::{PlanError, PlanOptions};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// The benchmark's settings.
#[derive(Debug, Clone, Serialize)]
pub struct ReachConfig {
    /// Pick-and-places of the demonstration, one row each.
    pub lengths: Vec<usize>,
    /// Demonstrations (seeds 1..=seeds) per row.
    pub seeds: u64,
    /// Random goals per demonstration.
    pub goals: u64,
    /// How schemas generalize.
    pub model: ModelConfig,
    /// Worker threads.
    pub jobs: usize,
}

/// One row: counts over all goals of all demonstrations of one length.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReachRow {
    /// Pick-and-places of the demonstrations.
    pub length: usize,
    /// Goals posed.
    pub goals: u64,
    /// Goals the planner found a plan for.
    pub solved: u64,
    /// Plans the true table accepts step by step, reaching the goal.
    pub valid: u64,
    /// Goals proved unreachable with the learned domain.
    pub unsolvable: u64,
    /// Goals the planner gave up on (its limits).
    pub limit: u64,
}

impl ReachRow {
    /// `k` as a share of the goals.
    pub fn rate(&self, k: u64) -> f64 {
        if self.goals == 0 {
            0.0
        } else {
            k as f64 / self.goals as f64
        }
    }
}

/// The place relations of the dinner table.
const PLACES: [&str; 4] = ["below", "left_of", "right_of", "inside"];

/// Runs every length in order.
///
/// # Errors
///
/// [`Error`](crate::Error) when a demonstration cannot be simulated or learned, or a plan cannot be
/// made or run on the table.
pub fn run(cfg: &ReachConfig) -> Result<Vec<ReachRow>> {
    let mut rows = Vec::new();
    for &n in &cfg.lengths {
        let per_seed = crate::par::map_seeds(1..cfg.seeds + 1, cfg.jobs, |seed| {
            one_demo(seed, n, cfg.goals, &cfg.model)
        })?;
        let mut row = ReachRow {
            length: n,
            ..ReachRow::default()
        };
        for r in per_seed {
            row.goals += r.goals;
            row.solved += r.solved;
            row.valid += r.valid;
            row.unsolvable += r.unsolvable;
            row.limit += r.limit;
        }
        rows.push(row);
    }
    Ok(rows)
}

fn one_demo(seed: u64, n: usize, goals: u64, model: &ModelConfig) -> Result<ReachRow> {
    let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
    s.set_actions(n);
    let demo = s.generate(seed)?;
    let mut vocab: Vocab = demo.vocab.clone();
    let config = LearnConfig {
        model: *model,
        ..LearnConfig::default()
    };
    let learned = learn_frames(
        demo.frames.iter().cloned(),
        &mut vocab,
        &config,
        &LayerTable::default_table(),
    )?;
    let m = grasp_learn::ActionModel::build_with(
        std::slice::from_ref(&learned),
        &vocab,
        "dinner",
        grasp_learn::model::Merge::Exact,
        model,
    );
    let report = m.report(&vocab, serde_json::Value::Null);
    // The objects the demonstration moved and the places it put something.
    let mut moved: BTreeSet<String> = BTreeSet::new();
    let mut dests: BTreeSet<String> = BTreeSet::new();
    let mut plate = None;
    for a in &report.actions {
        for t in &a.action.add {
            if PLACES.contains(&t.predicate.as_str()) {
                moved.insert(t.args[0].clone());
                dests.insert(t.predicate.clone());
                plate.get_or_insert_with(|| t.args[1].clone());
            }
        }
    }
    let mut row = ReachRow {
        length: n,
        ..ReachRow::default()
    };
    let Some(plate) = plate else {
        return Ok(row);
    };
    let moved: Vec<String> = moved.into_iter().collect();
    let dests: Vec<String> = dests.into_iter().collect();
    let mut rng = grasp_sim::rng::SimRng::stream(seed, "bench/reach/goals");
    let init_places = places_of(&m.problem.init, &plate);
    for _ in 0..goals {
        let goal: Vec<Atom> = moved
            .iter()
            .map(|o| {
                let d = rng.pick(&dests).expect("a destination").clone();
                Atom::binary(d, o.clone(), plate.clone())
            })
            .collect();
        row.goals += 1;
        let problem = Problem {
            goal: goal.iter().cloned().map(Literal::pos).collect(),
            ..m.problem.clone()
        };
        match grasp_plan::plan(&m.domain, &problem, &PlanOptions::default()) {
            Ok(sol) => {
                row.solved += 1;
                if true_table_accepts(&m.domain, &sol.plan, &init_places, &goal, &plate) {
                    row.valid += 1;
                }
            }
            Err(PlanError::Unsolvable { .. }) => row.unsolvable += 1,
            Err(_) => row.limit += 1,
        }
    }
    Ok(row)
}

/// Object -> its place relation to the plate, from a state.
fn places_of(state: &[Atom], plate: &str) -> BTreeMap<String, String> {
    state
        .iter()
        .filter(|a| PLACES.contains(&a.predicate.as_str()) && a.object() == Some(plate))
        .filter_map(|a| Some((a.subject()?.to_owned(), a.predicate.clone())))
        .collect()
}

/// Executes `plan` on the true table (see the module doc).
fn true_table_accepts(
    domain: &grasp_domain::Domain,
    plan: &grasp_plan::Plan,
    init: &BTreeMap<String, String>,
    goal: &[Atom],
    plate: &str,
) -> bool {
    let mut truth = init.clone();
    let mut learned: BTreeSet<Atom> = init
        .iter()
        .map(|(o, p)| Atom::binary(p.clone(), o.clone(), plate.to_owned()))
        .collect();
    for step in &plan.steps {
        let Some(s) = domain.schema(&step.action) else {
            return false;
        };
        let bind: BTreeMap<&str, &str> = s
            .parameters
            .iter()
            .zip(&step.args)
            .map(|(p, v)| (p.name.as_str(), v.as_str()))
            .collect();
        let ground = |a: &Atom| a.map_args(|x| Some(bind.get(x).map_or(x, |v| *v).to_owned()));
        // The true move: the trigger's object goes to the place the step adds.
        let Some(obj) = s
            .trigger
            .as_ref()
            .and_then(|t| t.args.get(1))
            .and_then(|v| bind.get(v.as_str()))
        else {
            return false;
        };
        let dests: Vec<String> = s
            .add()
            .filter_map(ground)
            .filter(|a| a.subject() == Some(obj) && a.object() == Some(plate))
            .filter(|a| PLACES.contains(&a.predicate.as_str()))
            .map(|a| a.predicate)
            .collect();
        let [dest] = dests.as_slice() else {
            return false;
        };
        if dest == "below" || truth.get(*obj) == Some(dest) {
            return false;
        }
        truth.insert((*obj).to_owned(), dest.clone());
        let (Some(add), Some(del)) = (
            s.add().map(ground).collect::<Option<Vec<_>>>(),
            s.del().map(ground).collect::<Option<Vec<_>>>(),
        ) else {
            return false;
        };
        for d in del {
            learned.remove(&d);
        }
        learned.extend(add);
        // The learned view of every place agrees with the truth.
        let view: BTreeMap<String, Vec<String>> = learned
            .iter()
            .filter(|a| PLACES.contains(&a.predicate.as_str()) && a.object() == Some(plate))
            .fold(BTreeMap::new(), |mut m, a| {
                m.entry(a.args[0].clone())
                    .or_default()
                    .push(a.predicate.clone());
                m
            });
        for (o, p) in &truth {
            if view.get(o).map(Vec::as_slice) != Some(std::slice::from_ref(p)) {
                return false;
            }
        }
    }
    goal.iter().all(|g| {
        g.subject()
            .is_some_and(|o| truth.get(o) == Some(&g.predicate))
    })
}
