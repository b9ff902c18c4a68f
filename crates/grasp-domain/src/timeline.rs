//! The records of a timeline file (`grasp learn --timeline`), one JSON object per
//! line, each with one key naming its kind.
//!
//! The file is the continuous scene graph's history (paper III-B) made compact:
//! a refined state is written when it changes (run-length encoding: the state holds
//! until the next record of its pair and layer), its confidence when it moves by a
//! [`Header::weight_step`], the tracks' boxes every [`Header::box_every`] frames and
//! only when they moved, and each action of Algorithm 1 (paper III-C) with its
//! trigger episode and windows. A 41-minute stream thus gives a file that grows with
//! what changed, not with the number of frames.
//!
//! Ids are the scene graph's: node ids (track ids), class and predicate ids of the
//! [`Record::Vocab`] records, layers by their index in [`LAYERS`].
//!
//! `grasp-learn`'s recorder writes these records and `grasp-view` reads them back;
//! they live here so that the learner does not depend on the page's crate.

use serde::{Deserialize, Serialize};

/// Version of the record layout; a reader refuses another.
pub const TIMELINE_VERSION: u32 = 1;

/// The layers of the multi-layer graph (paper III-A), in the index order the
/// records use.
pub const LAYERS: [&str; 4] = ["functional", "topological", "part_whole", "attributive"];

/// One line of a timeline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Record {
    /// The first line: version and parameters.
    Timeline(Header),
    /// Names interned since the last vocabulary record.
    Vocab(VocabDelta),
    /// A node appeared, or its majority class changed.
    Node(NodeRec),
    /// A refined state began (`s`: the start of a run).
    S(StateRec),
    /// The confidence of a refined relation moved.
    W(WeightRec),
    /// The boxes of the tracks that moved or appeared, and the nodes forgotten.
    B(BoxRec),
    /// An action of Algorithm 1.
    A(ActionRec),
    /// The last line: the frames seen. A file without it was cut.
    End(EndRec),
}

/// The header: what produced the file and how it was thinned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// [`TIMELINE_VERSION`].
    pub version: u32,
    /// Algorithm 1's window zeta, in frames.
    pub zeta: u64,
    /// Algorithm 1's episode-mode slack, in frames.
    pub slack: u64,
    /// State refinement window theta, in frames.
    pub theta: u32,
    /// Boxes are sampled every this many frames.
    pub box_every: u64,
    /// A box is written again when a coordinate moved by at least this many pixels.
    pub box_move: f64,
    /// A confidence is written again when it moved by at least this much.
    pub weight_step: f64,
}

/// Class and predicate names new since the previous vocabulary record, as
/// `[id, name]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VocabDelta {
    /// New class names.
    #[serde(default)]
    pub classes: Vec<(u32, String)>,
    /// New predicate names.
    #[serde(default)]
    pub predicates: Vec<(u32, String)>,
}

/// `[frame, node, class, agent]`: node `node` has majority class `class` from `frame` on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NodeRec(pub u64, pub u64, pub u32, pub bool);

/// `[frame, subject, object, layer, predicate or null, confidence]`: from `frame`
/// the refined state of the pair in the layer is the predicate (null: no relation),
/// with that confidence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateRec(pub u64, pub u64, pub u64, pub u8, pub Option<u32>, pub f64);

/// `[frame, subject, object, layer, confidence]`: the confidence of the pair's
/// current relation in the layer from `frame` on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WeightRec(pub u64, pub u64, pub u64, pub u8, pub f64);

/// `[frame, [[node, x1, y1, x2, y2], ...], [node, ...]]`: boxes (whole pixels) of the
/// nodes that moved or appeared, then the nodes the scene graph forgot since the
/// previous sample. A node's box is its last detection's while the graph holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxRec(pub u64, pub Vec<(u64, i64, i64, i64, i64)>, pub Vec<u64>);

/// `[subject, predicate, object]` by id.
pub type TripleRec = (u64, u32, u64);

/// One action of Algorithm 1 with the frames it was read from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionRec {
    /// The functional relation whose episode is the action.
    pub trigger: TripleRec,
    /// First frame of the episode.
    pub start: u64,
    /// Last frame of the episode.
    pub end: u64,
    /// The frame it was emitted, where `E` was read.
    pub emitted: u64,
    /// Confidence of the trigger when it ended.
    pub confidence: f64,
    /// The window before the onset that `P` comes from: `[onset - zeta, onset]`
    /// (cut at the stream's first frame; with slack `P` may come from up to slack
    /// frames earlier).
    pub p_window: (u64, u64),
    /// The window after the end that `E` comes from: `[end, emitted]`.
    pub e_window: (u64, u64),
    /// Preconditions `P`.
    pub pre: Vec<TripleRec>,
    /// Effects `E`.
    pub add: Vec<TripleRec>,
    /// Negative effects `NE`.
    pub del: Vec<TripleRec>,
}

/// The frames of the stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndRec {
    /// The first frame's index.
    pub first_frame: u64,
    /// The last frame's index.
    pub last_frame: u64,
    /// Frames read.
    pub frames: u64,
    /// Actions recorded.
    pub actions: u64,
}

impl Record {
    /// The record as one line of JSON (no newline).
    pub fn to_line(&self) -> String {
        // Plain data of numbers and strings: serializing cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_are_one_key_objects_of_arrays() {
        let s = Record::S(StateRec(12, 1, 4, 0, Some(2), 0.75));
        assert_eq!(s.to_line(), r#"{"s":[12,1,4,0,2,0.75]}"#);
        let back: Record = serde_json::from_str(&s.to_line()).unwrap();
        assert_eq!(back, s);
        let b = Record::B(BoxRec(5, vec![(3, 1, 2, 3, 4)], vec![7]));
        assert_eq!(b.to_line(), r#"{"b":[5,[[3,1,2,3,4]],[7]]}"#);
    }

    #[test]
    fn unknown_kinds_are_refused() {
        assert!(serde_json::from_str::<Record>(r#"{"q":[1]}"#).is_err());
        assert!(serde_json::from_str::<Record>(r#"{"s":[1,2,3,0,null,0.5],"b":[]}"#).is_err());
    }
}
