//! The actions to reproduce, in the terms of the learned domain.
//!
//! Read from `grasp learn`'s report or its action stream (the versioned records of
//! `grasp_domain::report`), or made from a plan step in goal mode. Every object an
//! action names comes with its class and kind from the record itself, never
//! guessed from its name.

use grasp_domain::{ActionRecord, Atom, ObjectRecord, Report, ReportError, StreamAction};
use std::collections::BTreeMap;

/// One learned action: the trigger (`holding(hand_1, knife_4)`), P, E and NE, and the
/// class and kind (agent / movable / static) of each object it names.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskAction {
    /// The functional relation whose episode the action is.
    pub trigger: Atom,
    /// Preconditions `P`.
    pub pre: Vec<Atom>,
    /// Positive effects `E`.
    pub add: Vec<Atom>,
    /// Negative effects `NE`.
    pub del: Vec<Atom>,
    /// The objects it names, by PDDL name.
    pub objects: BTreeMap<String, ObjectRecord>,
}

impl TaskAction {
    /// An action from its record and an object table that names every object of it
    /// (checked by the record readers of `grasp_domain`).
    fn from_record(a: ActionRecord, table: &BTreeMap<String, ObjectRecord>) -> TaskAction {
        let objects = a
            .names()
            .into_iter()
            .filter_map(|n| Some((n.to_owned(), table.get(n)?.clone())))
            .collect();
        TaskAction {
            trigger: a.trigger,
            pre: a.pre,
            add: a.add,
            del: a.del,
            objects,
        }
    }

    /// The actions of a report, in order.
    pub fn from_report(report: &Report) -> Vec<TaskAction> {
        report
            .actions
            .iter()
            .map(|a| Self::from_record(a.action.clone(), &report.objects))
            .collect()
    }

    /// The action of one stream line.
    pub fn from_stream(s: StreamAction) -> TaskAction {
        Self::from_record(s.action, &s.objects)
    }

    /// The actions of a report, or the one action of a stream line, from JSON text;
    /// the version is checked either way.
    ///
    /// # Errors
    ///
    /// [`ReportError`] when the text is not JSON, not a report or a stream line, or of
    /// another version.
    pub fn from_json(text: &str) -> Result<Vec<TaskAction>, ReportError> {
        Self::from_value(serde_json::from_str(text)?)
    }

    /// The actions of a report, or the one action of a stream line, from its JSON
    /// value (already parsed); the version is checked either way.
    ///
    /// # Errors
    /// A record of another version, or one that is not the layout of its version.
    pub fn from_value(v: serde_json::Value) -> Result<Vec<TaskAction>, ReportError> {
        if v.get("actions").is_some() {
            Ok(Self::from_report(&Report::from_value(v)?))
        } else {
            Ok(vec![Self::from_stream(StreamAction::from_value(v)?)])
        }
    }

    /// The class of an object the action names.
    pub fn class_of(&self, name: &str) -> Option<&str> {
        self.objects.get(name).map(|o| o.class.as_str())
    }

    /// `trigger: P -> E`, for messages and results.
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use grasp_domain::ObjectKind;

    /// A report-like stream line: `obj` moves from `from` to `to` of the plate.
    pub(crate) fn line(obj: &str, from: &str, to: &str) -> serde_json::Value {
        let o = format!("{obj}_4");
        serde_json::json!({
            "trigger": {"subject": "hand_1", "predicate": "holding", "object": o},
            "start_frame": 10, "end_frame": 40, "emitted_frame": 50, "confidence": 0.9,
            "pre": [{"subject": o, "predicate": from, "object": "plate_2"}],
            "add": [{"subject": o, "predicate": to, "object": "plate_2"}],
            "del": [{"subject": o, "predicate": from, "object": "plate_2"}],
            "objects": {
                "hand_1": {"id": 1, "class": "hand", "kind": "agent"},
                o.clone(): {"id": 4, "class": obj, "kind": "movable"},
                "plate_2": {"id": 2, "class": "plate", "kind": "static"}
            }
        })
    }

    #[test]
    fn reads_reports_and_stream_lines() {
        let t = TaskAction::from_json(&line("knife", "below", "right_of").to_string()).unwrap();
        let t = &t[0];
        assert_eq!(t.objects["knife_4"].class, "knife");
        assert_eq!(t.objects["hand_1"].kind, ObjectKind::Agent);
        assert_eq!(t.objects["plate_2"].kind, ObjectKind::Static);
        assert_eq!(
            t.describe(),
            "holding(hand_1, knife_4): below(knife_4, plate_2) -> right_of(knife_4, plate_2)"
        );
        let mut a = line("knife", "below", "right_of");
        let objects = a.as_object_mut().unwrap().remove("objects").unwrap();
        a["index"] = 0.into();
        a["schema"] = "s".into();
        a["binding"] = serde_json::json!({});
        let mut objects = objects;
        objects["knife_4"]["class"] = "big knife".into();
        let report = serde_json::json!({
            "version": 1, "domain": "d", "actions": [a], "schemas": ["s"],
            "schema_support": [1], "demonstrations": 1, "conflicts": [], "objects": objects
        });
        let t = TaskAction::from_json(&report.to_string()).unwrap();
        assert_eq!(t[0].class_of("knife_4"), Some("big knife"));
        let mut bad = report.clone();
        bad["version"] = 999.into();
        let e = TaskAction::from_json(&bad.to_string())
            .unwrap_err()
            .to_string();
        assert!(e.contains("version 999"), "{e}");
        let bad = serde_json::json!({"actions": [{"trigger": {"subject": 1}}], "version": 1});
        let e = TaskAction::from_json(&bad.to_string())
            .unwrap_err()
            .to_string();
        assert!(e.contains("action 0"), "{e}");
    }
}
