//! `grasp serve`: Phase II of GraSP-VLA (paper III-D) as one policy that a robot
//! drives over the openpi wire.
//!
//! A robot-side loop (openpi's client runtime, LeRobot's robot client, `grasp
//! sim-robot`) sends observations and executes the action chunks it gets back. To
//! it, `grasp serve` is a policy that performs the whole learned task: each
//! request carries the robot's state, camera images and its perception of that
//! instant as native frames ([`frames`]); the reply carries the chunk of the skill
//! the orchestrator is running (forwarded from the policy bank's backend for that
//! skill), a `grasp` entry saying where the task stands ([`status`]), and `done:
//! true` when the task is over.
//!
//! * [`task`]: the served bank (one skill, `grasp_task`, on the bank's own wire,
//!   limits, key and size rules) and its backend, whose every run is one task on a
//!   thread of its own running today's [`grasp_run::Orchestrator`].
//! * [`env`](mod@env): [`RobotEnv`], the orchestrator's environment whose observe and
//!   act wait for the robot's requests.
//! * [`frames`]: reading `grasp/frame` / `grasp/frames` with the native reader.
//! * [`status`]: the reply's `grasp` entry.
//! * [`perception`]: the frame of a request from its camera image, by a model on
//!   the server (`grasp serve --perception`).

#![warn(missing_docs)]

pub mod env;
pub mod frames;
#[doc(hidden)]
pub mod fuzzing;
pub mod perception;
pub mod status;
pub mod task;

pub use env::RobotEnv;
pub use frames::FrameParser;
pub use perception::{Perception, RgbImage, ServedPerception};
pub use status::{Phase, Status};
pub use task::{task_bank, task_bank_with, ServeConfig, ServeError, Task, TaskBackend, TASK_SKILL};
