//! The JSON outputs: the report of grounded actions and the ontology, and atomic
//! writing of every output file.
//!
//! The report is serialized straight from the model to the file (no JSON tree in
//! memory), so writing it costs the same memory for 5 actions or 5,000.

use crate::model::{ActionModel, BoundAction, Kind};
use grasp_core::{Triple, Vocab};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use serde_json::Value;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Version of the report layout; readers (`grasp run`) check it.
pub const REPORT_VERSION: u32 = 1;

/// A relation with object names, as the report writes it.
#[derive(Serialize)]
pub struct NamedTriple<'a> {
    pub subject: std::borrow::Cow<'a, str>,
    pub predicate: &'a str,
    pub object: std::borrow::Cow<'a, str>,
}

impl ActionModel {
    /// The PDDL name of a node (`node_<id>` for a node the model does not know).
    pub fn object_name(&self, id: grasp_core::NodeId) -> std::borrow::Cow<'_, str> {
        match self.objects.get(&id) {
            Some(o) => std::borrow::Cow::Borrowed(o.name.as_str()),
            None => std::borrow::Cow::Owned(crate::model::node_name(id, None)),
        }
    }

    pub fn named<'a>(&'a self, vocab: &'a Vocab, t: &Triple) -> NamedTriple<'a> {
        NamedTriple {
            subject: self.object_name(t.subject),
            predicate: vocab.predicate_name(t.predicate),
            object: self.object_name(t.object),
        }
    }
}

struct ActionView<'a> {
    m: &'a ActionModel,
    vocab: &'a Vocab,
    index: usize,
    b: &'a BoundAction,
}

impl Serialize for ActionView<'_> {
    fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        let (m, v, a) = (self.m, self.vocab, &self.b.action);
        let s = &m.schemas[self.b.schema];
        let named = |ts: &'_ [Triple]| ts.iter().map(|t| m.named(v, t)).collect::<Vec<_>>();
        let binding: Vec<(&str, std::borrow::Cow<'_, str>)> = s
            .parameters
            .iter()
            .zip(&self.b.binding)
            .map(|((var, _), id)| (var.as_str(), m.object_name(*id)))
            .collect();
        let mut map = ser.serialize_map(None)?;
        map.serialize_entry("index", &self.index)?;
        map.serialize_entry("schema", &s.name)?;
        map.serialize_entry(
            "binding",
            &binding
                .into_iter()
                .collect::<std::collections::BTreeMap<_, _>>(),
        )?;
        map.serialize_entry("trigger", &m.named(v, &a.trigger))?;
        map.serialize_entry("start_frame", &a.start_frame)?;
        map.serialize_entry("end_frame", &a.end_frame)?;
        map.serialize_entry("emitted_frame", &a.emitted_frame)?;
        map.serialize_entry("confidence", &a.confidence)?;
        map.serialize_entry("pre", &named(&a.pre))?;
        map.serialize_entry("add", &named(&a.add))?;
        map.serialize_entry("del", &named(&a.del))?;
        map.end()
    }
}

struct ReportView<'a> {
    m: &'a ActionModel,
    vocab: &'a Vocab,
    extra: &'a Value,
}

impl Serialize for ReportView<'_> {
    fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        let m = self.m;
        let mut map = ser.serialize_map(None)?;
        map.serialize_entry("version", &REPORT_VERSION)?;
        map.serialize_entry("domain", &m.domain.name)?;
        struct Actions<'b>(&'b ReportView<'b>);
        impl Serialize for Actions<'_> {
            fn serialize<S: Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
                let r = self.0;
                ser.collect_seq(r.m.actions.iter().enumerate().map(|(index, b)| ActionView {
                    m: r.m,
                    vocab: r.vocab,
                    index,
                    b,
                }))
            }
        }
        map.serialize_entry("actions", &Actions(self))?;
        map.serialize_entry(
            "schemas",
            &m.schemas
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>(),
        )?;
        map.serialize_entry("schema_support", &m.support)?;
        map.serialize_entry("demonstrations", &m.demos)?;
        map.serialize_entry("conflicts", &m.conflicts)?;
        #[derive(Serialize)]
        struct Obj<'b> {
            id: u64,
            class: &'b str,
            kind: Kind,
        }
        let objects: std::collections::BTreeMap<&str, Obj<'_>> = m
            .objects
            .values()
            .map(|o| {
                (
                    o.name.as_str(),
                    Obj {
                        id: o.id,
                        class: &o.class,
                        kind: o.kind,
                    },
                )
            })
            .collect();
        map.serialize_entry("objects", &objects)?;
        map.serialize_entry("extra", self.extra)?;
        map.end()
    }
}

/// Writes the report: ordered grounded actions (trigger, frame span, confidence, P,
/// E, NE, schema and binding), the objects, and the caller's `extra`.
pub fn write_report(
    w: &mut dyn Write,
    m: &ActionModel,
    vocab: &Vocab,
    extra: &Value,
) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, &ReportView { m, vocab, extra })?;
    w.write_all(b"\n")
}

/// The ontology (paper VI): agents, movable and static objects, and each class's kind.
pub fn write_ontology(w: &mut dyn Write, m: &ActionModel) -> std::io::Result<()> {
    #[derive(Serialize)]
    struct Entry<'a> {
        name: &'a str,
        class: &'a str,
    }
    let of = |k: Kind| -> Vec<Entry<'_>> {
        m.objects
            .values()
            .filter(|o| o.kind == k)
            .map(|o| Entry {
                name: &o.name,
                class: &o.class,
            })
            .collect()
    };
    #[derive(Serialize)]
    struct Ontology<'a> {
        agents: Vec<Entry<'a>>,
        movable: Vec<Entry<'a>>,
        #[serde(rename = "static")]
        static_: Vec<Entry<'a>>,
        classes: &'a std::collections::BTreeMap<String, Kind>,
    }
    let o = Ontology {
        agents: of(Kind::Agent),
        movable: of(Kind::Movable),
        static_: of(Kind::Static),
        classes: &m.class_kinds,
    };
    serde_json::to_writer_pretty(&mut *w, &o)?;
    w.write_all(b"\n")
}

/// One output file: its name and how to write it.
pub type OutputFile<'a> = (&'a str, &'a dyn Fn(&mut dyn Write) -> std::io::Result<()>);

/// Writes every file into `dir`, whole or not at all: all go to temporary files
/// first, then each is renamed into place. On error the temporary files are removed.
pub fn write_all_atomic(dir: &Path, files: &[OutputFile<'_>]) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut temps: Vec<(PathBuf, PathBuf)> = Vec::new();
    let result = (|| {
        for (name, write) in files {
            let fin = dir.join(name);
            let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
            temps.push((tmp.clone(), fin));
            let mut f = BufWriter::new(std::fs::File::create(&tmp)?);
            write(&mut f)?;
            f.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        }
        for (tmp, fin) in &temps {
            std::fs::rename(tmp, fin)?;
        }
        Ok(temps.iter().map(|(_, f)| f.clone()).collect())
    })();
    if result.is_err() {
        for (tmp, _) in &temps {
            let _ = std::fs::remove_file(tmp);
        }
    }
    result
}

/// One action as a JSON line, for consumers that act while the demonstration is
/// still being read (`grasp learn --actions-jsonl`, open-ended imitation). Same
/// fields as the report's actions, without the schema (lifting needs the whole
/// demonstration).
pub fn online_action_json(
    a: &crate::GroundedAction,
    name: &dyn Fn(grasp_core::NodeId) -> String,
    vocab: &Vocab,
) -> Value {
    let t = |t: &Triple| serde_json::json!({"subject": name(t.subject), "predicate": vocab.predicate_name(t.predicate), "object": name(t.object)});
    let ts = |v: &[Triple]| v.iter().map(t).collect::<Vec<_>>();
    serde_json::json!({
        "trigger": t(&a.trigger),
        "start_frame": a.start_frame,
        "end_frame": a.end_frame,
        "emitted_frame": a.emitted_frame,
        "confidence": a.confidence,
        "pre": ts(&a.pre),
        "add": ts(&a.add),
        "del": ts(&a.del),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_nothing_on_error() {
        let dir = std::env::temp_dir().join(format!("grasp-atomic-{}", std::process::id()));
        let ok = |w: &mut dyn Write| w.write_all(b"ok");
        let fail = |_: &mut dyn Write| Err(std::io::Error::other("disk full"));
        assert!(write_all_atomic(&dir, &[("a.txt", &ok), ("b.txt", &fail)]).is_err());
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "no partial or temporary file"
        );
        write_all_atomic(&dir, &[("a.txt", &ok), ("b.txt", &ok)]).unwrap();
        assert_eq!(std::fs::read_to_string(dir.join("b.txt")).unwrap(), "ok");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
