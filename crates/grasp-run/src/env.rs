//! The environment the orchestrator acts in: observe, then act with an action
//! chunk. A real robot (an SO-101 arm through LeRobot, say) implements this trait
//! without touching the orchestrator; the simulated tabletop implements it in
//! `grasp-sim-robot`.
//!
//! Every type a robot names to implement [`Environment`] is re-exported here (and
//! at the crate root), so that a robot crate depends on `grasp-run` alone: the
//! perception frames it returns ([`Frame`] of [`Object`]s with their [`BBox`]es and
//! maybe [`Relation`]s, names interned in its [`Vocab`]) and the openpi wire's
//! [`Value`] and [`NdArray`] its [`Observation`] carries (camera images as
//! `[H, W, 3]` u8 arrays). `examples/robot` in the repository is such a crate.

pub use grasp_bank::{CodecError, DType, Element, NdArray, Value};
pub use grasp_core::{
    BBox, ClassId, Dist, Frame, Interner, Layer, NodeId, Object, PredId, RelScores, Relation, Vocab,
};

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

/// The live instance a skill is about to act on: the tracked node the orchestrator
/// bound the action's moved object (the trigger's object, `knife_4` in
/// `holding(hand_1, knife_4)`) to, by class and by its relations in the action's
/// preconditions. The orchestrator also sends it to the policy as the observation's
/// optional `target` entry (`crates/grasp-bank/README.md`, wire section).
#[derive(Debug, Clone, PartialEq)]
pub struct SkillTarget {
    /// Position of the action in the run (the goal run's step).
    pub action: usize,
    /// The skill about to run (`pick_knife`).
    pub skill: String,
    /// The action's name of the object (`knife_4`).
    pub name: String,
    /// Its class (`knife`).
    pub class: String,
    /// The live node it is bound to.
    pub node: u64,
    /// That node's latest box, `[x1, y1, x2, y2]` in pixels.
    pub bbox: [f64; 4],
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
    /// Hears which live instance the next skill acts on, before its first call.
    /// Default: nothing (a real policy gets the target in its observation, or does
    /// without); the simulator counts actions on the wrong instance with it.
    fn skill_target(&mut self, _target: &SkillTarget) {}
}
