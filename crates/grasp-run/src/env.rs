//! The environment the orchestrator acts in: observe, then act with an action
//! chunk. A real robot (an SO-101 arm through LeRobot, say) implements this trait
//! without touching the orchestrator; the simulated tabletop implements it in
//! `grasp-sim-robot`.

use grasp_bank::{NdArray, Value};
use grasp_core::{Frame, Vocab};

/// What the robot sends to a policy.
#[derive(Debug, Clone, Default)]
pub struct Observation {
    /// Proprioception (joint state or end-effector pose).
    pub state: Vec<f32>,
    /// Camera images, `(key, [H, W, 3] u8 array)`, named as the policy expects
    /// (`observation/image`, say).
    pub images: Vec<(String, NdArray)>,
    /// More entries for the observation map.
    pub extra: Vec<(String, Value)>,
}

impl Observation {
    /// The observation as an openpi observation map (`state`, images, extras).
    pub fn to_value(&self) -> Value {
        let mut v = Value::map([(
            "state",
            Value::NdArray(
                NdArray::from_slice(vec![self.state.len()], &self.state).expect("f32 array"),
            ),
        )]);
        for (k, img) in &self.images {
            v.insert(k, Value::NdArray(img.clone()));
        }
        for (k, x) in &self.extra {
            v.insert(k, x.clone());
        }
        v
    }
}

/// A robot and its perception.
pub trait Environment {
    /// The current observation for the policy.
    fn observe(&mut self) -> Observation;
    /// Executes the rows of an action chunk, one per control step, and returns the
    /// perception frames (detections, maybe relations) seen meanwhile.
    fn act(&mut self, rows: &[Vec<f32>]) -> Vec<Frame>;
    /// Holds still for `frames` control steps (to let perception settle).
    fn hold(&mut self, frames: usize) -> Vec<Frame>;
    /// Names of the classes and predicates the frames refer to.
    fn vocab(&self) -> &Vocab;
    /// Control steps per second.
    fn fps(&self) -> f64;
    /// The orchestrator is starting a run of `skill` (attempt `attempt` of its
    /// action, from 0): for an environment that reports progress to the robot
    /// (`grasp serve`); does nothing by default.
    fn skill_started(&mut self, _skill: &str, _attempt: u32) {}
}
