//! Writes frames in the native JSONL format (the inverse of [`crate::input`]).

use crate::input::Header;
use crate::model::{Frame, RelScores};
use crate::vocab::Vocab;
use serde_json::{json, Map, Value};
use std::io::{self, Write};

/// The header line `{"header": {...}}`.
pub fn header_line(h: &Header) -> String {
    let mut m = Map::new();
    if let Some(s) = &h.source {
        m.insert("source".into(), json!(s));
    }
    if let Some(f) = h.fps {
        m.insert("fps".into(), json!(f));
    }
    if !h.classes.is_empty() {
        m.insert("classes".into(), json!(h.classes));
    }
    if !h.predicates.is_empty() {
        m.insert("predicates".into(), json!(h.predicates));
    }
    if let Some(a) = &h.agent_classes {
        m.insert("agent_classes".into(), json!(a));
    }
    json!({ "header": m }).to_string()
}

/// One frame as a native JSON object. Relations refer to ids when the objects have
/// them, else to positions.
pub fn frame_value(f: &Frame, vocab: &Vocab) -> Value {
    let objects: Vec<Value> = f
        .objects
        .iter()
        .map(|o| {
            let mut m = Map::new();
            if let Some(id) = o.id {
                m.insert("id".into(), json!(id));
            }
            m.insert("label".into(), json!(vocab.class_name(o.class)));
            m.insert("box".into(), json!(o.bbox.to_array()));
            m.insert("score".into(), json!(o.score));
            Value::Object(m)
        })
        .collect();
    let end = |i: usize| f.objects[i].id.map_or(json!(i), |id| json!(id));
    let relations: Vec<Value> = f
        .relations
        .iter()
        .map(|r| {
            let mut m = Map::new();
            m.insert("subject".into(), end(r.subject));
            m.insert("object".into(), end(r.object));
            match &r.scores {
                RelScores::Single {
                    predicate,
                    score,
                    layer,
                } => {
                    m.insert("predicate".into(), json!(vocab.predicate_name(*predicate)));
                    m.insert("score".into(), json!(score));
                    if let Some(l) = layer {
                        m.insert("layer".into(), json!(l.as_str()));
                    }
                }
                RelScores::Dist(d) => {
                    let s: Map<String, Value> = d
                        .iter()
                        .map(|(p, x)| (vocab.predicate_name(p).to_owned(), json!(x)))
                        .collect();
                    m.insert("scores".into(), Value::Object(s));
                }
            }
            Value::Object(m)
        })
        .collect();
    let mut m = Map::new();
    m.insert("frame".into(), json!(f.index));
    m.insert("t".into(), json!(f.t));
    m.insert("objects".into(), Value::Array(objects));
    if !relations.is_empty() {
        m.insert("relations".into(), Value::Array(relations));
    }
    Value::Object(m)
}

/// Writes a header line (when given) and one line per frame.
///
/// # Errors
///
/// The first [`io::Error`] of `w`.
pub fn write_jsonl<'a, W: Write>(
    mut w: W,
    header: Option<&Header>,
    frames: impl IntoIterator<Item = &'a Frame>,
    vocab: &Vocab,
) -> io::Result<()> {
    if let Some(h) = header {
        writeln!(w, "{}", header_line(h))?;
    }
    for f in frames {
        serde_json::to_writer(&mut w, &frame_value(f, vocab))?;
        w.write_all(b"\n")?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::{FrameReader, ReaderOptions};

    #[test]
    fn written_frames_read_back_equal() {
        let text = r#"{"header": {"fps": 30, "predicates": ["on", "holding"], "agent_classes": ["hand"]}}
{"frame": 0, "t": 0.0, "objects": [{"id": 1, "label": "hand", "box": [10, 20, 60, 80], "score": 0.91}, {"id": 2, "label": "cup", "box": [100, 120, 140, 180], "score": 0.88}], "relations": [{"subject": 1, "object": 2, "predicate": "holding", "score": 0.74}, {"subject": 2, "object": 1, "scores": {"on": 0.5, "holding": 0.25}}]}
{"frame": 3, "t": 0.1, "objects": [{"id": 2, "label": "cup", "box": [100, 120, 140, 180.5], "score": 0.5}]}
"#;
        let mut r = FrameReader::new(text.as_bytes(), ReaderOptions::default());
        let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
        let mut out = Vec::new();
        write_jsonl(&mut out, Some(r.header()), &frames, r.vocab()).unwrap();
        let mut r2 = FrameReader::new(&out[..], ReaderOptions::default());
        let again: Vec<_> = r2.by_ref().collect::<Result<_, _>>().unwrap();
        assert_eq!(again, frames);
        assert_eq!(r2.header().agent_classes, r.header().agent_classes);
    }
}
