//! `eval_actions` and `eval_domain`: the two scores of `grasp eval` (learned actions
//! against a simulator's ground truth, paper Table IV; a learned domain against a
//! reference domain), returned as JSON in the layout of `grasp eval --json`.

use grasp_sim::{score_demo, GroundTruth, Tally};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn bad(m: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(m.to_string())
}

/// Scores each report (`report.json` text) against the ground truth (`truth.json` text)
/// at the same position; `labels` name them in messages and in the result.
#[pyfunction]
pub fn eval_actions(
    truths: Vec<String>,
    reports: Vec<String>,
    truth_labels: Vec<String>,
    report_labels: Vec<String>,
) -> PyResult<String> {
    if truths.len() != reports.len() {
        return Err(bad(format!(
            "{} truths for {} reports: give one truth per report",
            truths.len(),
            reports.len()
        )));
    }
    let label = |v: &[String], i: usize, d: &str| v.get(i).cloned().unwrap_or_else(|| d.into());
    let mut tally = Tally::default();
    let mut demos = Vec::new();
    for (i, (t, r)) in truths.iter().zip(&reports).enumerate() {
        let (tl, rl) = (
            label(&truth_labels, i, "<truth>"),
            label(&report_labels, i, "<report>"),
        );
        let truth: GroundTruth = serde_json::from_str(t)
            .map_err(|e| bad(format!("{tl}: not a ground truth file: {e}")))?;
        let report = grasp_domain::Report::from_json(r).map_err(|e| bad(format!("{rl}: {e}")))?;
        let learned = grasp_experiments::pipeline::report_keys(&report);
        let s = score_demo(&learned, &truth.action_keys());
        tally.add(&s);
        demos.push(serde_json::json!({"report": rl, "tp": s.tp, "fp": s.fp, "fn": s.fn_, "all_right": s.all_right}));
    }
    serde_json::to_string(&serde_json::json!({"demos": demos, "total": tally.summary()}))
        .map_err(bad)
}

/// Scores a learned domain (PDDL text) against a reference domain: TP / FP / FN per action
/// and part, micro and macro precision and recall.
#[pyfunction]
pub fn eval_domain(
    py: Python<'_>,
    learned: &crate::plan::PyDomain,
    reference: &crate::plan::PyDomain,
) -> PyResult<String> {
    let s = py
        .detach(|| grasp_sim::model_score::score(learned.domain(), reference.domain()))
        .map_err(bad)?;
    serde_json::to_string(&s).map_err(bad)
}
