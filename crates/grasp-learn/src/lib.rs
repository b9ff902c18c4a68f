//! Phase I of GraSP-VLA after the scene graphs: action extraction (Algorithm 1,
//! paper III-C), the streaming learner that runs the whole stage, lifting to typed
//! schemas, the ontology (paper VI), and PDDL and JSON outputs.
//!
//! * [`extract`]: Algorithm 1, online, in episode or literal mode.
//! * [`learner`]: frames in, grounded actions out (alpha, tracking, relation
//!   source, both graphs, extraction).
//! * [`model`]: lifting, ontology, domain and problem.
//! * [`pddl`]: PDDL data types and their text.
//! * [`report`]: JSON report and ontology; atomic file writes.
//! * [`tracking`]: OC-SORT as the learner's tracker, with scene-graph settings.

pub mod amscore;
pub mod extract;
pub mod learner;
pub mod model;
pub mod pddl;
pub mod reid;
pub mod report;
pub mod sam;
pub mod tracking;

pub use extract::{ActionExtractor, ExtractConfig, ExtractMode, GroundedAction};
pub use learner::{
    LearnConfig, LearnError, Learned, Learner, RelationMode, RelationSource, Tracker,
};
pub use model::{ActionModel, Kind, ObjectInfo};
pub use tracking::{Grouping, OcSortTracker, TrackingConfig};
