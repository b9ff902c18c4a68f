//! The data model of grasp and the formats it reads.
//!
//! Everything downstream (tracking, the scene graphs, action extraction) speaks in
//! these plain types. Class labels and predicates are interned into a [`Vocab`] so
//! that the per-frame hot path compares small integers, not strings.
//!
//! * [`model`]: boxes, detected objects, relation scores, frames, layers.
//! * [`vocab`]: the class and predicate interners.
//! * [`layers`]: the predicate-to-layer table (paper III-A) with per-triplet overrides.
//! * [`input`]: readers for the native JSONL format and REACT dumps, with errors
//!   that name the line and field.
//! * [`letterbox`]: the inverse of the REACT / Ultralytics letterbox, for the boxes
//!   of a model and of a REACT ONNX dump.
//! * [`output`]: the native JSONL writer.
//! * [`files`]: all-or-nothing writes of a run's output files.
//! * [`vote`]: the majority label of a node over its detections.

pub mod files;
#[doc(hidden)]
pub mod fuzzing;
pub mod input;
pub mod layers;
pub mod letterbox;
pub mod model;
pub mod output;
pub mod vocab;
pub mod vote;

pub use layers::{LayerTable, LayerTableError};
pub use model::{
    BBox, ClassId, Dist, Frame, Layer, NodeId, Object, PredId, RelScores, Relation, Triple,
};
pub use vocab::{Interner, Vocab};
pub use vote::Vote;
