//! The robot's perception inside its observation: native frames under
//! `grasp/frame` (one frame) or `grasp/frames` (the frames seen since the previous
//! reply, oldest first).
//!
//! Each frame is the same object as one line of the native JSON Lines input
//! (README, "Input"): `frame` (strictly increasing, across requests too), optional
//! `t`, `objects` with `label`, `box`, `score` and optional `id`, optional
//! `relations`. It may come as a msgpack map or as the JSON text of that line; both
//! go through `grasp-core`'s native reader, so its checks and error messages
//! (`line 2 (frame 12), objects[3].box: x2 < x1`, lines counted within the request)
//! are the same as for a file.
//!
//! The orchestrator's vocabulary is fixed when a task starts (the task's classes,
//! the perception's agent and reference classes, the predicates the task names):
//! objects of other classes and relations with other predicates do not concern the
//! task and are dropped, so the ids of every frame agree with the live graph's.

use grasp_bank::Value;
use grasp_core::input::{Format, FrameReader, ReaderOptions};
use grasp_core::{Dist, Frame, PredId, RelScores, Vocab};
use serde_json::Value as Json;
use std::sync::Arc;

/// The observation key of one native frame.
pub const FRAME_KEY: &str = "grasp/frame";
/// The observation key of a list of native frames.
pub const FRAMES_KEY: &str = "grasp/frames";
/// The most frames one request may carry (a 50-step chunk at most needs 50; this
/// leaves room for slow control loops).
pub const MAX_FRAMES_PER_REQUEST: usize = 1024;
/// Deepest nesting of a frame given as a msgpack map (a native frame needs 4).
const MAX_DEPTH: usize = 16;

/// Reads the frames of each request of one task, checking that frame numbers keep
/// increasing from one request to the next.
#[derive(Debug, Clone)]
pub struct FrameParser {
    vocab: Vocab,
    classes: usize,
    predicates: usize,
    fps: f64,
    last: Option<u64>,
}

impl FrameParser {
    /// A parser whose frames refer to `vocab` (the task's; names outside it are
    /// dropped), timing frames without `t` at `fps`.
    pub fn new(vocab: Vocab, fps: f64) -> FrameParser {
        FrameParser {
            classes: vocab.classes.len(),
            predicates: vocab.predicates.len(),
            vocab,
            fps,
            last: None,
        }
    }

    /// The number the next frame must have at least (after the last one read).
    pub fn next_index(&self) -> u64 {
        self.last.map_or(0, |l| l + 1)
    }

    /// The frames of one observation: an error (in words, naming the key, the frame
    /// and the field) when there is none, when one is malformed, or when the first
    /// does not come after the previous request's last.
    pub fn parse(&mut self, obs: &Value) -> Result<Vec<Frame>, String> {
        let (key, items): (&str, Vec<&Value>) = match (obs.get(FRAME_KEY), obs.get(FRAMES_KEY)) {
            (Some(_), Some(_)) => {
                return Err(format!(
                    "the observation has both `{FRAME_KEY}` and `{FRAMES_KEY}`: send one"
                ))
            }
            (Some(f), None) => (FRAME_KEY, vec![f]),
            (None, Some(Value::Array(a))) => (FRAMES_KEY, a.iter().collect()),
            (None, Some(v)) => {
                return Err(format!(
                    "`{FRAMES_KEY}` must be an array of native frames, got {}",
                    v.kind()
                ))
            }
            (None, None) => {
                return Err(format!(
                    "the observation carries no perception: send `{FRAME_KEY}` (one native frame: objects with labels, boxes, scores) or `{FRAMES_KEY}` (the frames seen since the last reply)"
                ))
            }
        };
        if items.is_empty() {
            return Err(format!(
                "`{FRAMES_KEY}` is empty: send at least the frame seen now"
            ));
        }
        if items.len() > MAX_FRAMES_PER_REQUEST {
            return Err(format!(
                "`{FRAMES_KEY}` holds {} frames, over the bound of {MAX_FRAMES_PER_REQUEST} per request",
                items.len()
            ));
        }
        let mut text = String::new();
        for (i, item) in items.iter().enumerate() {
            let line = match item {
                Value::Str(s) => {
                    if s.contains('\n') {
                        return Err(format!(
                            "{key}[{i}]: a frame given as text must be one JSON line"
                        ));
                    }
                    s.clone()
                }
                Value::Map(_) => to_json(item, 0)
                    .map_err(|m| format!("{key}[{i}]: {m}"))?
                    .to_string(),
                v => {
                    return Err(format!(
                        "{key}[{i}]: a frame must be a map (or its JSON text), got {}",
                        v.kind()
                    ))
                }
            };
            text.push_str(&line);
            text.push('\n');
        }
        let opts = ReaderOptions {
            format: Some(Format::Native),
            fps: Some(self.fps),
            ..ReaderOptions::default()
        };
        let mut reader = FrameReader::with_vocab(
            std::io::Cursor::new(text.into_bytes()),
            opts,
            std::mem::take(&mut self.vocab),
        );
        let mut frames = Vec::with_capacity(items.len());
        let mut failed = None;
        for f in reader.by_ref() {
            match f {
                Ok(f) => frames.push(f),
                Err(e) => {
                    failed = Some(e.to_string());
                    break;
                }
            }
        }
        self.vocab = reader.into_vocab();
        if let Some(e) = failed {
            return Err(format!("{key} (lines count the request's frames): {e}"));
        }
        if frames.is_empty() {
            return Err(format!(
                "{key}: no frame in it (a header line only?): send at least the frame seen now"
            ));
        }
        if let (Some(last), Some(first)) = (self.last, frames.first()) {
            if first.index <= last {
                return Err(format!(
                    "{key}: frame {} comes after frame {last} of the previous request: frames must increase (observations out of order?)",
                    first.index
                ));
            }
        }
        self.last = frames.last().map(|f| f.index);
        for f in &mut frames {
            self.restrict(f);
        }
        Ok(frames)
    }

    /// Drops the objects and relation scores outside the task's vocabulary.
    fn restrict(&self, f: &mut Frame) {
        let classes = self.classes as u32;
        let preds = self.predicates as u32;
        f.retain_objects(|o| o.class < classes);
        // The last list restricted and what is left of it, so that the frame's
        // distributions keep sharing one list (and the scores are filtered in place).
        type List = Arc<[PredId]>;
        let mut last: Option<(List, List)> = None;
        f.relations.retain_mut(|r| match &mut r.scores {
            RelScores::Single { predicate, .. } => *predicate < preds,
            RelScores::Dist(d) => {
                if d.preds.iter().any(|&p| p >= preds) {
                    if d.scores.len() == d.preds.len() {
                        let kept = match &last {
                            Some((from, kept)) if Arc::ptr_eq(from, &d.preds) => kept.clone(),
                            _ => {
                                let kept: List =
                                    d.preds.iter().copied().filter(|&p| p < preds).collect();
                                last = Some((d.preds.clone(), kept.clone()));
                                kept
                            }
                        };
                        let mut i = 0;
                        let from = &d.preds;
                        d.scores.retain(|_| {
                            i += 1;
                            from[i - 1] < preds
                        });
                        d.preds = kept;
                    } else {
                        *d = Dist::from_pairs(d.iter().filter(|&(p, _)| p < preds));
                    }
                }
                !d.is_empty()
            }
        });
    }
}

/// A msgpack value as JSON, for the native reader: maps with str keys, arrays,
/// numbers, strings, bools, nil.
fn to_json(v: &Value, depth: usize) -> Result<Json, String> {
    if depth > MAX_DEPTH {
        return Err(format!("nested deeper than {MAX_DEPTH} levels"));
    }
    Ok(match v {
        Value::Nil => Json::Null,
        Value::Bool(b) => Json::Bool(*b),
        Value::Int(i) => Json::from(*i),
        Value::UInt(u) => Json::from(*u),
        Value::Float(x) => serde_json::Number::from_f64(*x)
            .map(Json::Number)
            .ok_or_else(|| format!("the number {x} is not finite"))?,
        Value::Str(s) => Json::String(s.clone()),
        Value::Array(a) => Json::Array(
            a.iter()
                .map(|x| to_json(x, depth + 1))
                .collect::<Result<_, _>>()?,
        ),
        Value::Map(m) => {
            let mut o = serde_json::Map::with_capacity(m.len());
            for (k, x) in m {
                let Value::Str(k) = k else {
                    return Err(format!("map keys must be str, got {}", k.kind()));
                };
                o.insert(k.clone(), to_json(x, depth + 1)?);
            }
            Json::Object(o)
        }
        Value::NdArray(a) => {
            let Some(x) = a.to_f64_vec() else {
                return Err(format!(
                    "a numpy array of dtype {} is not a number list",
                    a.dtype().numpy_str()
                ));
            };
            if a.shape().len() != 1 {
                return Err("a numpy array in a frame must be one-dimensional (a box)".into());
            }
            Json::Array(
                x.into_iter()
                    .map(|x| {
                        serde_json::Number::from_f64(x)
                            .map(Json::Number)
                            .ok_or_else(|| format!("the number {x} is not finite"))
                    })
                    .collect::<Result<_, _>>()?,
            )
        }
        Value::Bin(_) | Value::Ext(..) => {
            return Err(format!("a frame holds no {} values", v.kind()));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vocab() -> Vocab {
        let mut v = Vocab::default();
        for c in ["hand", "plate", "knife"] {
            v.classes.intern(c);
        }
        v
    }

    fn frame(index: u64, label: &str) -> Value {
        Value::map([
            ("frame", Value::from(index as i64)),
            (
                "objects",
                Value::Array(vec![Value::map([
                    ("label", Value::from(label)),
                    (
                        "box",
                        Value::Array(
                            [10.0, 10.0, 40.0, 30.0]
                                .into_iter()
                                .map(Value::from)
                                .collect(),
                        ),
                    ),
                    ("score", Value::from(0.9)),
                ])]),
            ),
        ])
    }

    #[test]
    fn reads_maps_and_text_and_keeps_order() {
        let mut p = FrameParser::new(vocab(), 30.0);
        let obs = Value::map([("grasp/frame", frame(3, "knife"))]);
        let f = p.parse(&obs).unwrap();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].index, 3);
        assert_eq!(f[0].objects[0].class, 2);
        let text = r#"{"frame": 4, "objects": [{"label": "cup", "box": [0, 0, 5, 5], "score": 0.8}, {"label": "plate", "box": [0, 0, 9, 9], "score": 0.8}]}"#;
        let obs = Value::map([("grasp/frames", Value::Array(vec![Value::from(text)]))]);
        let f = p.parse(&obs).unwrap();
        // The cup is not the task's: dropped; the plate stays.
        assert_eq!(f[0].objects.len(), 1);
        assert_eq!(f[0].objects[0].class, 1);
        let e = p
            .parse(&Value::map([("grasp/frame", frame(4, "knife"))]))
            .unwrap_err();
        assert!(e.contains("frame 4 comes after frame 4"), "{e}");
    }

    #[test]
    fn refuses_missing_and_malformed_frames() {
        let mut p = FrameParser::new(vocab(), 30.0);
        let e = p.parse(&Value::map([("state", Value::Nil)])).unwrap_err();
        assert!(e.contains("carries no perception"), "{e}");
        let e = p
            .parse(&Value::map([("grasp/frames", Value::Array(vec![]))]))
            .unwrap_err();
        assert!(e.contains("is empty"), "{e}");
        let bad =
            r#"{"frame": 1, "objects": [{"label": "knife", "box": [50, 0, 5, 5], "score": 0.8}]}"#;
        let e = p
            .parse(&Value::map([("grasp/frame", Value::from(bad))]))
            .unwrap_err();
        assert!(e.contains("objects[0].box"), "{e}");
        let e = p
            .parse(&Value::map([("grasp/frame", Value::Int(3))]))
            .unwrap_err();
        assert!(e.contains("must be a map"), "{e}");
        // A failed request leaves the vocabulary usable.
        assert!(p
            .parse(&Value::map([("grasp/frame", frame(9, "hand"))]))
            .is_ok());
    }

    #[test]
    fn distributions_lose_the_predicates_outside_the_task_and_keep_sharing_a_list() {
        let mut v = vocab();
        for p in ["holding", "on"] {
            v.predicates.intern(p);
        }
        let mut p = FrameParser::new(v, 30.0);
        let objects = r#"[{"label": "hand", "box": [0, 0, 5, 5]}, {"label": "plate", "box": [0, 0, 9, 9]}, {"label": "knife", "box": [1, 1, 2, 2]}]"#;
        let text = format!(
            r#"{{"frame": 1, "objects": {objects}, "relations": [{{"subject": 0, "object": 1, "scores": {{"on": 0.25, "under": 0.5, "holding": 0.125}}}}, {{"subject": 0, "object": 2, "scores": {{"on": 0.75, "under": 0.0625, "holding": 0.375}}}}, {{"subject": 1, "object": 2, "scores": {{"under": 0.5}}}}]}}"#
        );
        let obs = Value::map([("grasp/frames", Value::Array(vec![Value::from(text)]))]);
        let f = p.parse(&obs).unwrap();
        let dists: Vec<&Dist> = f[0]
            .relations
            .iter()
            .map(|r| match &r.scores {
                RelScores::Dist(d) => d,
                other => panic!("{other:?}"),
            })
            .collect();
        // The third relation scored only "under", which the task does not know.
        assert_eq!(dists.len(), 2);
        let named = |d: &Dist| -> Vec<(String, f64)> {
            d.iter()
                .map(|(q, s)| (p.vocab.predicate_name(q).to_owned(), s))
                .collect()
        };
        let pairs = |a: &[(&str, f64)]| -> Vec<(String, f64)> {
            a.iter().map(|&(n, s)| (n.to_owned(), s)).collect()
        };
        assert_eq!(named(dists[0]), pairs(&[("holding", 0.125), ("on", 0.25)]));
        assert_eq!(named(dists[1]), pairs(&[("holding", 0.375), ("on", 0.75)]));
        assert!(Arc::ptr_eq(&dists[0].preds, &dists[1].preds));
    }
}
