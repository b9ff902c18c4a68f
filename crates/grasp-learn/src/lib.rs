//! Phase I of GraSP-VLA after the scene graphs: action extraction (Algorithm 1,
//! paper III-C) over the continuous scene graph, the streaming learner that runs the
//! whole stage, lifting to typed schemas, the ontology (paper V, Discussion), and the
//! PDDL domain and problem (as `grasp_domain`'s types) and report records.
//!
//! * [`extract`]: Algorithm 1, online, in episode or literal mode, with the
//!   episode-mode slack that departs from the paper's fixed windows.
//! * [`learner`]: frames in, grounded actions out (alpha, tracking, relation
//!   source, the multi-layer and continuous graphs, extraction).
//! * [`model`]: lifting, ontology, domain and problem.
//! * [`generalize`]: schemas beyond the demonstration: over kinds, from any place,
//!   complete deletes from mutex groups, safe negative preconditions.
//! * [`options`]: the parameters as the `grasp learn` flags name them, their checks,
//!   the per-input record of the report.
//! * [`pipeline`]: the loop every front end drives (a reader, a model, Python,
//!   frames in memory): the learner, the timeline and an action sink, the header's
//!   rules, and why a demonstration gave nothing.
//! * [`sam`]: merging several demonstrations as safe action-model learning does.
//! * [`report`]: the report, ontology and action-stream records (`grasp_domain`'s
//!   types) filled from the model.
//! * [`tracking`]: OC-SORT as the learner's tracker, with scene-graph settings.
//! * [`timeline`]: the compact history of the scene graph and the actions that
//!   `grasp learn --timeline` streams for `grasp view`.
//! * [`reid`]: re-identification of a lost node by class, behind the tracker.

pub mod extract;
pub mod generalize;
pub mod learner;
pub mod model;
pub mod options;
pub mod pipeline;
pub mod reid;
pub mod report;
pub mod sam;
pub mod timeline;
pub mod tracking;

pub use extract::{ActionExtractor, ExtractConfig, ExtractMode, Fruitless, GroundedAction};
pub use generalize::{FromPlace, Lift, ModelConfig};
pub use learner::{LearnConfig, LearnError, Learned, Learner, RelationMode, Tracker};
pub use model::{ActionModel, ObjectInfo};
pub use options::{InputRecord, InvalidConfig, LearnOptions};
pub use pipeline::{ActionSink, Finished, Hint, JsonLines, Pipeline, PipelineError, Progress};
pub use timeline::{TimelineOptions, TimelineRecorder};
pub use tracking::{Grouping, OcSortTracker, TrackingConfig};
