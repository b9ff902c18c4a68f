//! The learner's parameters as the `grasp learn` flags name them, their checks, and the
//! per-input record of the report.
//!
//! The command line and the Python package both build a [`LearnConfig`] from the paper's
//! defaults, then a TOML file, then these flat options, and check it with
//! [`LearnConfig::validate`]; so one name means one parameter everywhere, and a bad value
//! gets the same message from both.

use crate::extract::ExtractMode;
use crate::generalize::{FromPlace, Lift, ModelConfig};
use crate::learner::{LearnConfig, Learned};
use crate::model::Merge;
use crate::tracking::Grouping;
use grasp_graph::qsr::QsrRules;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

/// Upper bound of `extract.zeta` (frames of history kept per relation, so memory).
pub const MAX_ZETA: u64 = 10_000;
/// Upper bound of `extract.slack`.
pub const MAX_SLACK: u64 = 10_000;
/// Upper bound of `graph.theta`.
pub const MAX_THETA: u64 = 10_000;
/// Upper bound of `graph.history_frames`.
pub const MAX_HISTORY_FRAMES: u64 = 100_000;
/// Upper bound of `tracking.reid_window`.
pub const MAX_REID_WINDOW: u64 = 100_000;

/// A parameter out of its range; the message names it and says what was expected.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{0}")]
pub struct InvalidConfig(pub String);

/// The flat parameters of `grasp learn` (one field per flag, `None` keeps the value of the
/// configuration it is applied to). Unknown names are refused when deserialized.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnOptions {
    /// Object detection score threshold alpha (paper: 0.194).
    pub alpha: Option<f64>,
    /// State refinement window theta (paper: 3).
    pub theta: Option<u32>,
    /// Confidence gain sigma per second (paper: 0.5).
    pub sigma: Option<f64>,
    /// Algorithm 1's window zeta in frames (paper: 10).
    pub zeta: Option<u64>,
    /// Frames Algorithm 1 may look past its windows (episode mode; 0 is the paper's).
    pub slack: Option<u64>,
    /// Minimum score of a layer's winning predicate for an edge.
    pub rel_threshold: Option<f64>,
    /// Confidence lost per second while a relation is unseen.
    pub decay: Option<f64>,
    /// Relations whose confidence falls below this are removed.
    pub remove_below: Option<f64>,
    /// Seconds an undetected node is kept.
    pub node_ttl: Option<f64>,
    /// Classes whose nodes are agents.
    pub agent_classes: Option<Vec<String>>,
    /// How Algorithm 1 is applied.
    pub mode: Option<ExtractMode>,
    /// Which detections share a tracker (streams without ids).
    pub tracker_grouping: Option<Grouping>,
    /// Detections above this score start tracks.
    pub tracker_det_thresh: Option<f64>,
    /// Frames a lost track is kept.
    pub tracker_max_age: Option<u32>,
    /// Matches before a new track is output.
    pub tracker_min_hits: Option<u32>,
    /// The paper's choices for the action model (class-level lifting, the observed
    /// from-place, no inferred deletes or negative preconditions, the agent as a
    /// parameter) and `slack = 0`; applied before the other options, so they refine it.
    pub paper: Option<bool>,
    /// What a schema's moved object is typed by.
    pub lift: Option<Lift>,
    /// When the place an object leaves is dropped from a schema's preconditions.
    pub from_place: Option<FromPlace>,
    /// Whether adding a topological relation deletes the others of its mutex group.
    pub mutex_deletes: Option<bool>,
    /// Whether each add effect's atom is a negative precondition.
    pub negative_preconditions: Option<bool>,
    /// Whether the agent is a parameter of each schema.
    pub agent_parameter: Option<bool>,
    /// Which QSR rules make the relations of detection-only input (`auto`, `paper`,
    /// `containers`).
    pub qsr_rules: Option<QsrRules>,
    /// QSR's reference class (the paper's plate; under the container rules a class of
    /// containers known from the start); empty for none.
    pub reference_class: Option<String>,
    /// QSR's paper rules: the least IoU of an agent's and an object's boxes for holding.
    pub holding_iou: Option<f64>,
    /// QSR's container rules: the least share of an object's own area an agent's box
    /// covers for holding.
    pub holding_cover: Option<f64>,
}

impl LearnOptions {
    /// Overrides the fields of `c` that are set here.
    pub fn apply(&self, c: &mut LearnConfig) {
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        set(&mut c.alpha, self.alpha);
        set(&mut c.graph.sigma, self.sigma);
        set(&mut c.frame_graph.rel_threshold, self.rel_threshold);
        set(&mut c.graph.decay_per_s, self.decay);
        set(&mut c.graph.remove_below, self.remove_below);
        set(&mut c.graph.node_ttl_s, self.node_ttl);
        set(&mut c.tracking.ocsort.det_thresh, self.tracker_det_thresh);
        if let Some(t) = self.theta {
            c.graph.theta = t;
        }
        if self.paper == Some(true) {
            c.model = ModelConfig::paper();
            c.extract.slack = 0;
        }
        if let Some(v) = self.lift {
            c.model.lift = v;
        }
        if let Some(v) = self.from_place {
            c.model.from_place = v;
        }
        if let Some(v) = self.mutex_deletes {
            c.model.mutex_deletes = v;
        }
        if let Some(v) = self.negative_preconditions {
            c.model.negative_preconditions = v;
        }
        if let Some(v) = self.agent_parameter {
            c.model.agent_parameter = v;
        }
        if let Some(s) = self.slack {
            c.extract.slack = s;
        }
        if let Some(z) = self.zeta {
            c.extract.zeta = z;
        }
        if let Some(m) = self.mode {
            c.extract.mode = m;
        }
        if let Some(g) = self.tracker_grouping {
            c.tracking.grouping = g;
        }
        if let Some(v) = self.tracker_max_age {
            c.tracking.ocsort.max_age = v;
        }
        if let Some(v) = self.tracker_min_hits {
            c.tracking.ocsort.min_hits = v;
        }
        if let Some(a) = &self.agent_classes {
            c.agent_classes = a.clone();
        }
        if let Some(r) = self.qsr_rules {
            c.qsr.rules = r;
        }
        if let Some(r) = &self.reference_class {
            c.qsr.reference_class = (!r.is_empty()).then(|| r.clone());
        }
        set(&mut c.qsr.holding_iou, self.holding_iou);
        if let Some(v) = self.holding_cover {
            c.qsr.holding_cover = Some(v);
        }
    }
}

impl LearnConfig {
    /// Checks every parameter's range: scores and thresholds in [0, 1], rates and times
    /// non-negative, theta at least 1, the windows under their upper bounds (they bound
    /// memory), and the tracker's own checks.
    ///
    /// # Errors
    ///
    /// [`InvalidConfig`] naming the first parameter out of its range and the range.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let bad = |m: String| Err(InvalidConfig(m));
        for (name, v) in [
            ("alpha", self.alpha),
            ("rel_threshold", self.frame_graph.rel_threshold),
            ("remove_below", self.graph.remove_below),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} = {v}: expected a value in [0, 1]"));
            }
        }
        for (name, v) in [
            ("sigma", self.graph.sigma),
            ("decay", self.graph.decay_per_s),
            ("node_ttl", self.graph.node_ttl_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} = {v}: expected a non-negative number"));
            }
        }
        if self.graph.theta == 0 {
            return bad("theta = 0: the refinement window needs at least one frame".into());
        }
        for (name, v, max) in [
            ("extract.zeta", self.extract.zeta, MAX_ZETA),
            ("extract.slack", self.extract.slack, MAX_SLACK),
            ("graph.theta", u64::from(self.graph.theta), MAX_THETA),
            (
                "graph.history_frames",
                self.graph.history_frames,
                MAX_HISTORY_FRAMES,
            ),
            (
                "tracking.reid_window",
                self.tracking.reid_window,
                MAX_REID_WINDOW,
            ),
        ] {
            if v > max {
                return bad(format!("{name} = {v} is above its upper bound {max}"));
            }
        }
        self.qsr
            .validate()
            .map_err(|e| InvalidConfig(e.to_string()))?;
        self.tracking
            .ocsort
            .validate()
            .map_err(|e| InvalidConfig(format!("tracking.ocsort: {e}")))
    }
}

/// One input's entry of the report's `inputs`: where it came from, its format (or
/// `model` and the model's path), frame span, the frame the initial state was read
/// at, detections under alpha, what a lenient reader or model dropped, and how many
/// actions it gave. (Written inside the report's `extra`, keys in alphabetical order.)
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InputRecord {
    /// The input's name (a path, `<stdin>`).
    pub input: String,
    /// The reader's format, `model` for frames from a model.
    pub format: Option<String>,
    /// The model's path, for frames from a model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Frames learned from.
    pub frames: u64,
    /// Index of the first frame.
    pub first_frame: Option<u64>,
    /// Index of the last frame.
    pub last_frame: Option<u64>,
    /// The frame the initial state was read at.
    pub init_frame: u64,
    /// Detections under alpha.
    pub below_alpha: u64,
    /// What was dropped, by kind (a reader's record always has it; a model's only
    /// when something was).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dropped: Option<BTreeMap<String, u64>>,
    /// Actions it gave.
    pub actions: usize,
}

impl InputRecord {
    /// The record of `input`, read in `format`, from what was `learned`, with
    /// `dropped` as the reader counted it.
    pub fn new(
        input: &str,
        format: Option<&str>,
        learned: &Learned,
        dropped: &BTreeMap<String, usize>,
    ) -> InputRecord {
        InputRecord {
            input: input.to_owned(),
            format: format.map(str::to_owned),
            model: None,
            frames: learned.frames,
            first_frame: learned.first_frame,
            last_frame: learned.last_frame,
            init_frame: learned.init_frame,
            below_alpha: learned.below_alpha,
            dropped: Some(
                dropped
                    .iter()
                    .map(|(k, &n)| (k.clone(), n as u64))
                    .collect(),
            ),
            actions: learned.actions.len(),
        }
    }

    /// The record of frames the model at `model` made from `input`, with what it
    /// `dropped` (left out when nothing was).
    pub fn of_model(
        input: &str,
        model: &str,
        learned: &Learned,
        dropped: BTreeMap<String, u64>,
    ) -> InputRecord {
        InputRecord {
            format: Some("model".to_owned()),
            model: Some(model.to_owned()),
            dropped: (!dropped.is_empty()).then_some(dropped),
            ..InputRecord::new(input, None, learned, &BTreeMap::new())
        }
    }
}

/// The report's `extra` part: the inputs, the merge, the seconds learning took and the
/// parameters used.
pub fn report_extra(
    inputs: Vec<InputRecord>,
    merge: Merge,
    seconds: f64,
    config: &LearnConfig,
) -> serde_json::Value {
    serde_json::json!({
        "inputs": inputs,
        "merge": merge,
        "seconds": seconds,
        "config": config,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_override_only_what_they_set() {
        let o: LearnOptions =
            serde_json::from_str(r#"{"zeta": 7, "mode": "literal", "tracker_grouping": "all"}"#)
                .unwrap();
        let mut c = LearnConfig::default();
        o.apply(&mut c);
        assert_eq!(c.extract.zeta, 7);
        assert_eq!(c.extract.mode, ExtractMode::Literal);
        assert_eq!(c.tracking.grouping, Grouping::All);
        assert_eq!(c.alpha, LearnConfig::default().alpha);
        assert_eq!(c.model, ModelConfig::default());
        let e = serde_json::from_str::<LearnOptions>(r#"{"zetta": 7}"#).unwrap_err();
        assert!(e.to_string().contains("zetta"), "{e}");
    }

    #[test]
    fn paper_comes_first_and_the_model_options_refine_it() {
        let o: LearnOptions =
            serde_json::from_str(r#"{"paper": true, "slack": 2, "lift": "kind"}"#).unwrap();
        let mut c = LearnConfig::default();
        o.apply(&mut c);
        let paper = ModelConfig::paper();
        assert_eq!(c.extract.slack, 2);
        assert_eq!(c.model.lift, Lift::Kind);
        assert_ne!(paper.lift, Lift::Kind);
        assert_eq!(c.model.from_place, paper.from_place);
        assert_eq!(c.model.mutex_deletes, paper.mutex_deletes);
        assert_ne!(c.model.mutex_deletes, ModelConfig::default().mutex_deletes);
    }

    #[test]
    fn validate_names_the_parameter() {
        let mut c = LearnConfig::default();
        assert!(c.validate().is_ok());
        c.alpha = 1.5;
        assert_eq!(
            c.validate().unwrap_err().0,
            "alpha = 1.5: expected a value in [0, 1]"
        );
        c.alpha = 0.2;
        c.extract.zeta = MAX_ZETA + 1;
        assert!(c.validate().unwrap_err().0.contains("extract.zeta"));
        c.extract.zeta = 10;
        c.graph.theta = 0;
        assert!(c.validate().unwrap_err().0.starts_with("theta = 0"));
    }

    /// QSR's parameters are checked with the others: a `[qsr]` table of `--config` (or
    /// a flag) out of range was taken as it was before.
    #[test]
    fn validate_checks_the_qsr_parameters() {
        let mut c = LearnConfig::default();
        c.qsr.holding_iou = 0.0;
        assert_eq!(
            c.validate().unwrap_err().0,
            "qsr config: holding_iou 0 not in (0, 1]"
        );
        let mut c = LearnConfig::default();
        LearnOptions {
            holding_cover: Some(1.5),
            ..LearnOptions::default()
        }
        .apply(&mut c);
        assert!(c.validate().unwrap_err().0.contains("holding_cover 1.5"));
        let mut c = LearnConfig::default();
        LearnOptions {
            qsr_rules: Some(QsrRules::Containers),
            reference_class: Some(String::new()),
            holding_iou: Some(0.2),
            ..LearnOptions::default()
        }
        .apply(&mut c);
        assert!(c.validate().is_ok());
        assert_eq!(c.qsr.rules, QsrRules::Containers);
        assert_eq!(c.qsr.reference_class, None);
        assert_eq!(c.qsr.holding_iou, 0.2);
    }
}
