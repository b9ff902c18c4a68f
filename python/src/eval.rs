//! `eval_actions` and `eval_domain`: the two scores of `grasp eval` (learned actions
//! against a demonstration's ground truth, paper Table IV; a learned domain against a
//! reference domain), by grasp-eval's scorers, returned as JSON in the layout of `grasp
//! eval --json`.

use grasp_eval::{GroundTruth, ReportScores};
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
    let mut scores = ReportScores::default();
    for (i, (t, r)) in truths.iter().zip(&reports).enumerate() {
        let (tl, rl) = (
            label(&truth_labels, i, "<truth>"),
            label(&report_labels, i, "<report>"),
        );
        let truth = GroundTruth::from_json(t)
            .map_err(|e| bad(format!("{tl}: not a ground truth file: {e}")))?;
        let report = grasp_domain::Report::from_json(r).map_err(|e| bad(format!("{rl}: {e}")))?;
        scores.add(rl, &report, &truth);
    }
    // Through a serde_json::Value, whose objects keep their keys sorted, as grasp eval's.
    serde_json::to_value(&scores)
        .and_then(|v| serde_json::to_string(&v))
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
        .detach(|| grasp_eval::model_score::score(learned.domain(), reference.domain()))
        .map_err(bad)?;
    serde_json::to_string(&s).map_err(bad)
}
