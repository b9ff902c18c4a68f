//! The action orchestrator (paper III-D, Fig. 1 left).
//!
//! For each learned action, in order:
//! 1. **Map** it to skills of the policy bank by their signatures: a single skill
//!    whose effects bring about both the trigger and every positive effect if the
//!    bank has one; otherwise first a skill whose effects bring about the trigger
//!    (`holding(hand, knife)` -> `pick_knife`), then one whose effects include every
//!    positive effect of the action (`right_of(knife, plate)` -> `place_right`).
//!    Parameters are bound by unifying the skills' effects with the action's atoms
//!    and checked against the objects' classes and kinds (`?o - movable` takes a
//!    knife).
//! 2. **Check the preconditions** `P` on the live continuous scene graph, built from
//!    the robot's perception with the same Phase I stack (tracking, QSR, refinement).
//!    The paper skips an action whose preconditions fail; so does this, after
//!    watching for up to [`RunConfig::precondition_wait`] control steps.
//! 3. **Call** each skill through the bank, executing its action chunks and watching
//!    its **effects** on the live graph after every [`RunConfig::check_steps`] control
//!    steps: a run ends once its
//!    effects hold (refined over theta frames, and held for
//!    [`RunConfig::effects_hold_seconds`]: a pick ends when `holding` holds),
//!    when the policy says done, when the robot stops changing the scene
//!    ([`RunConfig::stall_seconds`]), or at the skill's time limit in the robot's time
//!    (its frames' `t`); the registry's `until` ([`grasp_bank::Until`]) says whether
//!    effects, the policy's done or both end it. Each run's end is its
//!    [`DoneReason`]. Then perception settles and the effects are checked again.
//!    Going past the paper (its Discussion, section V, proposes it): when effects
//!    are missing the action is attempted again, up to [`RunConfig::retries`] times
//!    (default 2; 0 is the paper's behaviour); skills whose effects already hold are
//!    skipped, so a failed place leads to a new pick first.
//!
//! **Instances.** Each object an action names is bound to one tracked instance of
//! the live graph, once per action, and the binding holds through the action's
//! skills and for later actions naming the same object: the first time, among the
//! live nodes of its class, the one under which most of the action's preconditions
//! about it hold (the knife below the plate, not the one already right of it), not
//! bound to another of the action's or the run's objects, then the longest-lived
//! (a false detection makes a short-lived node). The moved object's node and box go
//! to the skill as the observation's `target` entry and to
//! [`Environment::skill_target`](crate::Environment::skill_target), so that with two knives the policy picks the one
//! the action means. Static objects (containers) are bound by the perception's id or
//! the demonstrated box first, and an ambiguity left is a [`BindingWarning`]. Every
//! bound parameter goes to the skill as the observation's `targets`, and its
//! instruction is filled with the bound instances (`Place the {?o} inside the {?b}`;
//! `observation`).
//!
//! The parts: `select` maps an action to skills by their signatures, `binding`
//! binds its objects to live instances, `check` checks conditions on the live
//! graph, `observation` is what a skill is told, and `run` is the loop ([`Orchestrator::run`]: calls, retries, skipping).

mod binding;
mod check;
mod observation;
mod run;
mod select;

pub use binding::BindingWarning;
pub use run::Orchestrator;
pub use select::{skills_for, NoSkillError};

use grasp_learn::LearnConfig;
use grasp_openpi::ClientError;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Orchestrator parameters. Control steps are frames of the environment
/// ([`Environment::fps`](crate::Environment::fps) per second, 30 in the simulator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunConfig {
    /// Extra attempts of an action whose effects are missing; default 2, which goes
    /// past the paper (0 is the paper's orchestrator).
    pub retries: u32,
    /// Control steps to hold still after a skill before its effects are checked
    /// (state refinement needs theta frames to confirm a change); default 12.
    pub settle_frames: usize,
    /// Bound on the bank calls (action chunks) of one skill run, whatever the bank's
    /// own limits; default 200.
    pub max_calls_per_skill: usize,
    /// When an action's preconditions do not hold, keep watching for up to this
    /// many control steps before skipping it (perception may not have confirmed the
    /// state yet: a missed detection, refinement's theta frames); default 30, checked
    /// every 5 steps.
    pub precondition_wait: usize,
    /// A skill run ends as `stalled` when the live scene graph has not changed for this
    /// many seconds of robot time: no refined relation changed and no live agent's
    /// box (every live object's when no agent is in view) moved more than
    /// [`STALL_PIXELS`]; default 3. A policy that stopped moving
    /// (or holds still after a failed grasp) is then not left to run to its time
    /// limit.
    pub stall_seconds: f64,
    /// A skill run ends on its effects once they have held on the live graph at
    /// every check (after each action chunk) for this many seconds of robot time;
    /// default 1. State refinement confirms a relation after theta frames, but a
    /// gripper over an object overlaps it before it closes: from boxes alone,
    /// `holding` holds a moment before the grasp does, and a pick cut there drops
    /// the object. 0 ends the run at the first check that sees them.
    pub effects_hold_seconds: f64,
    /// A skill's action chunk is executed in pieces of at most this many control
    /// steps, the run's end (effects, stall, time limit) checked after each, and the
    /// rest of the chunk dropped once the run is over (openpi's clients execute the
    /// first steps of a chunk the same way); default 10 (a third of a second at 30 Hz).
    /// Through `grasp serve` each piece is one reply to the robot.
    pub check_steps: usize,
    /// The perception stack of the live continuous scene graph: Phase I's
    /// parameters (tracking, QSR, state refinement), default
    /// [`LearnConfig::default`].
    pub perception: LearnConfig,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            retries: 2,
            settle_frames: 12,
            max_calls_per_skill: 200,
            precondition_wait: 30,
            stall_seconds: 3.0,
            effects_hold_seconds: 1.0,
            check_steps: 10,
            perception: LearnConfig::default(),
        }
    }
}

/// Why the orchestrator could not start or go on.
#[derive(Debug, Error)]
pub enum RunError {
    /// The policy bank failed: a connection error or an error reply.
    #[error("policy bank: {0}")]
    Bank(#[from] ClientError),
    /// The live scene graph rejected a frame of the environment's perception.
    #[error("perception: {0}")]
    Perception(#[from] grasp_learn::LearnError),
    /// The environment failed (the message says how); for implementors of
    /// [`Environment`](crate::Environment).
    #[error("environment: {0}")]
    Env(String),
}

/// How far (pixels) a live agent's box centre must move for the scene to count as
/// changed ([`RunConfig::stall_seconds`]): well past a detector's jitter (a few
/// pixels), well below an arm's motion over a chunk.
pub const STALL_PIXELS: f64 = 8.0;

/// Why a skill run ended (serialized `effects`, `policy`, `timeout`, `stalled`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DoneReason {
    /// Its effects held on the live graph.
    Effects,
    /// The policy said done (or sent no actions).
    Policy,
    /// Its time limit (robot time) or step limit, or the orchestrator's bound on
    /// calls.
    Timeout,
    /// The scene did not change for [`RunConfig::stall_seconds`].
    Stalled,
}

impl DoneReason {
    /// Its word (`effects`, `policy`, `timeout`, `stalled`).
    pub fn as_str(self) -> &'static str {
        match self {
            DoneReason::Effects => "effects",
            DoneReason::Policy => "policy",
            DoneReason::Timeout => "timeout",
            DoneReason::Stalled => "stalled",
        }
    }
}

impl std::fmt::Display for DoneReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One run of a skill, from its first call to its end ([`DoneReason`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkillCall {
    /// The skill's name in the policy bank (`pick_knife`).
    pub skill: String,
    /// The attempt of the action it belongs to, from 0 (0 is the first try, each
    /// retry adds 1).
    pub attempt: u32,
    /// Bank calls (action chunks) of the run.
    pub calls: usize,
    /// Control steps executed.
    pub steps: usize,
    /// Why the run ended.
    pub done_reason: DoneReason,
    /// The bank's own reason when its last reply said done (`completed`,
    /// `step_limit`, `time_limit`, a backend's word).
    pub bank_reason: Option<String>,
    /// The skill's effects held on the live graph afterwards.
    pub effects_seen: bool,
    /// Robot time of the run (its frames' `t`, settling excluded), in seconds.
    pub robot_seconds: f64,
    /// Wall time of the run, settling included, in seconds.
    pub seconds: f64,
}

/// How the reproduction of one action ended (serialized as `outcome` with the
/// variant's fields alongside).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum ActionOutcome {
    /// Every effect holds on the live graph.
    Done,
    /// Skipped, as the paper does: these preconditions did not hold on the live
    /// graph after [`RunConfig::precondition_wait`].
    PreconditionsFailed {
        /// The preconditions that did not hold, as atoms (`below(knife_4, plate_2)`).
        missing: Vec<String>,
    },
    /// All attempts made; these effects still missing.
    EffectsMissing {
        /// The effects not seen, as atoms, a negative one as `not <atom>`.
        missing: Vec<String>,
    },
    /// No skill of the bank brings the action about.
    NoSkill {
        /// Which atom no skill's effects bring about.
        reason: String,
    },
    /// The bank failed (an error reply, a dead connection), or the live graph
    /// rejected a perception frame mid-action.
    BankError {
        /// The error, in words.
        message: String,
    },
}

impl std::fmt::Display for ActionOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActionOutcome::Done => f.write_str("done"),
            ActionOutcome::PreconditionsFailed { missing } => {
                write!(f, "skipped, preconditions not seen: {}", missing.join(", "))
            }
            ActionOutcome::EffectsMissing { missing } => {
                write!(f, "failed, effects not seen: {}", missing.join(", "))
            }
            ActionOutcome::NoSkill { reason } => write!(f, "no skill: {reason}"),
            ActionOutcome::BankError { message } => write!(f, "bank error: {message}"),
        }
    }
}

/// What happened to one action.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionResult {
    /// Position of the action in the run (or the goal run's step).
    pub index: usize,
    /// The action as `trigger: P -> E` ([`TaskAction::describe`](crate::TaskAction::describe)).
    pub action: String,
    /// The skills the action maps to.
    pub plan: Vec<String>,
    /// How it ended.
    #[serde(flatten)]
    pub outcome: ActionOutcome,
    /// Attempts made: 1 plus the retries used; 0 when it was skipped or had no skill.
    pub attempts: u32,
    /// Every skill run, in order, across attempts.
    pub calls: Vec<SkillCall>,
    /// Wall time, in seconds.
    pub seconds: f64,
}

/// What happened to a whole task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    /// One result per action, in order.
    pub actions: Vec<ActionResult>,
    /// Control steps executed in all since the orchestrator started (the first
    /// settling included).
    pub steps: u64,
    /// Wall time of [`Orchestrator::run`], in seconds.
    pub seconds: f64,
    /// What the binding of the task's objects could not settle
    /// ([`Orchestrator::warnings`]); absent when empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<BindingWarning>,
}
