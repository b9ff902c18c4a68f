//! The actions to reproduce, in the terms of the learned domain.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TaskError {
    #[error("action {index}: {message}")]
    Action { index: usize, message: String },
    #[error("report: {0}")]
    Report(String),
}

/// A relation between two named objects: `right_of(knife_4, plate_2)`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Atom {
    pub predicate: String,
    pub subject: String,
    pub object: String,
}

impl std::fmt::Display for Atom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}({}, {})", self.predicate, self.subject, self.object)
    }
}

/// One learned action: the trigger (`holding(hand_1, knife_4)`), P, E and NE, and the
/// class and kind (agent / movable / static) of each object it names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskAction {
    pub trigger: Atom,
    pub pre: Vec<Atom>,
    pub add: Vec<Atom>,
    pub del: Vec<Atom>,
    /// name -> (class, kind)
    pub objects: BTreeMap<String, (String, String)>,
}

impl TaskAction {
    pub fn class_of(&self, name: &str) -> Option<&str> {
        self.objects.get(name).map(|c| c.0.as_str())
    }

    pub fn describe(&self) -> String {
        let list = |v: &[Atom]| {
            v.iter()
                .map(|a| a.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "{}: {} -> {}",
            self.trigger,
            list(&self.pre),
            list(&self.add)
        )
    }
}

fn atom(v: &Value, index: usize, field: &str) -> Result<Atom, TaskError> {
    let s = |k: &str| {
        v[k].as_str()
            .map(str::to_owned)
            .ok_or_else(|| TaskError::Action {
                index,
                message: format!("{field}.{k}: expected a string"),
            })
    };
    Ok(Atom {
        predicate: s("predicate")?,
        subject: s("subject")?,
        object: s("object")?,
    })
}

/// The class of an object name `<class>_<id>` when the report does not say.
fn class_from_name(name: &str) -> String {
    match name.rsplit_once('_') {
        Some((c, id)) if id.chars().all(|c| c.is_ascii_digit()) => c.to_owned(),
        _ => name.to_owned(),
    }
}

/// One action as the report (or the online stream) writes it; `objects` is the
/// report's object table, if there is one.
pub fn action_from_json(
    v: &Value,
    index: usize,
    objects: Option<&Value>,
) -> Result<TaskAction, TaskError> {
    let list = |field: &str| -> Result<Vec<Atom>, TaskError> {
        v[field]
            .as_array()
            .ok_or_else(|| TaskError::Action {
                index,
                message: format!("{field}: expected an array"),
            })?
            .iter()
            .map(|a| atom(a, index, field))
            .collect()
    };
    let trigger = atom(&v["trigger"], index, "trigger")?;
    let (pre, add, del) = (list("pre")?, list("add")?, list("del")?);
    let mut names = vec![trigger.subject.clone(), trigger.object.clone()];
    for a in pre.iter().chain(&add).chain(&del) {
        names.push(a.subject.clone());
        names.push(a.object.clone());
    }
    let movable: Vec<&str> = add.iter().chain(&del).map(|a| a.subject.as_str()).collect();
    let mut table = BTreeMap::new();
    for n in names {
        let (class, kind) = match objects.and_then(|o| o.get(&n)) {
            Some(o) => (
                o["class"]
                    .as_str()
                    .map_or_else(|| class_from_name(&n), str::to_owned),
                o["kind"].as_str().unwrap_or("static").to_owned(),
            ),
            None => {
                let kind = if n == trigger.subject {
                    "agent"
                } else if movable.contains(&n.as_str()) {
                    "movable"
                } else {
                    "static"
                };
                (class_from_name(&n), kind.to_owned())
            }
        };
        table.insert(n, (class, kind));
    }
    Ok(TaskAction {
        trigger,
        pre,
        add,
        del,
        objects: table,
    })
}

/// The actions of a `report.json`, in order.
pub fn actions_from_report(report: &Value) -> Result<Vec<TaskAction>, TaskError> {
    let actions = report["actions"]
        .as_array()
        .ok_or_else(|| TaskError::Report("no \"actions\" array".into()))?;
    let objects = report.get("objects");
    actions
        .iter()
        .enumerate()
        .map(|(i, a)| action_from_json(a, i, objects))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_report_actions_with_and_without_an_object_table() {
        let a = serde_json::json!({
            "trigger": {"subject": "hand_1", "predicate": "holding", "object": "knife_4"},
            "pre": [{"subject": "knife_4", "predicate": "below", "object": "plate_2"}],
            "add": [{"subject": "knife_4", "predicate": "right_of", "object": "plate_2"}],
            "del": [{"subject": "knife_4", "predicate": "below", "object": "plate_2"}],
        });
        let t = action_from_json(&a, 0, None).unwrap();
        assert_eq!(
            t.objects["knife_4"],
            ("knife".to_string(), "movable".to_string())
        );
        assert_eq!(t.objects["hand_1"].1, "agent");
        assert_eq!(
            t.objects["plate_2"],
            ("plate".to_string(), "static".to_string())
        );
        assert_eq!(
            t.describe(),
            "holding(hand_1, knife_4): below(knife_4, plate_2) -> right_of(knife_4, plate_2)"
        );
        let report = serde_json::json!({"actions": [a], "objects": {"knife_4": {"class": "big knife", "kind": "movable"}}});
        let t = actions_from_report(&report).unwrap();
        assert_eq!(t[0].class_of("knife_4"), Some("big knife"));
        let bad = serde_json::json!({"actions": [{"trigger": {"subject": 1}}]});
        assert!(actions_from_report(&bad)
            .unwrap_err()
            .to_string()
            .contains("action 0"));
    }
}
