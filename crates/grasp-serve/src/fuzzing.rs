//! The checks of the `served_frames` fuzz target (`fuzz/` at the top of the repository), shared
//! with the stable-toolchain replay of its corpus
//! (`crates/grasp-test-support/tests/fuzz_corpus.rs`). Not a public API.

use crate::frames::{FrameParser, FRAMES_KEY, FRAME_KEY};
use grasp_core::Vocab;
use grasp_openpi::Value;

/// Decodes `data[1..]` as a msgpack message and reads it as a request's frames, as
/// `grasp serve` reads them: the message itself as the observation (`data[0] % 3 ==
/// 0`), or under `grasp/frame` (1) or `grasp/frames` (2). Panics when a check fails:
///
/// * [`FrameParser`] (a map read straight into the record through `grasp-bank`'s
///   `&Value` deserializer, against the task's closed vocabulary) gives the frames,
///   or the message, of the served path it replaced: the map written as JSON text,
///   read by the native reader with an open vocabulary, then the names outside the
///   task dropped ([`mod@reference`]);
/// * the same observation read again (the next request) agrees too: frame order across
///   requests;
/// * the parser's vocabulary is still the task's.
pub fn served_frames(data: &[u8]) {
    let Some((&sel, bytes)) = data.split_first() else {
        return;
    };
    let Ok(v) = grasp_openpi::decode(bytes) else {
        return;
    };
    let obs = match sel % 3 {
        0 => v,
        1 => Value::map([(FRAME_KEY, v)]),
        _ => Value::map([(FRAMES_KEY, v)]),
    };
    let vocab = task_vocab();
    let mut parser = FrameParser::new(vocab.clone(), 30.0);
    let mut old = reference::Parser::new(vocab, 30.0);
    for request in 0..2 {
        let new = parser.parse(&obs).map_err(|e| e.to_string());
        let want = old.parse(&obs);
        assert_eq!(
            new, want,
            "request {request}: the served frames differ from the JSON-text path"
        );
    }
    assert_eq!(
        (
            parser.vocab().classes.names(),
            parser.vocab().predicates.names()
        ),
        (
            task_vocab().classes.names(),
            task_vocab().predicates.names()
        ),
        "names outside the task were interned"
    );
}

/// A task's vocabulary: three classes, three predicates (`next to` folds `next_to`).
fn task_vocab() -> Vocab {
    let mut v = Vocab::default();
    for c in ["hand", "cup", "plate"] {
        v.classes.intern(c);
    }
    for p in ["on", "holding", "next to"] {
        v.predicates.intern(p);
    }
    v
}

/// The served path before frames stayed typed: each msgpack map written as JSON text,
/// the request's lines read by the native reader with an open vocabulary, the names
/// outside the task dropped after.
pub mod reference {
    use crate::frames::{FRAMES_KEY, FRAME_KEY, MAX_FRAMES_PER_REQUEST};
    use grasp_core::input::{Format, FrameReader, ReaderOptions};
    use grasp_core::{Dist, Frame, PredId, RelScores, Vocab};
    use grasp_openpi::Value;
    use serde_json::Value as Json;
    use std::sync::Arc;

    const MAX_DEPTH: usize = 16;

    /// The reference parser of one task's requests.
    #[derive(Debug)]
    pub struct Parser {
        vocab: Vocab,
        classes: usize,
        predicates: usize,
        fps: f64,
        last: Option<u64>,
    }

    impl Parser {
        /// As [`crate::FrameParser::new`].
        pub fn new(vocab: Vocab, fps: f64) -> Parser {
            Parser {
                classes: vocab.classes.len(),
                predicates: vocab.predicates.len(),
                vocab,
                fps,
                last: None,
            }
        }

        /// As [`crate::FrameParser::parse`].
        pub fn parse(&mut self, obs: &Value) -> Result<Vec<Frame>, String> {
            let (key, items): (&str, Vec<&Value>) =
                match (obs.get(FRAME_KEY), obs.get(FRAMES_KEY)) {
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

    /// A msgpack value as JSON, for the native reader.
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
}
