//! The record Phase II writes: `results.json` (`grasp run --out`, `grasp demo --view`),
//! read by `grasp view`.
//!
//! Like the report it is a contract with other programs, so it carries its
//! [`RESULTS_VERSION`] and [`RunResults::from_json`] refuses another version with a
//! message that names it, rather than misread it.

use serde::{Deserialize, Serialize};

/// Version of the layout of `results.json`.
pub const RESULTS_VERSION: u32 = 1;

/// Why a results file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// Not JSON, or not the layout of its version.
    #[error("not a grasp run result: {0}")]
    Json(#[from] serde_json::Error),
    /// Written for a layout this program does not know.
    #[error("version {found} is not supported (this grasp reads version {RESULTS_VERSION})")]
    Version {
        /// The version the input names.
        found: u64,
    },
    /// A file without its `version`.
    #[error("no \"version\": not a result written by grasp run")]
    NoVersion,
}

/// One skill call of a Phase II result (`grasp run --out results.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunCall {
    /// The skill's name in the bank.
    pub skill: String,
    /// The attempt of the action, from 0.
    pub attempt: u32,
    /// Bank calls (action chunks).
    pub calls: usize,
    /// Control steps executed.
    pub steps: usize,
    /// Why the run ended: `effects` (its effects held), `policy` (the policy said
    /// done), `timeout` (a time or step limit), `stalled` (the scene stopped changing).
    #[serde(default)]
    pub done_reason: Option<String>,
    /// The bank's own reason when its last reply said done (`completed`,
    /// `time_limit`, ...).
    #[serde(default)]
    pub bank_reason: Option<String>,
    /// Whether the skill's effects held on the live graph afterwards.
    pub effects_seen: bool,
    /// Robot time of the run, in seconds.
    #[serde(default)]
    pub robot_seconds: f64,
    /// Wall time, in seconds.
    #[serde(default)]
    pub seconds: f64,
}

/// One action of a Phase II result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunAction {
    /// Position in the run.
    pub index: usize,
    /// The action as `trigger: P -> E`.
    pub action: String,
    /// The skills it maps to.
    #[serde(default)]
    pub plan: Vec<String>,
    /// `done`, `preconditions_failed`, `effects_missing`, `no_skill`, `bank_error`.
    pub outcome: String,
    /// The preconditions or effects that were not seen.
    #[serde(default)]
    pub missing: Vec<String>,
    /// Why no skill applies.
    #[serde(default)]
    pub reason: Option<String>,
    /// The bank's error.
    #[serde(default)]
    pub message: Option<String>,
    /// Attempts made.
    pub attempts: u32,
    /// Every skill call, across attempts.
    pub calls: Vec<RunCall>,
    /// Wall time, in seconds.
    #[serde(default)]
    pub seconds: f64,
}

/// A Phase II result file, as `grasp run --out` writes it: one record per action
/// (`A`: the orchestrator's results when written, [`RunAction`] when read) and, from
/// `grasp run`, where each object ended (`P`: the simulator's places when written,
/// their names when read).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResults<A = RunAction, P = String> {
    /// One result per action.
    pub actions: Vec<A>,
    /// Where each object ended (`None`: held), when the run knew the table.
    #[serde(default = "none", skip_serializing_if = "Option::is_none")]
    pub places: Option<Vec<(String, Option<P>)>>,
    /// Control steps in all.
    #[serde(default)]
    pub steps: u64,
    /// Whether the task ended as demonstrated, when the run knew the truth.
    #[serde(default = "none")]
    pub task_success: Option<bool>,
    /// [`RESULTS_VERSION`] when written.
    pub version: u32,
}

fn none<T>() -> Option<T> {
    None
}

impl RunResults {
    /// Reads a results file, checking its version first.
    ///
    /// # Errors
    /// Not JSON, a missing or other version, or not the layout of this version.
    pub fn from_json(text: &str) -> Result<RunResults, ResultsError> {
        let v: serde_json::Value = serde_json::from_str(text)?;
        match v.get("version") {
            None => return Err(ResultsError::NoVersion),
            Some(x) => match x.as_u64() {
                Some(n) if n == u64::from(RESULTS_VERSION) => {}
                Some(n) => return Err(ResultsError::Version { found: n }),
                None => {
                    return Err(ResultsError::Json(serde::de::Error::custom(format!(
                        "\"version\" must be an integer, got {x}"
                    ))))
                }
            },
        }
        Ok(serde_json::from_value(v)?)
    }
}

impl<A: Serialize, P: Serialize> RunResults<A, P> {
    /// The results of a run, of this version.
    pub fn new(
        actions: Vec<A>,
        places: Option<Vec<(String, Option<P>)>>,
        steps: u64,
        task_success: Option<bool>,
    ) -> Self {
        RunResults {
            actions,
            places,
            steps,
            task_success,
            version: RESULTS_VERSION,
        }
    }

    /// The file's text: pretty JSON, keys in alphabetical order at every level, and a
    /// newline.
    ///
    /// # Errors
    /// When an action or a place does not serialise.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        // Through a value, whose maps are sorted: the layout `grasp run` always wrote.
        Ok(serde_json::to_string_pretty(&serde_json::to_value(self)?)? + "\n")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_results_file_round_trips_and_another_version_is_refused() {
        let r: RunResults<RunAction, String> = RunResults::new(
            Vec::new(),
            Some(vec![("knife".into(), Some("left_of".into()))]),
            12,
            Some(true),
        );
        let text = r.to_json().unwrap();
        assert_eq!(RunResults::from_json(&text).unwrap(), r);
        let other = text.replace("\"version\": 1", "\"version\": 7");
        assert_eq!(
            RunResults::from_json(&other).unwrap_err().to_string(),
            "version 7 is not supported (this grasp reads version 1)"
        );
        assert!(matches!(
            RunResults::from_json(r#"{"actions": [], "steps": 3}"#),
            Err(ResultsError::NoVersion)
        ));
    }
}
