//! The records Phase I writes and Phase II reads: `report.json`, the action
//! stream (`grasp learn --actions-jsonl`) and `ontology.json`.
//!
//! These are contracts with other programs, so each reader checks the layout's
//! [`REPORT_VERSION`]: a report of another version is refused with a message that
//! names it, rather than misread.

use crate::{Atom, ObjectKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Version of the layout of the report and of action-stream lines.
pub const REPORT_VERSION: u32 = 1;

/// Why a report or a stream line cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Not JSON, or not the layout of its version.
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    /// Written for a layout this program does not know.
    #[error("version {found} is not supported (this grasp reads version {REPORT_VERSION})")]
    Version {
        /// The version the input names.
        found: u64,
    },
    /// A report without its `version`.
    #[error("no \"version\": not a report written by grasp learn")]
    NoVersion,
    /// One action of a report is malformed.
    #[error("action {index}: {source}")]
    Action {
        /// Its position in `actions`.
        index: usize,
        /// What is wrong.
        source: serde_json::Error,
    },
    /// A relation names an object the report's object table lacks.
    #[error("action {index}: object {name:?} is not in the report's \"objects\"")]
    UnknownObject {
        /// The action's index.
        index: usize,
        /// The object's name.
        name: String,
    },
}

/// One object of the demonstration, as the report lists it under its PDDL name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// The node id of the continuous scene graph (the track id).
    pub id: u64,
    /// The class label, as the input named it.
    pub class: String,
    /// Its kind in the ontology.
    pub kind: ObjectKind,
    /// Where the object was in the demonstration: its box (`[x1, y1, x2, y2]`,
    /// pixels) in the first frame it was seen in (its node's first detection), before
    /// any action moved it for an object seen from the start; a static object stays
    /// there. Phase II binds a static
    /// object of a class with several live instances to the one nearest it. Absent
    /// in records of older writers (JSON key `box`).
    #[serde(rename = "box", default, skip_serializing_if = "Option::is_none")]
    pub bbox: Option<[f64; 4]>,
    /// For a movable object, its box when last seen (the end of the demonstration in
    /// a report, the end of the action in a stream line): where the actions left it.
    /// Absent for agents and static objects, and in records of older writers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_box: Option<[f64; 4]>,
    /// `id` is the perception's own id (the input's frames carried ids), not one the
    /// tracker made: a perception that gives stable ids gives this object the same id
    /// in Phase II, which binds by it. Written only when true.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub id_given: bool,
}

impl ObjectRecord {
    /// A record without a demonstrated box and with a tracker's id (goal mode's live
    /// objects, tests).
    pub fn new(id: u64, class: impl Into<String>, kind: ObjectKind) -> ObjectRecord {
        ObjectRecord {
            id,
            class: class.into(),
            kind,
            bbox: None,
            last_box: None,
            id_given: false,
        }
    }
}

/// One grounded action, objects by name: what Algorithm 1 extracted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionRecord {
    /// The functional relation whose episode is the action, `holding(hand_1, knife_4)`.
    pub trigger: Atom,
    /// First frame of the trigger.
    pub start_frame: u64,
    /// Last frame of the trigger.
    pub end_frame: u64,
    /// The frame at which the action was emitted.
    pub emitted_frame: u64,
    /// Confidence of the trigger in the continuous scene graph when it ended.
    pub confidence: f64,
    /// Preconditions `P`.
    pub pre: Vec<Atom>,
    /// Positive effects `E`.
    pub add: Vec<Atom>,
    /// Negative effects `NE`.
    pub del: Vec<Atom>,
}

impl ActionRecord {
    /// Every object name the action mentions, trigger first, each once.
    pub fn names(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for a in std::iter::once(&self.trigger)
            .chain(&self.pre)
            .chain(&self.add)
            .chain(&self.del)
        {
            for n in &a.args {
                if !out.contains(&n.as_str()) {
                    out.push(n);
                }
            }
        }
        out
    }
}

/// An action of the report: the grounded action, its schema and binding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportAction {
    /// Position in the demonstration.
    pub index: usize,
    /// The schema it is an instance of.
    pub schema: String,
    /// Schema parameter -> object name.
    pub binding: BTreeMap<String, String>,
    /// The action itself.
    #[serde(flatten)]
    pub action: ActionRecord,
}

/// `report.json`: the grounded actions in order, the schemas they belong to, the
/// objects, and what the writer adds under `extra` (the parameters used).
///
/// `A` is how the actions are held: a `Vec` when read, or anything that serializes
/// as their sequence, so that a writer can produce them one at a time and the
/// memory of writing a report does not grow with the number of actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report<A = Vec<ReportAction>> {
    /// [`REPORT_VERSION`] when written.
    pub version: u32,
    /// The learned domain's name.
    pub domain: String,
    /// The actions of the (first) demonstration, in order.
    pub actions: A,
    /// The schemas' names, in the domain's order.
    pub schemas: Vec<String>,
    /// Grounded actions behind each schema (all demonstrations).
    pub schema_support: Vec<usize>,
    /// Demonstrations learned from.
    pub demonstrations: usize,
    /// Observations that contradict each other.
    pub conflicts: Vec<String>,
    /// The objects by PDDL name.
    pub objects: BTreeMap<String, ObjectRecord>,
    /// For each schema, in the domain's order, what the demonstrations showed of it
    /// and how far the schema goes beyond that (absent in reports of older writers).
    #[serde(default)]
    pub evidence: Vec<SchemaEvidence>,
    /// The relations found to exclude each other, used to complete delete effects
    /// (absent in reports of older writers).
    #[serde(default)]
    pub mutex_groups: Vec<MutexGroup>,
    /// Anything else the writer records.
    #[serde(default)]
    pub extra: serde_json::Value,
}

/// What was observed of one schema and what it infers beyond that, so a user can
/// tell what the demonstrations showed from what the lifting generalized.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchemaEvidence {
    /// The schema's name.
    pub schema: String,
    /// The type of its moved object (`?o`): a class type, or a kind (`movable`)
    /// when lifting generalized over classes.
    pub object_type: String,
    /// The class types of the objects it was actually seen moving.
    pub object_types_seen: Vec<String>,
    /// The places (relations of `?o` to the destination's reference object) the
    /// moved object was actually taken from, one list per distinct observation, in
    /// PDDL text (`(below ?o ?plate)`).
    pub from_seen: Vec<Vec<String>>,
    /// Whether the schema dropped the place the object is taken from out of its
    /// preconditions, so that it applies from any place, seen or not.
    pub from_generalized: bool,
}

/// Relations that exclude each other: a moved object is in at most one of them
/// towards one reference object (one topological relation per pair at a time), so
/// adding one deletes the others.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MutexGroup {
    /// The reference object's type (`plate`).
    pub reference_type: String,
    /// The predicates of the group, as the domain names them, sorted.
    pub predicates: Vec<String>,
}

/// Refuses a version other than [`REPORT_VERSION`].
fn check_version(v: &serde_json::Value) -> Result<(), ReportError> {
    match v.get("version") {
        None => Err(ReportError::NoVersion),
        Some(x) => match x.as_u64() {
            Some(n) if n == u64::from(REPORT_VERSION) => Ok(()),
            Some(n) => Err(ReportError::Version { found: n }),
            None => Err(ReportError::Json(serde::de::Error::custom(format!(
                "\"version\" must be an integer, got {x}"
            )))),
        },
    }
}

impl Report {
    /// Reads a report, checking its version first.
    ///
    /// # Errors
    ///
    /// [`ReportError::Json`] when `text` is not JSON or not a report's layout; otherwise as
    /// [`Report::from_value`].
    pub fn from_json(text: &str) -> Result<Report, ReportError> {
        Self::from_value(serde_json::from_str(text)?)
    }

    /// [`Report::from_json`] on parsed JSON.
    ///
    /// # Errors
    ///
    /// [`ReportError::NoVersion`] without a `"version"`, [`ReportError::Version`] for another
    /// version, [`ReportError::Action`] naming a malformed action, [`ReportError::Json`] for a
    /// malformed rest (or a non-integer `"version"`, a non-array `"actions"`), and
    /// [`ReportError::UnknownObject`] when an action names an object missing from `"objects"`.
    pub fn from_value(mut v: serde_json::Value) -> Result<Report, ReportError> {
        check_version(&v)?;
        // Each action on its own, so that an error names the action.
        let actions = match v.get_mut("actions").map(serde_json::Value::take) {
            Some(serde_json::Value::Array(a)) => a
                .into_iter()
                .enumerate()
                .map(|(index, a)| {
                    serde_json::from_value(a)
                        .map_err(|source| ReportError::Action { index, source })
                })
                .collect::<Result<Vec<ReportAction>, _>>()?,
            Some(other) => {
                return Err(ReportError::Json(serde::de::Error::custom(format!(
                    "\"actions\" must be an array, got {other}"
                ))))
            }
            None => Vec::new(),
        };
        if let Some(slot) = v.get_mut("actions") {
            *slot = serde_json::Value::Array(Vec::new());
        }
        let mut r: Report = serde_json::from_value(v)?;
        r.actions = actions;
        for a in &r.actions {
            if let Some(n) = a
                .action
                .names()
                .into_iter()
                .find(|n| !r.objects.contains_key(*n))
            {
                return Err(ReportError::UnknownObject {
                    index: a.index,
                    name: n.to_owned(),
                });
            }
        }
        Ok(r)
    }
}

/// One line of the action stream: an action as soon as it is emitted, with the
/// objects it names (lifting needs the whole demonstration, so no schema).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamAction {
    /// [`REPORT_VERSION`]; a line without one is read as the current version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The action.
    #[serde(flatten)]
    pub action: ActionRecord,
    /// The objects it names, with their class and kind as known when it was
    /// emitted (the agent, the objects it moved, the others static).
    pub objects: BTreeMap<String, ObjectRecord>,
}

fn current_version() -> u32 {
    REPORT_VERSION
}

impl StreamAction {
    /// Reads one stream line, checking its version.
    ///
    /// # Errors
    ///
    /// [`ReportError::Json`] when `text` is not JSON; otherwise as [`StreamAction::from_value`].
    pub fn from_json(text: &str) -> Result<StreamAction, ReportError> {
        Self::from_value(serde_json::from_str(text)?)
    }

    /// [`StreamAction::from_json`] on parsed JSON.
    ///
    /// # Errors
    ///
    /// [`ReportError::Version`] when it names another version, [`ReportError::Json`] when it is
    /// not a stream line's layout (or its `"version"` is not an integer), and
    /// [`ReportError::UnknownObject`] when the action names an object missing from `"objects"`.
    pub fn from_value(v: serde_json::Value) -> Result<StreamAction, ReportError> {
        if v.get("version").is_some() {
            check_version(&v)?;
        }
        let s: StreamAction = serde_json::from_value(v)?;
        if let Some(n) = s
            .action
            .names()
            .into_iter()
            .find(|n| !s.objects.contains_key(*n))
        {
            return Err(ReportError::UnknownObject {
                index: 0,
                name: n.to_owned(),
            });
        }
        Ok(s)
    }
}

/// An object in the ontology.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OntologyEntry {
    /// PDDL name.
    pub name: String,
    /// Class label.
    pub class: String,
}

/// `ontology.json` (paper V, Discussion): agents, movable and static objects, each class's kind.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ontology {
    /// The agents.
    pub agents: Vec<OntologyEntry>,
    /// Objects some action moved.
    pub movable: Vec<OntologyEntry>,
    /// The other objects.
    #[serde(rename = "static")]
    pub static_: Vec<OntologyEntry>,
    /// Class -> kind.
    pub classes: BTreeMap<String, ObjectKind>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> serde_json::Value {
        serde_json::json!({
            "version": 1, "domain": "d", "schemas": ["s"], "schema_support": [1],
            "demonstrations": 1, "conflicts": [],
            "objects": {
                "hand_1": {"id": 1, "class": "hand", "kind": "agent"},
                "knife_4": {"id": 4, "class": "knife", "kind": "movable"},
                "plate_2": {"id": 2, "class": "plate", "kind": "static"}
            },
            "actions": [{
                "index": 0, "schema": "s", "binding": {"?a": "hand_1", "?o": "knife_4"},
                "trigger": {"subject": "hand_1", "predicate": "holding", "object": "knife_4"},
                "start_frame": 10, "end_frame": 40, "emitted_frame": 50, "confidence": 0.9,
                "pre": [{"subject": "knife_4", "predicate": "below", "object": "plate_2"}],
                "add": [{"subject": "knife_4", "predicate": "right_of", "object": "plate_2"}],
                "del": [{"subject": "knife_4", "predicate": "below", "object": "plate_2"}]
            }]
        })
    }

    #[test]
    fn round_trip() {
        let r = Report::from_value(report()).unwrap();
        assert_eq!(
            r.actions[0].action.trigger.to_string(),
            "holding(hand_1, knife_4)"
        );
        assert_eq!(r.objects["knife_4"].kind, ObjectKind::Movable);
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(Report::from_json(&text).unwrap(), r);
    }

    #[test]
    fn object_boxes_and_given_ids_are_optional_and_round_trip() {
        // an older writer's record: no box, a tracker's id
        let r = Report::from_value(report()).unwrap();
        assert_eq!(r.objects["plate_2"].bbox, None);
        assert!(!r.objects["plate_2"].id_given);
        let text = serde_json::to_string(&r.objects["plate_2"]).unwrap();
        assert_eq!(text, r#"{"id":2,"class":"plate","kind":"static"}"#);
        let mut v = report();
        v["objects"]["plate_2"]["box"] = serde_json::json!([10.0, 20.0, 110.0, 80.0]);
        v["objects"]["plate_2"]["id_given"] = true.into();
        v["objects"]["knife_4"]["last_box"] = serde_json::json!([1.0, 2.0, 3.0, 4.0]);
        let r = Report::from_value(v).unwrap();
        let plate = &r.objects["plate_2"];
        assert_eq!(plate.bbox, Some([10.0, 20.0, 110.0, 80.0]));
        assert!(plate.id_given);
        assert_eq!(r.objects["knife_4"].last_box, Some([1.0, 2.0, 3.0, 4.0]));
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(Report::from_json(&text).unwrap(), r);
    }

    #[test]
    fn refuses_other_versions_naming_them() {
        let mut v = report();
        v["version"] = 999.into();
        let e = Report::from_value(v.clone()).unwrap_err().to_string();
        assert!(e.contains("version 999"), "{e}");
        v.as_object_mut().unwrap().remove("version");
        assert!(matches!(Report::from_value(v), Err(ReportError::NoVersion)));
        let mut v = report();
        v["objects"].as_object_mut().unwrap().remove("plate_2");
        let e = Report::from_value(v).unwrap_err().to_string();
        assert_eq!(
            e,
            "action 0: object \"plate_2\" is not in the report's \"objects\""
        );
    }

    #[test]
    fn stream_lines() {
        let mut line = report()["actions"][0].clone();
        line["objects"] = report()["objects"].clone();
        let s = StreamAction::from_value(line.clone()).unwrap();
        assert_eq!(s.version, REPORT_VERSION);
        assert_eq!(s.action.names(), ["hand_1", "knife_4", "plate_2"]);
        line["version"] = 2.into();
        let e = StreamAction::from_value(line).unwrap_err().to_string();
        assert!(e.contains("version 2"), "{e}");
    }
}
