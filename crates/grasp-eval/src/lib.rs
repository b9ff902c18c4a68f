//! The scorers of grasp (`grasp eval`, `grasp bench`, the Python package's `eval_actions`
//! and `eval_domain`), with their typed results. Each is a pure function of its inputs;
//! none prints, reads files or exits.
//!
//! * [`truth`]: the ground truth of a demonstration (`truth.json`, written by `grasp sim`),
//!   the record the action score reads, with its reader and writer.
//! * [`action_score`]: learned actions against the ground truth, at class level: TP / FP /
//!   FN per demonstration and the paper's action accuracy (Table IV, "Action Acc.").
//! * [`model_score`]: a learned PDDL domain against a reference domain, per action and
//!   part, micro and macro precision and recall.
//! * [`transitions`]: the pick-and-place moves a learned domain allows against a table's
//!   true dynamics (transition-level precision, recall and F1).
//! * [`sgg`]: Recall@K and mean Recall@K of a scene-graph model against a COCO-style
//!   ground truth, by Scene-Graph-Benchmark's rules (`grasp eval sgg`).
//!
//! The crate depends on the libraries alone (grasp-core, grasp-domain, grasp-plan): no
//! simulator, server, tokio or ONNX Runtime (`tests/dependencies.rs` checks it, and that
//! the Python extension keeps to the libraries too).

pub mod action_score;
pub mod model_score;
pub mod sgg;
pub mod transitions;
pub mod truth;

pub use action_score::{
    report_keys, score_demo, score_demos, ActionKey, DemoScore, ReportRow, ReportScores, Tally,
    TallySummary,
};
pub use model_score::{ModelScore, ScoreError};
pub use transitions::{TableDynamics, TransitionError, TransitionScore, TransitionSummary};
pub use truth::{
    FrameTruth, GroundTruth, NoiseStats, ObjectRelation, TrueAction, TrueBox, TrueObject,
    TrueRelation,
};
