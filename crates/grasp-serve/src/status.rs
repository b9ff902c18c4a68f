//! What the robot is told with every reply: the `grasp` entry.

use grasp_openpi::Value;
use grasp_orchestrator::{ActionOutcome, ActionResult};

/// Where the task stands, as the reply's `grasp.phase` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Perception is settling before the first action (the orchestrator's first
    /// look at the scene).
    Starting,
    /// Watching the live graph for the action's preconditions (paper III-D).
    CheckingPreconditions,
    /// A skill runs: the reply carries its action chunk.
    Acting,
    /// A skill said done; perception settles before its effects are checked.
    Settling,
    /// The task is over (the reply also says `done: true`).
    Done,
}

impl Phase {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Starting => "starting",
            Phase::CheckingPreconditions => "checking_preconditions",
            Phase::Acting => "acting",
            Phase::Settling => "settling",
            Phase::Done => "done",
        }
    }
}

/// How a finished action ended, in one word: `done`, `skipped` (its preconditions
/// were not seen, the paper's rule) or `failed` (effects missing, no skill, a bank
/// error).
pub fn outcome_word(o: &ActionOutcome) -> &'static str {
    match o {
        ActionOutcome::Done => "done",
        ActionOutcome::PreconditionsFailed { .. } => "skipped",
        _ => "failed",
    }
}

/// One finished action as the robot sees it: `index`, `action`, `outcome` (one
/// word), `message` (the outcome in words), `skills` (the skill runs made).
pub fn result_value(r: &ActionResult) -> Value {
    Value::map([
        ("index", Value::from(r.index as i64)),
        ("action", Value::from(r.action.as_str())),
        ("outcome", Value::from(outcome_word(&r.outcome))),
        ("message", Value::from(r.outcome.to_string())),
        (
            "skills",
            Value::Array(
                r.calls
                    .iter()
                    .map(|c| {
                        Value::map([
                            ("skill", Value::from(c.skill.as_str())),
                            ("attempt", Value::from(c.attempt as i64)),
                            ("effects_seen", Value::Bool(c.effects_seen)),
                        ])
                    })
                    .collect(),
            ),
        ),
    ])
}

/// The task's state, shared by the task thread and the environment it drives.
#[derive(Debug, Clone)]
pub struct Status {
    /// The action being reproduced (its index in the task), when known (goal mode
    /// plans its steps as it goes).
    pub action: Option<usize>,
    /// Actions in the task (0 in goal mode: the plan decides).
    pub actions: usize,
    /// The skill running or last run for this action.
    pub skill: Option<String>,
    /// Its attempt, from 0.
    pub attempt: u32,
    /// The phase.
    pub phase: Phase,
    /// The last finished action.
    pub last: Option<Value>,
    /// The last finished skill run: `skill`, `attempt`, `done_reason` (`effects`,
    /// `policy`, `timeout`, `stalled`), `effects_seen`, `robot_seconds`.
    pub last_skill: Option<Value>,
    /// What binding the task's objects to live instances could not settle
    /// ([`grasp_orchestrator::BindingWarning`], in words); `warnings` on the wire
    /// when there are some.
    pub warnings: Vec<String>,
}

impl Status {
    /// The status of a task of `actions` actions, before the first look.
    pub fn new(actions: usize) -> Status {
        Status {
            action: None,
            actions,
            skill: None,
            attempt: 0,
            phase: Phase::Starting,
            last: None,
            last_skill: None,
            warnings: Vec::new(),
        }
    }

    /// The reply's `grasp` map; `hold` is set on replies asking the robot to hold
    /// still for that many control steps.
    pub fn to_value(&self, hold: Option<usize>) -> Value {
        let mut v = Value::map([
            ("phase", Value::from(self.phase.as_str())),
            (
                "action",
                self.action.map_or(Value::Nil, |i| Value::from(i as i64)),
            ),
            ("actions", Value::from(self.actions as i64)),
            (
                "skill",
                self.skill.as_deref().map_or(Value::Nil, Value::from),
            ),
            ("attempt", Value::from(self.attempt as i64)),
        ]);
        if let Some(h) = hold {
            v.insert("hold", Value::from(h as i64));
        }
        if let Some(l) = &self.last {
            v.insert("last", l.clone());
        }
        if let Some(l) = &self.last_skill {
            v.insert("last_skill", l.clone());
        }
        if !self.warnings.is_empty() {
            let w = self.warnings.iter().map(|w| Value::from(w.as_str()));
            v.insert("warnings", Value::Array(w.collect()));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binding_warnings_reach_the_robot_only_when_there_are_some() {
        let mut s = Status::new(4);
        assert_eq!(s.to_value(None).get("warnings"), None);
        s.warnings = vec!["bin_10 is bound by class alone".into()];
        assert_eq!(
            s.to_value(None).get("warnings"),
            Some(&Value::Array(vec![Value::from(
                "bin_10 is bound by class alone"
            )]))
        );
    }
}
