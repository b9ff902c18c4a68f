//! The JSON outputs: the report of grounded actions and the ontology, and atomic
//! writing of every output file.

use crate::model::{ActionModel, Kind};
use grasp_core::{Triple, Vocab};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Version of the report layout; readers (`grasp run`) check it.
pub const REPORT_VERSION: u32 = 1;

fn triple(m: &ActionModel, vocab: &Vocab, t: &Triple) -> Value {
    let name = |id| {
        m.objects
            .get(&id)
            .map_or_else(|| format!("node_{id}"), |o| o.name.clone())
    };
    json!({
        "subject": name(t.subject),
        "predicate": vocab.predicate_name(t.predicate),
        "object": name(t.object),
    })
}

/// The report: ordered grounded actions (trigger, frame span, confidence, P, E, NE,
/// schema and binding), the objects, and whatever the caller adds under `extra`.
pub fn report_json(m: &ActionModel, vocab: &Vocab, extra: Value) -> Value {
    let actions: Vec<Value> = m
        .actions
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let a = &b.action;
            let s = &m.schemas[b.schema];
            let binding: serde_json::Map<String, Value> = s
                .parameters
                .iter()
                .zip(&b.binding)
                .map(|((v, _), id)| {
                    (
                        v.clone(),
                        json!(m
                            .objects
                            .get(id)
                            .map_or_else(|| format!("node_{id}"), |o| o.name.clone())),
                    )
                })
                .collect();
            json!({
                "index": i,
                "schema": s.name,
                "binding": binding,
                "trigger": triple(m, vocab, &a.trigger),
                "start_frame": a.start_frame,
                "end_frame": a.end_frame,
                "emitted_frame": a.emitted_frame,
                "confidence": a.confidence,
                "pre": a.pre.iter().map(|t| triple(m, vocab, t)).collect::<Vec<_>>(),
                "add": a.add.iter().map(|t| triple(m, vocab, t)).collect::<Vec<_>>(),
                "del": a.del.iter().map(|t| triple(m, vocab, t)).collect::<Vec<_>>(),
            })
        })
        .collect();
    let objects: serde_json::Map<String, Value> = m
        .objects
        .values()
        .map(|o| {
            (
                o.name.clone(),
                json!({"id": o.id, "class": o.class, "kind": o.kind}),
            )
        })
        .collect();
    json!({
        "version": REPORT_VERSION,
        "domain": m.domain.name,
        "actions": actions,
        "schemas": m.schemas.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "objects": objects,
        "extra": extra,
    })
}

/// The ontology (paper VI): agents, movable and static objects, and each class's kind.
pub fn ontology_json(m: &ActionModel) -> Value {
    let of = |k: Kind| -> Vec<Value> {
        m.objects
            .values()
            .filter(|o| o.kind == k)
            .map(|o| json!({"name": o.name, "class": o.class}))
            .collect()
    };
    json!({
        "agents": of(Kind::Agent),
        "movable": of(Kind::Movable),
        "static": of(Kind::Static),
        "classes": m.class_kinds,
    })
}

/// Writes every `(file name, contents)` into `dir`, whole or not at all: all
/// contents go to temporary files first, then each is renamed into place. On error
/// the temporary files are removed.
pub fn write_all_atomic(dir: &Path, files: &[(&str, String)]) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut temps: Vec<(PathBuf, PathBuf)> = Vec::new();
    let result = (|| {
        for (name, text) in files {
            let fin = dir.join(name);
            let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
            temps.push((tmp.clone(), fin));
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()?;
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
