//! Phase I of GraSP-VLA after the scene graphs: action extraction (Algorithm 1,
//! paper III-C), the streaming learner that runs the whole stage, lifting to typed
//! schemas, the ontology (paper VI), and PDDL and JSON outputs.
//!
//! * [`extract`]: Algorithm 1, online, in episode or literal mode.
//! * [`learner`]: frames in, grounded actions out (alpha, tracking, relation
//!   source, both graphs, extraction).
//! * [`model`]: lifting, ontology, domain and problem.
//! * [`report`]: the report, ontology and action-stream records (`grasp_domain`'s
//!   types) filled from the model.
//! * [`tracking`]: OC-SORT as the learner's tracker, with scene-graph settings.

pub mod extract;
pub mod learner;
pub mod model;
pub mod reid;
pub mod report;
pub mod sam;
pub mod tracking;

pub use extract::{ActionExtractor, ExtractConfig, ExtractMode, GroundedAction};
pub use learner::{LearnConfig, LearnError, Learned, Learner, RelationMode, Tracker};
pub use model::{ActionModel, ObjectInfo};
pub use tracking::{Grouping, OcSortTracker, TrackingConfig};
