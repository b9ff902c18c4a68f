//! Phase II of GraSP-VLA (paper III-D): reproduce a learned task action by action.
//!
//! * [`task`]: the actions to reproduce, read from `grasp learn`'s report or its
//!   online action stream.
//! * [`env`]: the environment interface (observe, act) and the simulated tabletop
//!   behind it; a real robot implements the same trait.
//! * [`sim_backend`]: the bank's `sim` backend, driving the simulated robot with the
//!   scripted skills and the paper's outcome model.
//! * [`orchestrator`]: maps each action to skills by their signatures, checks the
//!   preconditions on the live continuous scene graph, calls the skills through the
//!   policy bank, checks the effects, retries.

pub mod env;
pub mod episode;
pub mod goal;
pub mod orchestrator;
pub mod sim_backend;
pub mod task;

pub use env::{Environment, Observation, SimEnv};
pub use orchestrator::{
    ActionOutcome, ActionResult, Orchestrator, RunConfig, RunError, RunResult, SkillCall,
};
pub use sim_backend::SimBackend;
pub use task::{TaskAction, TaskError};
