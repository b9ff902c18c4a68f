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
//! * [`task`]: the served task, a [`grasp_openpi::Policy`] (the wire's key, size,
//!   time and connection rules) whose every connection runs one task at a time:
//!   today's [`grasp_orchestrator::Orchestrator`], polled on the connection's own tokio task.
//! * [`env`](mod@env): [`RobotEnv`], the orchestrator's environment whose act and
//!   hold wait for the robot's requests.
//! * [`frames`]: reading `grasp/frame` / `grasp/frames` with the native reader.
//! * [`status`]: the reply's `grasp` entry.
//! * [`perception`]: the frame of a request from its camera image, by a model on
//!   the server (`grasp serve --perception`).

pub mod env;
pub mod frames;
#[doc(hidden)]
pub mod fuzzing;
pub mod perception;
pub mod status;
pub mod task;

pub use env::RobotEnv;
pub use frames::{FrameParser, FramesError};
pub use perception::{ModelError, Perception, PerceptionError, RgbImage, ServedPerception};
pub use status::{Phase, Status};
pub use task::{
    task_policy, task_policy_with, CallError, ServeConfig, ServeError, Task, TaskConnection,
    TaskFailure, TaskPolicy, TASK_SKILL,
};
