//! Experiment drivers behind `grasp bench`: each takes a typed config and returns typed
//! rows (the numbers the command prints, serializable), with typed errors; none prints or
//! exits. Role: tools (nothing in Phase I or Phase II depends on it).
//!
//! Modules:
//! - [`pipeline`]: Phase I on in-memory frames and learned actions in the comparable form
//!   of `grasp_eval::action_score` (shared with `grasp demo`).
//! - [`stream`]: the synthetic long stream and the wall time and peak memory of a child
//!   `grasp learn` on it.
//! - [`sweep`]: Phase I accuracy over seeds per task length, and the noise sweep.
//! - [`table4`]: Phase II success in simulation (the paper's Table IV).
//! - [`table4_served`]: the same table through `grasp serve` and the simulated table
//!   as its robot-side client.
//! - [`goal`]: goal-mode reproduction, with and without replanning.
//! - [`models`]: learned domains scored against the true dinner-table domain.
//! - [`sam`]: the baseline beside grasp, n-sam's SAM learner on the true states and
//!   action labels of the same demonstrations (PyPI `n-sam`, run through Python).
//! - [`par`]: the one way work runs in parallel (threads, or tokio tasks), results in
//!   seed order whatever the number of workers.
//! - [`stats`]: the Wilson interval.
//! - [`error`]: the error type of every driver.

pub mod error;
pub mod goal;
pub mod models;
pub mod par;
pub mod pipeline;
pub mod reach;
pub mod sam;
pub mod stats;
pub mod stream;
pub mod sweep;
pub mod table4;
pub mod table4_served;
mod wait4;

pub use error::Error;
