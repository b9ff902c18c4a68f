//! Phase II of GraSP-VLA (paper III-D): reproduce a learned task action by action,
//! calling the skills of a policy bank and checking preconditions and effects on a
//! live continuous scene graph built from the robot's perception.
//!
//! * [`task`]: the actions to reproduce, read from `grasp learn`'s report or its
//!   online action stream.
//! * [`env`](mod@env): the environment interface (observe, act) that a robot
//!   implements, with the types it names re-exported (here too), so that a robot
//!   crate depends on `grasp-orchestrator` alone (`examples/robot` is one).
//! * [`orchestrator`]: maps each action to skills by their signatures, checks the
//!   preconditions on the live continuous scene graph, calls the skills through the
//!   policy bank, checks the effects, retries.
//! * [`goal`]: goal mode: plan from the live scene with the learned domain, execute,
//!   replan.
//!
//! This crate knows no simulator: the simulated robot (the dinner table behind
//! [`Environment`], the bank's `sim` backend, reproduction episodes) lives in the
//! crate `grasp-sim-robot`.

pub mod env;
pub mod goal;
pub mod orchestrator;
pub mod task;

pub use env::{AsyncEnvironment, BoundParam, Environment, Observation, SkillTarget};
pub use orchestrator::{
    ActionOutcome, ActionResult, BindingWarning, DoneReason, Orchestrator, RunConfig, RunError,
    RunResult, SkillCall,
};
pub use task::TaskAction;

// What a robot crate names besides the trait, so that it depends on `grasp-orchestrator`
// alone: its perception and observations (`env`), the connection to the policy
// bank, the learned actions' terms, the live graph's parameters.
pub use env::{
    BBox, ClassId, CodecError, DType, Dist, Element, Frame, Interner, Layer, NdArray, NodeId,
    Object, PredId, RelScores, Relation, Value, Vocab,
};
pub use grasp_bank::SkillSpec;
pub use grasp_domain::{Atom, ObjectKind, ObjectRecord};
pub use grasp_learn::{LearnConfig, LearnError};
pub use grasp_openpi::{Client, ClientConfig, ClientError, Reply};
