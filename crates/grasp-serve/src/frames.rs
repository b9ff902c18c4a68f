//! The robot's perception inside its observation: native frames under
//! `grasp/frame` (one frame) or `grasp/frames` (the frames seen since the previous
//! reply, oldest first).
//!
//! Each frame is the same object as one line of the native JSON Lines input
//! (docs/learn.md, "Input"): `frame` (strictly increasing, across requests too), optional
//! `t`, `objects` with `label`, `box`, `score` and optional `id`, optional
//! `relations`. It may come as a msgpack map or as the JSON text of that line. A map
//! is read straight into `grasp-core`'s [`FrameRecord`] (through `grasp-bank`'s
//! serde deserializer of a [`Value`], no JSON text between), text through the native
//! reader's line; either way `grasp-core`'s one [`FrameBuilder`] checks it, so the
//! checks and error messages (`line 2 (frame 12), objects[3].box: x2 < x1`, lines
//! counted within the request) are those of a file. A frame the server's own
//! perception saw comes as a record too ([`FrameParser::parse_record`]).
//!
//! The orchestrator's vocabulary is fixed when a task starts (the task's classes,
//! the perception's agent and reference classes, the predicates the task names), and
//! the builder reads against it closed ([`ReaderOptions::closed_vocab`]): objects of
//! other classes and relations with other predicates do not concern the task and are
//! dropped without their names being interned, so the ids of every frame agree with
//! the live graph's and a long task's memory stays what it was, whatever names the
//! robot sends (issue 25).

use grasp_core::input::{Format, FrameBuilder, FrameRecord, ReaderOptions};
use grasp_core::{Frame, Vocab};
use grasp_openpi::Value;

/// The observation key of one native frame.
pub const FRAME_KEY: &str = "grasp/frame";
/// The observation key of a list of native frames.
pub const FRAMES_KEY: &str = "grasp/frames";
/// The most frames one request may carry (a 50-step chunk at most needs 50; this
/// leaves room for slow control loops).
pub const MAX_FRAMES_PER_REQUEST: usize = 1024;
/// Deepest nesting of a frame given as a msgpack map (a native frame needs 4).
const MAX_DEPTH: usize = 16;

/// One frame of a request: JSON text, a msgpack map, or a record made in memory.
enum Item<'a> {
    Text(&'a str),
    Map(&'a Value),
    Record(&'a FrameRecord),
}

/// Reads the frames of each request of one task, checking that frame numbers keep
/// increasing from one request to the next.
#[derive(Debug, Clone)]
pub struct FrameParser {
    vocab: Vocab,
    fps: f64,
    last: Option<u64>,
}

impl FrameParser {
    /// A parser whose frames refer to `vocab` (the task's; names outside it are
    /// dropped, never interned), timing frames without `t` at `fps`.
    pub fn new(vocab: Vocab, fps: f64) -> FrameParser {
        FrameParser {
            vocab,
            fps,
            last: None,
        }
    }

    /// The task's vocabulary the frames refer to (never grown by a request).
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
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
        // Every frame's shape first, before any is read (a bad one anywhere is named
        // before the reader's first error).
        let mut read = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            read.push(match item {
                Value::Str(s) => {
                    if s.contains('\n') {
                        return Err(format!(
                            "{key}[{i}]: a frame given as text must be one JSON line"
                        ));
                    }
                    Item::Text(s)
                }
                Value::Map(_) => {
                    check_map(item, 0).map_err(|m| format!("{key}[{i}]: {m}"))?;
                    Item::Map(item)
                }
                v => {
                    return Err(format!(
                        "{key}[{i}]: a frame must be a map (or its JSON text), got {}",
                        v.kind()
                    ))
                }
            });
        }
        self.read(key, &read)
    }

    /// The frame the server's own perception saw, read as the request's one frame
    /// under `grasp/frame` (its checks, its messages, the order across requests).
    pub fn parse_record(&mut self, rec: &FrameRecord) -> Result<Vec<Frame>, String> {
        self.read(FRAME_KEY, &[Item::Record(rec)])
    }

    /// Reads the frames of one request in order, against the task's vocabulary.
    fn read(&mut self, key: &str, items: &[Item<'_>]) -> Result<Vec<Frame>, String> {
        let opts = ReaderOptions {
            format: Some(Format::Native),
            fps: Some(self.fps),
            closed_vocab: true,
            ..ReaderOptions::default()
        };
        let mut builder = FrameBuilder::with_vocab(opts, std::mem::take(&mut self.vocab));
        let mut rec = FrameRecord::default();
        let mut frames = Vec::with_capacity(items.len());
        let mut failed = None;
        for (i, item) in items.iter().enumerate() {
            let r = match item {
                Item::Text(s) => builder.push_line(s.as_bytes()),
                Item::Record(r) => builder.push_record(r),
                Item::Map(v) => match rec.fill(*v) {
                    Ok(()) => builder.push_record(&rec),
                    Err(e) => {
                        self.vocab = builder.into_vocab();
                        return Err(format!("{key}[{i}]: {e}"));
                    }
                },
            };
            match r {
                Ok(Some(f)) => frames.push(f),
                Ok(None) => {}
                Err(e) => {
                    failed = Some(e.to_string());
                    break;
                }
            }
        }
        self.vocab = builder.into_vocab();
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
        Ok(frames)
    }
}

/// The values a frame given as a msgpack map may hold, checked before it is read:
/// maps with str keys, arrays, numbers (finite), strings, bools, nil, one-dimensional
/// numeric numpy arrays (a box), at most [`MAX_DEPTH`] levels deep. The first fault in
/// wire order is named.
fn check_map(v: &Value, depth: usize) -> Result<(), String> {
    if depth > MAX_DEPTH {
        return Err(format!("nested deeper than {MAX_DEPTH} levels"));
    }
    match v {
        Value::Nil | Value::Bool(_) | Value::Int(_) | Value::UInt(_) | Value::Str(_) => {}
        Value::Float(x) => {
            if !x.is_finite() {
                return Err(format!("the number {x} is not finite"));
            }
        }
        Value::Array(a) => {
            for x in a {
                check_map(x, depth + 1)?;
            }
        }
        Value::Map(m) => {
            for (k, x) in m {
                if !matches!(k, Value::Str(_)) {
                    return Err(format!("map keys must be str, got {}", k.kind()));
                }
                check_map(x, depth + 1)?;
            }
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
            if let Some(x) = x.iter().find(|x| !x.is_finite()) {
                return Err(format!("the number {x} is not finite"));
            }
        }
        Value::Bin(_) | Value::Ext(..) => {
            return Err(format!("a frame holds no {} values", v.kind()));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::{Dist, RelScores};
    use std::sync::Arc;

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

    /// Issue 25: requests carrying thousands of labels and predicates never seen
    /// before kept every name interned for the task's life (+350 MB per 100 requests).
    /// Names outside the task are now dropped without being interned: the vocabulary,
    /// the only thing that grew, stays the task's over a long task.
    #[test]
    fn names_outside_the_task_are_never_interned() {
        let mut v = vocab();
        v.predicates.intern("on");
        let before = (v.classes.len(), v.predicates.len());
        let mut p = FrameParser::new(v, 30.0);
        let bx = || Value::Array([0.0, 0.0, 5.0, 5.0].into_iter().map(Value::from).collect());
        for req in 0..300u64 {
            let mut objects = vec![Value::map([
                ("id", Value::from(1i64)),
                ("label", Value::from("plate")),
                ("box", bx()),
            ])];
            let mut relations = Vec::new();
            for k in 0..40i64 {
                objects.push(Value::map([
                    ("id", Value::from(k + 2)),
                    ("label", Value::from(format!("thing-{req}-{k}"))),
                    ("box", bx()),
                ]));
                relations.push(Value::map([
                    ("subject", Value::from(1i64)),
                    ("object", Value::from(k + 2)),
                    ("predicate", Value::from(format!("near-{req}-{k}"))),
                ]));
            }
            relations.push(Value::map([
                ("subject", Value::from(2i64)),
                ("object", Value::from(1i64)),
                (
                    "scores",
                    Value::map([
                        ("on", Value::from(0.5)),
                        (format!("under-{req}").as_str(), Value::from(0.25)),
                    ]),
                ),
            ]));
            let map = Value::map([
                ("frame", Value::from(2 * req as i64)),
                ("objects", Value::Array(objects)),
                ("relations", Value::Array(relations)),
            ]);
            // The same names as text, after a header naming fresh predicates.
            let text = format!(
                r#"{{"frame": {}, "objects": [{{"id": 5, "label": "cup-{req}", "box": [0, 0, 1, 1]}}, {{"id": 6, "label": "knife", "box": [0, 0, 1, 1]}}, {{"id": 7, "label": "hand", "box": [0, 0, 1, 1]}}], "relations": [{{"subject": 5, "object": 6, "predicate": "over-{req}"}}, {{"subject": 6, "object": 7, "scores": [0.5, 0.5]}}]}}"#,
                2 * req + 1
            );
            let header = format!(r#"{{"header": {{"predicates": ["on", "beside-{req}"]}}}}"#);
            let obs = Value::map([(
                "grasp/frames",
                Value::Array(vec![Value::from(header), map, Value::from(text)]),
            )]);
            let f = p.parse(&obs).unwrap();
            // The plate alone, with what the thing of the task scored for it.
            assert_eq!(f[0].objects.len(), 1);
            assert!(f[0].relations.is_empty());
            assert_eq!(f[1].objects.len(), 2);
            // The header-aligned distribution keeps the task's `on`.
            let [r] = &f[1].relations[..] else {
                panic!("{:?}", f[1].relations)
            };
            let RelScores::Dist(d) = &r.scores else {
                panic!("{r:?}")
            };
            assert_eq!(d.len(), 1);
        }
        assert_eq!((p.vocab.classes.len(), p.vocab.predicates.len()), before);
    }
}
