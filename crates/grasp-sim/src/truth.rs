//! Ground truth of a simulated demonstration, in the terms the learner produces.
//!
//! Algorithm 1 (paper III-C) turns a functional relation `<agent, holding, o>` into an
//! action whose preconditions P are the topological relations of `o` (as subject)
//! before, whose add effects are the relations after that were not in P, and whose
//! delete effects are the relations of P absent after. The simulator knows the true
//! before and after of every pick-and-place, so it writes each action the same way:
//! [`TrueAction::pre`], [`TrueAction::add`], [`TrueAction::del`].
//!
//! Per frame it also keeps the noiseless boxes and the true relations (for the dinner
//! table, the QSR relations of the noiseless boxes, computed by the same
//! [`grasp_graph::qsr`] code the learner runs on the noisy ones), so that the tracker,
//! the relation source and the continuous graph can be checked stage by stage.

use crate::noise::NoiseStats;
use crate::score::ActionKey;
use grasp_core::{Layer, NodeId};
use serde::{Deserialize, Serialize};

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
    /// The class-level comparable form used by [`crate::score`].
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

    pub(crate) fn describe(&mut self) {
        let list = |v: &[ObjectRelation]| {
            v.iter()
                .map(|r| format!("{} {}", r.predicate, r.other_class))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let after: Vec<ObjectRelation> = self
            .pre
            .iter()
            .filter(|r| !self.del.contains(r))
            .chain(&self.add)
            .cloned()
            .collect();
        self.description = format!(
            "{} {} {}: {} -> {}",
            self.agent_class,
            self.trigger,
            self.object_class,
            list(&self.pre),
            list(&after)
        );
    }
}

/// Everything the simulator knows about a demonstration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// `dinner` or `kitchen`.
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
    /// The true action sequence in the comparable form of [`crate::score`].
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

/// The first and last frame of the run of `rel` in `frames` that contains `at`, if
/// `rel` holds at `at`.
pub(crate) fn run_around(frames: &[FrameTruth], rel: &TrueRelation, at: usize) -> Option<[u64; 2]> {
    let has = |k: usize| frames[k].relations.binary_search(rel).is_ok();
    if at >= frames.len() || !has(at) {
        return None;
    }
    let mut a = at;
    while a > 0 && has(a - 1) {
        a -= 1;
    }
    let mut b = at;
    while b + 1 < frames.len() && has(b + 1) {
        b += 1;
    }
    Some([frames[a].frame, frames[b].frame])
}
