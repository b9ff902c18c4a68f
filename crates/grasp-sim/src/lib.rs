//! The simulated tabletop of grasp: demonstrations with realistic perception noise and
//! their ground truth, to run and score Phase I (paper III-A to III-C) end to end
//! without a camera, and the dinner table as a world for Phase II (paper III-D).
//!
//! * [`dinner`]: the paper's real-world scenario (IV-C), the built-in default. A hand
//!   moves fork, knife and spoon from a loading area to the left of, the right of or
//!   inside a static plate, 1 to 6 pick-and-places. Frames are detections only; the
//!   relations come from the QSR source ([`grasp_graph::qsr`]) after tracking.
//! * [`bins`]: a robot scene, box-only: a gripper moves four objects one by one from a
//!   source bin into four compartments, every container of class `bin` (robosuite's
//!   PickPlace), with the true source and destination container of each move.
//! * [`kitchen`]: a person moves cup, bowl and bottle between table, shelf, sink and
//!   counter, seen through a scene-graph model: frames carry full predicate
//!   distributions with REACT's long-tailed bias toward coarse predicates (IV-A,
//!   IV-B).
//! * [`noise`]: the simulated detector (jitter, misses, occlusions, false positives,
//!   label confusions, scores, threshold alpha).
//! * the ground truth: the true action sequence and per-frame relations, the record
//!   [`GroundTruth`] (`truth.json`) of `grasp-eval`, whose scorers compare the learner
//!   with it; the dinner table's true domain ([`dinner::REFERENCE`]) and its
//!   pick-and-place dynamics ([`dinner::table_dynamics`]) for the domain scores.
//! * [`traj`]: minimum-jerk movements along paths with rounded corners.
//! * [`rng`]: the seeded generator, one independent stream per concern.
//! * [`world`]: the dinner table as a world a robot acts in, watched by the same
//!   simulated detector.
//! * [`skills`]: scripted pick and place skills for that world, with the paper's
//!   outcome model (Table III).
//! * `scene` (private): the scaffolding both generators share (motion script, frame
//!   truth, true actions, the demo's header).
//!
//! The world and skills become a robot for the orchestrator (an environment and a
//! policy-bank backend) in the crate `grasp-sim-robot`.
//!
//! Everything is deterministic: a demonstration is a pure function of the
//! configuration and a `u64` seed, a world's frames of its seed and the commands it
//! gets. The library never prints and never exits; bad configurations are
//! [`SimError`]s.

pub mod bins;
pub mod dinner;
pub mod kitchen;
pub mod noise;
pub mod rng;
mod scene;
pub mod skills;
pub mod traj;
mod truth;
pub mod world;

pub use dinner::{DinnerConfig, DinnerTask, DinnerTiming, Place};
pub use kitchen::{KitchenConfig, KitchenTask, KitchenTiming, SggNoise};
// The ground truth the simulator writes is grasp-eval's record.
pub use grasp_eval::truth::{
    FrameTruth, GroundTruth, NoiseStats, ObjectRelation, TrueAction, TrueBox, TrueObject,
    TrueRelation,
};
pub use noise::{Confusion, NoiseConfig, ScoreDist};
pub use skills::{OutcomeModel, SkillKind};
pub use world::{SimView, World, WorldConfig};

use grasp_core::input::Header;
use grasp_core::{Frame, Vocab};
use grasp_eval::ActionKey;
use serde::{Deserialize, Serialize};
use std::io::{self, Write};
use thiserror::Error;

/// Most pick-and-places in one demonstration (paper IV-C: 1 to 6 in a row).
pub const MAX_ACTIONS: usize = 6;

/// Why a demonstration cannot be generated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A demonstration has 1 to [`MAX_ACTIONS`] pick-and-places.
    #[error("the number of pick-and-places must be 1 to {max}, got {got}")]
    ActionCount {
        /// The number asked for.
        got: usize,
        /// The most allowed.
        max: usize,
    },
    /// A task names an object the scenario does not have.
    #[error("task {index}: unknown object {object:?} (this scenario has {expected})")]
    UnknownObject {
        /// Position of the task in the list.
        index: usize,
        /// The name given.
        object: String,
        /// The scenario's objects.
        expected: String,
    },
    /// A task names a target the scenario does not have.
    #[error("task {index}: unknown target {target:?} (this scenario has {expected})")]
    UnknownTarget {
        /// Position of the task in the list.
        index: usize,
        /// The name given.
        target: String,
        /// The scenario's targets.
        expected: String,
    },
    /// A task moves an object to where it already is: no relation would change, so
    /// Algorithm 1 would see no action.
    #[error("task {index}: the {object} is already {place}; a place target must differ from the object's current location")]
    NoMove {
        /// Position of the task in the list.
        index: usize,
        /// The object.
        object: String,
        /// Where it already is.
        place: String,
    },
    /// A parameter is out of range (the message names it).
    #[error("invalid configuration: {0}")]
    Config(String),
}

/// One simulated demonstration.
#[derive(Debug, Clone)]
pub struct Demo {
    /// Header of the native stream (source, fps, classes, predicates, agent classes).
    pub header: Header,
    /// Class and predicate names of the frames.
    pub vocab: Vocab,
    /// Detections without ids (the tracker assigns them). Dinner: no relations (the
    /// QSR source makes them). Kitchen: predicate distributions, `subject`/`object`
    /// being positions in `objects`.
    pub frames: Vec<Frame>,
    /// What really happened, to score the learner against.
    pub truth: GroundTruth,
}

impl Demo {
    /// Writes the frames as native JSONL (header line first).
    ///
    /// # Errors
    ///
    /// The writer's error.
    pub fn write_frames<W: Write>(&self, w: W) -> io::Result<()> {
        grasp_core::output::write_jsonl(w, Some(&self.header), &self.frames, &self.vocab)
    }

    /// Writes the ground truth as pretty JSON ([`GroundTruth::write_json`]).
    ///
    /// # Errors
    ///
    /// The writer's error, as serde_json reports it.
    pub fn write_truth<W: Write>(&self, w: W) -> serde_json::Result<()> {
        self.truth.write_json(w)
    }

    /// The true action sequence in the comparable form of [`grasp_eval::action_score`].
    pub fn truth_keys(&self) -> Vec<ActionKey> {
        self.truth.action_keys()
    }
}

/// A scenario and its configuration, tagged by name in JSON:
/// `{"scenario": "dinner", "actions": 4}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "scenario", rename_all = "snake_case")]
pub enum ScenarioConfig {
    /// The dinner table (paper IV-C), the default.
    Dinner(DinnerConfig),
    /// The kitchen seen through a scene-graph model (paper IV-A, IV-B).
    Kitchen(KitchenConfig),
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig::Dinner(DinnerConfig::default())
    }
}

impl ScenarioConfig {
    /// Names accepted by [`from_name`](Self::from_name).
    pub const NAMES: [&'static str; 2] = ["dinner", "kitchen"];

    /// The default configuration of a scenario by name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "dinner" => Some(ScenarioConfig::Dinner(DinnerConfig::default())),
            "kitchen" => Some(ScenarioConfig::Kitchen(KitchenConfig::default())),
            _ => None,
        }
    }

    /// The scenario's name, as [`from_name`](Self::from_name) accepts it.
    pub fn name(&self) -> &'static str {
        match self {
            ScenarioConfig::Dinner(_) => "dinner",
            ScenarioConfig::Kitchen(_) => "kitchen",
        }
    }

    /// Sets the number of random pick-and-places (and drops an explicit task list).
    pub fn set_actions(&mut self, n: usize) {
        match self {
            ScenarioConfig::Dinner(c) => {
                c.actions = n;
                c.tasks = None;
            }
            ScenarioConfig::Kitchen(c) => {
                c.actions = n;
                c.tasks = None;
            }
        }
    }

    /// Sets the movable objects of the dinner table ([`DinnerConfig::objects`],
    /// checked); the kitchen has fixed objects.
    ///
    /// # Errors
    ///
    /// [`SimError::Config`] for a bad list, or any list for the kitchen.
    pub fn set_objects(&mut self, objects: &[String]) -> Result<(), SimError> {
        match self {
            ScenarioConfig::Dinner(c) => {
                c.objects = Some(dinner::check_objects(objects)?);
                Ok(())
            }
            ScenarioConfig::Kitchen(_) => Err(SimError::Config(
                "objects: the kitchen's objects are fixed (cup, bowl, bottle)".into(),
            )),
        }
    }

    /// The detector noise of the scenario.
    pub fn noise_mut(&mut self) -> &mut NoiseConfig {
        match self {
            ScenarioConfig::Dinner(c) => &mut c.noise,
            ScenarioConfig::Kitchen(c) => &mut c.noise,
        }
    }

    /// Generates one demonstration; the same seed gives the same demonstration.
    ///
    /// # Errors
    ///
    /// Those of the scenario's `generate` ([`dinner::generate`], [`kitchen::generate`]).
    pub fn generate(&self, seed: u64) -> Result<Demo, SimError> {
        match self {
            ScenarioConfig::Dinner(c) => dinner::generate(c, seed),
            ScenarioConfig::Kitchen(c) => kitchen::generate(c, seed),
        }
    }
}

/// Rounds to `1 / scale` (e.g. 100 for 0.01). Simulated numbers are rounded so that
/// they print short and parse back to the same `f64` (serde_json's default parser is
/// exact for short decimals), as a detector's float32 output would be.
pub(crate) fn round(x: f64, scale: f64) -> f64 {
    (x * scale).round() / scale
}

/// A box rounded to 0.01 px.
pub(crate) fn round_box(b: grasp_core::BBox) -> grasp_core::BBox {
    grasp_core::BBox::new(
        round(b.x1, 100.0),
        round(b.y1, 100.0),
        round(b.x2, 100.0),
        round(b.y2, 100.0),
    )
}

/// Frame time in seconds, rounded to the microsecond.
pub(crate) fn frame_time(f: usize, fps: f64) -> f64 {
    round(f as f64 / fps, 1e6)
}

/// A frame rate in (0, 1000] frames per second.
pub(crate) fn check_fps(fps: f64) -> Result<(), SimError> {
    if fps.is_finite() && fps > 0.0 && fps <= 1000.0 {
        Ok(())
    } else {
        Err(SimError::Config(format!("fps {fps} must be in (0, 1000]")))
    }
}

/// A number of pick-and-places in 1 to [`MAX_ACTIONS`].
pub(crate) fn check_count(n: usize) -> Result<(), SimError> {
    if (1..=MAX_ACTIONS).contains(&n) {
        Ok(())
    } else {
        Err(SimError::ActionCount {
            got: n,
            max: MAX_ACTIONS,
        })
    }
}
