//! The policy bank's `sim` backend: scripted skills on the simulated tabletop.
//!
//! At the first call of a run it reads the world's true state from the
//! observation's `sim` entry (refused when a coordinate is off the table,
//! [`grasp_sim::skills::check_view`]), draws whether the skill works from the outcome model
//! (default: the paper's Table III), plans the motion (on tokio's blocking pool, at
//! most [`grasp_sim::skills::MAX_PLAN_ROWS`] rows), then serves it chunk by chunk;
//! the last chunk says done (`completed`). The bank enforces the step and time limits.
//!
//! With the skill's backend option `never_done = true` (`backend = { kind = "sim",
//! never_done = true }`) a run never says done: once its motion is over it holds the
//! last pose, chunk after chunk, as a VLA policy does (SmolVLA, pi0, ACT never say
//! done), so the orchestrator must end it on its effects, a stall or the time limit.
//! With the observation's optional `target` entry (the box of the instance the
//! orchestrator bound the action to), a pick goes for the object of its class nearest
//! that box: with two knives, the one the action means.

use crate::env::view_from_value;
use grasp_bank::{Backend, BackendError, BoxFuture, NdArray, Session, SkillSpec, Step, Value};
use grasp_sim::rng::SimRng;
use grasp_sim::skills::{check_view, run_skill_at, skill_kind, OutcomeModel};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Rows per action chunk (openpi's usual horizon).
pub const HORIZON: usize = 50;

/// One backend for every sim skill of a bank.
pub struct SimBackend {
    outcomes: OutcomeModel,
    seed: u64,
    runs: AtomicU64,
}

impl SimBackend {
    /// A backend drawing outcomes from `outcomes`, its runs seeded from `seed`.
    pub fn new(outcomes: OutcomeModel, seed: u64) -> Arc<Self> {
        Arc::new(Self {
            outcomes,
            seed,
            runs: AtomicU64::new(0),
        })
    }
}

struct SimSession {
    skill: String,
    never_done: bool,
    outcomes: OutcomeModel,
    rng: SimRng,
    plan: Option<Vec<[f32; 6]>>,
    next: usize,
}

impl Backend for SimBackend {
    fn start<'a>(
        &'a self,
        skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        Box::pin(async move {
            if skill_kind(&skill.name).is_none() {
                return Err(BackendError::Config {
                    field: "kind".into(),
                    message: format!("the sim backend knows pick_<fork|knife|spoon> and place_<left|right|inside>, not {:?}", skill.name),
                });
            }
            let never_done = never_done(skill)?;
            let run = self.runs.fetch_add(1, Ordering::Relaxed);
            let rng = SimRng::stream(
                self.seed ^ run.wrapping_mul(0x9E37_79B9_7F4A_7C15),
                "bank/sim",
            );
            Ok(Box::new(SimSession {
                skill: skill.name.clone(),
                never_done,
                outcomes: self.outcomes.clone(),
                rng,
                plan: None,
                next: 0,
            }) as Box<dyn Session>)
        })
    }

    fn describe(&self) -> String {
        "sim (scripted tabletop skills with an outcome model)".into()
    }
}

impl Session for SimSession {
    fn infer<'a>(
        &'a mut self,
        observation: &'a Value,
    ) -> BoxFuture<'a, Result<Step, BackendError>> {
        Box::pin(async move {
            if self.plan.is_none() {
                let view = observation
                    .get("sim")
                    .and_then(view_from_value)
                    .ok_or_else(|| BackendError::BadObservation("the sim backend needs the simulator's `sim` entry (hand, grip, held, objects)".into()))?;
                check_view(&view).map_err(|e| BackendError::BadObservation(e.to_string()))?;
                let target = observation.get("target").and_then(target_centre);
                // Planning is CPU work: off the async worker that serves the other robots.
                let (skill, outcomes, mut rng) =
                    (self.skill.clone(), self.outcomes.clone(), self.rng.clone());
                let (planned, rng) = tokio::task::spawn_blocking(move || {
                    let planned = run_skill_at(&skill, &view, target, &outcomes, &mut rng);
                    (planned, rng)
                })
                .await
                .map_err(|e| BackendError::Policy(format!("sim skill planning failed: {e}")))?;
                self.rng = rng;
                let (_, rows) = planned.ok_or_else(|| {
                    BackendError::Policy(format!("unknown sim skill {}", self.skill))
                })?;
                self.plan = Some(rows);
            }
            let plan = self.plan.as_ref().expect("planned");
            if self.never_done && self.next >= plan.len() {
                // The motion is over: hold its last pose (the rest pose if it had none).
                let last = plan.last().copied().unwrap_or_default();
                let chunk: Vec<f32> = std::iter::repeat_n(last, HORIZON).flatten().collect();
                let actions = NdArray::from_slice(vec![HORIZON, 6], &chunk)
                    .map_err(|e| BackendError::Policy(e.to_string()))?;
                return Ok(Step::actions(actions));
            }
            let end = (self.next + HORIZON).min(plan.len());
            let chunk: Vec<f32> = plan[self.next..end].iter().flatten().copied().collect();
            let rows = end - self.next;
            self.next = end;
            let actions = NdArray::from_slice(vec![rows, 6], &chunk)
                .map_err(|e| BackendError::Policy(e.to_string()))?;
            let mut step = Step::actions(actions);
            if self.next >= plan.len() && !self.never_done {
                step.done = Some("completed".into());
            }
            Ok(step)
        })
    }
}

/// The backend options a `sim` skill may have: `never_done` (module docs).
pub const OPTIONS: &[&str] = &["never_done"];

/// The skill's `never_done` option (false when absent).
fn never_done(skill: &SkillSpec) -> Result<bool, BackendError> {
    match skill.backend.options.get("never_done") {
        None => Ok(false),
        Some(v) => v.as_bool().ok_or_else(|| BackendError::Config {
            field: "never_done".into(),
            message: format!("must be true or false, got {v}"),
        }),
    }
}

/// The centre of the `box` of an observation's `target` entry.
fn target_centre(t: &Value) -> Option<(f64, f64)> {
    let b = t.get("box")?.as_array()?;
    let x = |i: usize| b.get(i).and_then(Value::as_f64).filter(|v| v.is_finite());
    Some(((x(0)? + x(2)?) / 2.0, (x(1)? + x(3)?) / 2.0))
}
