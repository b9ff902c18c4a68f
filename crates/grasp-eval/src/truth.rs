//! The ground truth of a demonstration (`truth.json`), in the terms the learner
//! produces: the record the action score ([`crate::action_score`]) reads, with its
//! reader and writer. `grasp sim` (the crate `grasp-sim`) writes it for its simulated
//! demonstrations; another program (a labelled recording, another simulator) may write
//! one too.
//!
//! Algorithm 1 (paper III-C) turns a functional relation `<agent, holding, o>` into an
//! action whose preconditions P are the topological relations of `o` (as subject)
//! before, whose add effects are the relations after that were not in P, and whose
//! delete effects are the relations of P absent after. The truth states each true
//! action the same way: [`TrueAction::pre`], [`TrueAction::add`], [`TrueAction::del`].
//!
//! Per frame it also keeps the noiseless boxes and the true relations, so that the
//! tracker, the relation source and the continuous graph can be checked stage by stage,
//! and what the simulated detector did ([`NoiseStats`]).

use crate::action_score::ActionKey;
use grasp_core::{Layer, NodeId};
use serde::{Deserialize, Serialize};
use std::io::Write;

/// A true object of the scene, with its true id (the tracker's ids differ).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrueObject {
    /// The true id (the tracker's ids differ).
    pub id: NodeId,
    /// The class name.
    pub class: String,
    /// An agent (hand, person): the subject of functional relations.
    pub agent: bool,
    /// Moved during the demonstration at least once, or movable in principle.
    pub movable: bool,
}

/// A true relation between two true objects.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TrueRelation {
    /// The subject's true id.
    pub subject: NodeId,
    /// The predicate name.
    pub predicate: String,
    /// The object's true id.
    pub object: NodeId,
    /// The layer of the relation.
    pub layer: Layer,
}

/// A noiseless box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueBox {
    /// The object's true id.
    pub id: NodeId,
    /// `[x1, y1, x2, y2]` in pixels.
    #[serde(rename = "box")]
    pub bbox: [f64; 4],
}

/// The truth of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// The frame number.
    pub frame: u64,
    /// Noiseless boxes of the objects in view.
    pub boxes: Vec<TrueBox>,
    /// True relations, sorted.
    pub relations: Vec<TrueRelation>,
}

/// One relation of the moved object: `<object, predicate, other>`, e.g. `below plate`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct ObjectRelation {
    /// The predicate, e.g. `below`.
    pub predicate: String,
    /// The true id of the other object.
    pub other: NodeId,
    /// The class of the other object, which the class-level score compares.
    pub other_class: String,
}

/// One true pick-and-place.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueAction {
    /// Position in the demonstration, from 0.
    pub index: usize,
    /// The agent's true id.
    pub agent: NodeId,
    /// The agent's class (`hand`, `person`).
    pub agent_class: String,
    /// The moved object's true id.
    pub object: NodeId,
    /// The moved object's class.
    pub object_class: String,
    /// The functional predicate whose episode is the action (`holding`).
    pub trigger: String,
    /// First frame the hand (or person) is at the object, ready to lift it.
    pub grasp_frame: u64,
    /// Last frame before the hand leaves the placed object.
    pub release_frame: u64,
    /// First and last frame of the true `<agent, trigger, object>` relation around this
    /// action (for the dinner table: IoU of the noiseless boxes, so a few frames wider
    /// than grasp..release). Algorithm 1 reads P zeta frames before the first and E
    /// zeta frames after the last.
    pub holding: [u64; 2],
    /// Topological relations of the object before (P).
    pub pre: Vec<ObjectRelation>,
    /// Relations after that were not before.
    pub add: Vec<ObjectRelation>,
    /// Relations before that are not after.
    pub del: Vec<ObjectRelation>,
    /// Human-readable, e.g. `hand holding fork: below plate -> left_of plate`.
    pub description: String,
}

impl TrueAction {
    /// The class-level comparable form used by [`crate::action_score`].
    pub fn key(&self) -> ActionKey {
        let rel = |v: &[ObjectRelation]| {
            v.iter()
                .map(|r| (r.predicate.clone(), r.other_class.clone()))
                .collect::<Vec<_>>()
        };
        ActionKey::new(
            &self.trigger,
            &self.object_class,
            rel(&self.pre),
            rel(&self.add),
            rel(&self.del),
        )
    }
}

/// What the simulated detector did over a demonstration, to check the noise against the config
/// and to report it next to the learner's results.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NoiseStats {
    /// Frames generated.
    pub frames: u64,
    /// True objects in view, summed over frames.
    pub true_instances: u64,
    /// True objects that came out as detections (after the threshold).
    pub detected: u64,
    /// Dropped by a random miss (not counting occlusions).
    pub missed: u64,
    /// Dropped because occluded.
    pub occluded: u64,
    /// True detections dropped by the threshold alpha.
    pub below_alpha: u64,
    /// True detections that came out with the wrong class.
    pub confused: u64,
    /// False positives drawn, and those that passed the threshold.
    pub false_positives_drawn: u64,
    /// False positives that passed the threshold.
    pub false_positives_kept: u64,
}

/// Everything the simulator knows about a demonstration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// The scenario (`dinner` or `kitchen` for `grasp sim`).
    pub scenario: String,
    /// The seed it was generated from.
    pub seed: u64,
    /// Frames per second.
    pub fps: f64,
    /// `[width, height]` in pixels.
    pub image_size: [f64; 2],
    /// Every true object of the scene.
    pub objects: Vec<TrueObject>,
    /// The pick-and-places in order.
    pub actions: Vec<TrueAction>,
    /// Per frame, same length and order as the demonstration's frames.
    pub frames: Vec<FrameTruth>,
    /// What the simulated detector did.
    pub noise: NoiseStats,
}

impl GroundTruth {
    /// Reads a ground truth record (`truth.json`).
    ///
    /// # Errors
    ///
    /// When `text` is not JSON or not a ground truth record (the error names the
    /// missing or wrong field and its line and column).
    pub fn from_json(text: &str) -> serde_json::Result<GroundTruth> {
        serde_json::from_str(text)
    }

    /// Writes the record as pretty JSON, as `grasp sim` writes `truth.json`.
    ///
    /// # Errors
    ///
    /// When writing fails.
    pub fn write_json<W: Write>(&self, w: W) -> serde_json::Result<()> {
        serde_json::to_writer_pretty(w, self)
    }

    /// The true action sequence in the comparable form of [`crate::action_score`].
    pub fn action_keys(&self) -> Vec<ActionKey> {
        self.actions.iter().map(TrueAction::key).collect()
    }

    /// The true object `id`.
    pub fn object(&self, id: NodeId) -> Option<&TrueObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// The true relations of a layer at a frame (empty past the end).
    pub fn relations_at(&self, frame: usize, layer: Layer) -> Vec<&TrueRelation> {
        self.frames
            .get(frame)
            .map(|f| f.relations.iter().filter(|r| r.layer == layer).collect())
            .unwrap_or_default()
    }

    /// `<subject class, predicate, object class>` of the relations of a layer at a
    /// frame: the class-level state the PDDL problem's init (frame 0) and goal (last
    /// frame) are made of.
    pub fn state_at(&self, frame: usize, layer: Layer) -> Vec<(String, String, String)> {
        let class = |id| self.object(id).map_or("?".to_owned(), |o| o.class.clone());
        let mut v: Vec<_> = self
            .relations_at(frame, layer)
            .into_iter()
            .map(|r| (class(r.subject), r.predicate.clone(), class(r.object)))
            .collect();
        v.sort();
        v
    }

    /// The topological relations of `subject` at `frame`, as `(predicate, object id)`.
    pub fn relations_of(&self, subject: NodeId, frame: usize) -> Vec<(String, NodeId)> {
        self.relations_at(frame, Layer::Topological)
            .into_iter()
            .filter(|r| r.subject == subject)
            .map(|r| (r.predicate.clone(), r.object))
            .collect()
    }
}
