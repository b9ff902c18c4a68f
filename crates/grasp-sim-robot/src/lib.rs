//! The simulated tabletop as a robot, for Phase II without hardware.
//!
//! The orchestrator (`grasp-orchestrator`) knows nothing of the simulator; this crate puts
//! the simulated dinner table behind the same interfaces a real robot uses:
//!
//! * [`env`](mod@env): [`SimEnv`], the world (`grasp_sim::World`) behind
//!   [`grasp_orchestrator::Environment`], its observation carrying the world's true state
//!   under `sim` for the scripted skills.
//! * [`backend`]: [`SimBackend`], the policy bank's `sim` backend: scripted skills
//!   with the paper's outcome model (Table III).
//! * [`episode`]: one reproduction on a fresh table end to end (a bank server with
//!   the sim backend, the world, the orchestrator, task success), and one
//!   goal-based episode.
//! * [`robot`]: the simulated table as a robot-side client of `grasp serve`
//!   (`grasp sim-robot`): observations with the simulator's perception frames
//!   out, action chunks in.

pub mod backend;
pub mod env;
pub mod episode;
pub mod robot;

pub use backend::SimBackend;
pub use env::SimEnv;
