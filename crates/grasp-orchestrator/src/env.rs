//! The environment the orchestrator acts in: observe, then act with an action
//! chunk. A real robot (an SO-101 arm through LeRobot, say) implements this trait
//! without touching the orchestrator; the simulated tabletop implements it in
//! `grasp-sim-robot`.
//!
//! Every type a robot names to implement [`Environment`] is re-exported here (and
//! at the crate root), so that a robot crate depends on `grasp-orchestrator` alone: the
//! perception frames it returns ([`Frame`] of [`Object`]s with their [`BBox`]es and
//! maybe [`Relation`]s, names interned in its [`Vocab`]) and the openpi wire's
//! [`Value`] and [`NdArray`] its [`Observation`] carries (camera images as
//! `[H, W, 3]` u8 arrays). `examples/robot` in the repository is such a crate.
//!
//! The orchestrator runs against [`AsyncEnvironment`], of which every
//! [`Environment`] is one: an environment whose act and hold wait for something
//! outside (`grasp serve`'s robot, whose next request brings the frames) implements
//! [`AsyncEnvironment`] itself, so the orchestrator waits on it without a thread.

use std::future::Future;

pub use grasp_core::{
    BBox, ClassId, Dist, Frame, Interner, Layer, NodeId, Object, PredId, RelScores, Relation, Vocab,
};
pub use grasp_openpi::{CodecError, DType, Element, NdArray, Value};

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
    /// Every parameter of the skill with the instance it is bound to, in the skill's
    /// order (the place's destination container too); the observation's `targets`
    /// entry.
    pub params: Vec<BoundParam>,
}

/// One parameter of the skill about to run, bound to an object of the action and
/// the live instance standing for it: an entry of the observation's `targets`
/// (`crates/grasp-bank/README.md`, wire section).
#[derive(Debug, Clone, PartialEq)]
pub struct BoundParam {
    /// The skill's parameter (`?b`).
    pub param: String,
    /// The action's name of the object (`bin_10`).
    pub name: String,
    /// Its class (`bin`).
    pub class: String,
    /// The live node it is bound to; `None` while no live node of its class is seen.
    pub node: Option<u64>,
    /// That node's latest box, `[x1, y1, x2, y2]` in pixels.
    pub bbox: Option<[f64; 4]>,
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
    /// Hears how a skill run ended (its [`DoneReason`](crate::DoneReason), whether its
    /// effects were seen after perception settled): `grasp serve` tells the robot.
    /// Does nothing by default.
    fn skill_ended(&mut self, _call: &crate::SkillCall) {}
}

/// A robot and its perception whose act and hold may wait without holding a thread:
/// what the [`crate::Orchestrator`] runs against.
///
/// Every [`Environment`] is one (its act and hold run when called). `grasp serve`'s
/// environment implements this trait directly: its act answers the robot's pending
/// request and completes when the next request brings the frames seen meanwhile,
/// so the orchestrator runs as a task on the server's runtime.
pub trait AsyncEnvironment {
    /// The current observation for the policy.
    fn observe(&mut self) -> Observation;
    /// Executes the rows of an action chunk, one per control step, and returns the
    /// perception frames seen meanwhile ([`Environment::act`]).
    fn act(&mut self, rows: &[Vec<f32>]) -> impl Future<Output = Vec<Frame>> + Send;
    /// Holds still for `frames` control steps ([`Environment::hold`]).
    fn hold(&mut self, frames: usize) -> impl Future<Output = Vec<Frame>> + Send;
    /// Names of the classes and predicates the frames refer to.
    fn vocab(&self) -> &Vocab;
    /// Control steps per second.
    fn fps(&self) -> f64;
    /// The orchestrator is starting a run of `skill` ([`Environment::skill_started`]).
    fn skill_started(&mut self, skill: &str, attempt: u32);
    /// Hears which live instance the next skill acts on
    /// ([`Environment::skill_target`]).
    fn skill_target(&mut self, target: &SkillTarget);
    /// Hears how a skill run ended ([`Environment::skill_ended`]).
    fn skill_ended(&mut self, call: &crate::SkillCall);
}

/// An [`Environment`] acts when called; the future is ready at once.
impl<E: Environment> AsyncEnvironment for E {
    fn observe(&mut self) -> Observation {
        Environment::observe(self)
    }
    fn act(&mut self, rows: &[Vec<f32>]) -> impl Future<Output = Vec<Frame>> + Send {
        std::future::ready(Environment::act(self, rows))
    }
    fn hold(&mut self, frames: usize) -> impl Future<Output = Vec<Frame>> + Send {
        std::future::ready(Environment::hold(self, frames))
    }
    fn vocab(&self) -> &Vocab {
        Environment::vocab(self)
    }
    fn fps(&self) -> f64 {
        Environment::fps(self)
    }
    fn skill_started(&mut self, skill: &str, attempt: u32) {
        Environment::skill_started(self, skill, attempt)
    }
    fn skill_target(&mut self, target: &SkillTarget) {
        Environment::skill_target(self, target)
    }
    fn skill_ended(&mut self, call: &crate::SkillCall) {
        Environment::skill_ended(self, call)
    }
}
