//! The native reader's fast path: a frame line decoded straight into typed fields
//! (borrowed strings, no `serde_json::Value` tree, no field names formatted), checked
//! with the same rules as [`native`](super::native).
//!
//! It only ever *accepts*: a line it cannot take whole — a parse error, an escaped
//! string, a duplicate key, a null, any value the checks reject, a header, lenient
//! reading — returns `None` and the line is read again by the `Value` path, which
//! gives the located error (line, frame, field) or the result. So the error messages
//! are those of one implementation, and the fast path changes nothing but speed: it
//! must accept exactly what the `Value` path accepts, with the same frame, and it
//! changes the reader's state only once the whole line is taken.

use super::check::uint_of;
use super::FrameReader;
use crate::model::{BBox, Frame, Layer, NodeId, Object, RelScores, Relation};
use serde::de::{self, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use serde_json::Number;
use std::fmt;
use std::io::BufRead;
use std::marker::PhantomData;

/// A field that may be absent, `null`, or a value: the `Value` path tells the first
/// two apart (an absent `score` is 1, a null one an error).
#[derive(Debug, Default)]
enum Opt<T> {
    #[default]
    Absent,
    Null,
    Val(T),
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Opt<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Opt<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a value or null")
            }
            fn visit_none<E: de::Error>(self) -> Result<Opt<T>, E> {
                Ok(Opt::Null)
            }
            fn visit_unit<E: de::Error>(self) -> Result<Opt<T>, E> {
                Ok(Opt::Null)
            }
            fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Opt<T>, D::Error> {
                T::deserialize(d).map(Opt::Val)
            }
        }
        d.deserialize_option(V(PhantomData))
    }
}

/// A struct read from a JSON object only: serde's derived structs also take an array
/// of their fields in order, which the `Value` path rejects.
struct MapOnly<T>(T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for MapOnly<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = MapOnly<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object")
            }
            fn visit_map<M: MapAccess<'de>>(self, m: M) -> Result<MapOnly<T>, M::Error> {
                T::deserialize(de::value::MapAccessDeserializer::new(m)).map(MapOnly)
            }
        }
        d.deserialize_map(V(PhantomData))
    }
}

#[derive(Deserialize)]
struct Line<'a> {
    #[serde(default)]
    header: Opt<IgnoredAny>,
    #[serde(default)]
    frame: Opt<Number>,
    #[serde(default)]
    t: Opt<f64>,
    #[serde(default, borrow)]
    objects: Opt<Vec<MapOnly<Obj<'a>>>>,
    #[serde(default, borrow)]
    relations: Opt<Vec<MapOnly<Rel<'a>>>>,
}

#[derive(Deserialize)]
struct Obj<'a> {
    #[serde(default)]
    id: Opt<Number>,
    #[serde(default, borrow)]
    label: Opt<&'a str>,
    #[serde(default, rename = "box")]
    bbox: Opt<[f64; 4]>,
    #[serde(default)]
    score: Opt<f64>,
}

#[derive(Deserialize)]
struct Rel<'a> {
    #[serde(default)]
    subject: Opt<Number>,
    #[serde(default)]
    object: Opt<Number>,
    #[serde(default, borrow)]
    scores: Opt<Scores<'a>>,
    #[serde(default, borrow)]
    predicate: Opt<&'a str>,
    #[serde(default)]
    score: Opt<f64>,
    #[serde(default, borrow)]
    layer: Opt<&'a str>,
}

/// A distribution: name to score, or scores aligned with the header's predicates.
enum Scores<'a> {
    Map(Vec<(&'a str, f64)>),
    Array(Vec<f64>),
}

impl<'de: 'a, 'a> Deserialize<'de> for Scores<'a> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<'a>(PhantomData<&'a ()>);
        impl<'de: 'a, 'a> Visitor<'de> for V<'a> {
            type Value = Scores<'a>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object or an array of scores")
            }
            fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<Scores<'a>, M::Error> {
                let mut v = Vec::with_capacity(m.size_hint().unwrap_or(0).min(256));
                while let Some((k, x)) = m.next_entry::<&'de str, f64>()? {
                    v.push((k, x));
                }
                Ok(Scores::Map(v))
            }
            fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<Scores<'a>, S::Error> {
                let mut v = Vec::with_capacity(s.size_hint().unwrap_or(0).min(256));
                while let Some(x) = s.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Scores::Array(v))
            }
        }
        d.deserialize_any(V(PhantomData))
    }
}

/// The `Value` path's `finite`: JSON numbers are finite, but the check stays.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn score01(x: f64) -> Option<f64> {
    finite(x).filter(|x| (0.0..=1.0).contains(x))
}

/// An optional score: absent is 1, null or out of range is the `Value` path's error.
fn opt_score(s: &Opt<f64>) -> Option<f64> {
    match s {
        Opt::Absent => Some(1.0),
        Opt::Null => None,
        Opt::Val(x) => score01(*x),
    }
}

impl<R: BufRead> FrameReader<R> {
    /// The frame of a native line when every check passes; `None` sends the line to
    /// the `Value` path. Call only for native, strict reading.
    pub(super) fn native_fast(&mut self, text: &str) -> Option<Frame> {
        let MapOnly(line) = serde_json::from_str::<MapOnly<Line>>(text).ok()?;
        if !matches!(line.header, Opt::Absent) {
            return None;
        }
        // Frame number, time and order (`frame_index`), committed at the end.
        let Opt::Val(n) = &line.frame else {
            return None;
        };
        let index = uint_of(n)?;
        if self.last_frame.is_some_and(|last| index <= last) {
            return None;
        }
        let t = match line.t {
            Opt::Val(t) => finite(t)?,
            Opt::Null => return None,
            Opt::Absent => {
                let fps = self.fps();
                if !(fps.is_finite() && fps > 0.0) {
                    return None;
                }
                index as f64 / fps
            }
        };
        if self.last_t.is_some_and(|last| t < last) {
            return None;
        }
        // Without objects the `Value` path also checks for REACT keys: leave it that.
        let Opt::Val(objs) = &line.objects else {
            return None;
        };
        let with_id = objs
            .iter()
            .filter(|o| !matches!(o.0.id, Opt::Absent | Opt::Null))
            .count();
        let without = objs.len() - with_id;
        if with_id > 0 && without > 0 {
            return None;
        }
        let has_ids = if objs.is_empty() {
            self.has_ids.unwrap_or(false)
        } else {
            let this = with_id > 0;
            if self.has_ids.is_some_and(|prev| prev != this) {
                return None;
            }
            this
        };

        // Every check before any interning, so that a line sent back leaves no trace.
        let mut ids: Vec<(NodeId, usize)> = Vec::new();
        if has_ids {
            ids.reserve(objs.len());
            for (i, MapOnly(o)) in objs.iter().enumerate() {
                let Opt::Val(n) = &o.id else { return None };
                ids.push((uint_of(n)?, i));
            }
            ids.sort_unstable();
            if ids.windows(2).any(|w| w[0].0 == w[1].0) {
                return None;
            }
        }
        let mut objects = Vec::with_capacity(objs.len());
        for (i, MapOnly(o)) in objs.iter().enumerate() {
            let Opt::Val(label) = o.label else {
                return None;
            };
            if label.trim().is_empty() {
                return None;
            }
            let Opt::Val(c) = o.bbox else { return None };
            let c = [finite(c[0])?, finite(c[1])?, finite(c[2])?, finite(c[3])?];
            let bbox = BBox::from(c);
            if bbox.x2 < bbox.x1 || bbox.y2 < bbox.y1 {
                return None;
            }
            let score = opt_score(&o.score)?;
            let id = if has_ids {
                let Opt::Val(n) = &o.id else { return None };
                uint_of(n)
            } else {
                None
            };
            objects.push((
                label,
                i,
                Object {
                    id,
                    class: 0,
                    bbox,
                    score,
                },
            ));
        }
        let n_objects = objs.len();
        let end = |n: &Opt<Number>| -> Option<usize> {
            let Opt::Val(n) = n else { return None };
            let k = uint_of(n)?;
            if has_ids {
                ids.binary_search_by_key(&k, |e| e.0).ok().map(|j| ids[j].1)
            } else {
                let p = usize::try_from(k).ok()?;
                (p < n_objects).then_some(p)
            }
        };
        enum Kind<'a, 'r> {
            Map(Vec<(&'a str, f64)>),
            Array(&'r [f64]),
            Single(&'a str, f64, Option<Layer>),
        }
        let rels: &[MapOnly<Rel>] = match &line.relations {
            Opt::Absent => &[],
            Opt::Null => return None,
            Opt::Val(r) => r,
        };
        let mut checked = Vec::with_capacity(rels.len());
        for MapOnly(r) in rels {
            let subject = end(&r.subject)?;
            let object = end(&r.object)?;
            if subject == object {
                return None;
            }
            let kind = match &r.scores {
                Opt::Null => return None,
                Opt::Val(Scores::Map(m)) => {
                    // The `Value` path reads a sorted map (last duplicate wins): sort
                    // by name, and leave duplicates to it.
                    let mut m = m.clone();
                    m.sort_by(|a, b| a.0.cmp(b.0));
                    if m.windows(2).any(|w| w[0].0 == w[1].0) {
                        return None;
                    }
                    for &(_, x) in &m {
                        score01(x)?;
                    }
                    Kind::Map(m)
                }
                Opt::Val(Scores::Array(a)) => {
                    if self.header_preds.is_empty() || a.len() != self.header_preds.len() {
                        return None;
                    }
                    for &x in a {
                        score01(x)?;
                    }
                    Kind::Array(a)
                }
                Opt::Absent => {
                    let Opt::Val(p) = r.predicate else {
                        return None;
                    };
                    if p.trim().is_empty() {
                        return None;
                    }
                    let score = opt_score(&r.score)?;
                    let layer = match r.layer {
                        Opt::Absent | Opt::Null => None,
                        Opt::Val(s) => Some(Layer::parse(s)?),
                    };
                    Kind::Single(p, score, layer)
                }
            };
            checked.push((subject, object, kind));
        }

        // Accepted: intern in the `Value` path's order and commit the reader's state.
        let objects: Vec<Object> = objects
            .into_iter()
            .map(|(label, _, mut o)| {
                o.class = self.vocab.classes.intern(label);
                o
            })
            .collect();
        let mut relations = Vec::with_capacity(checked.len());
        for (subject, object, kind) in checked {
            let scores = match kind {
                Kind::Map(m) => RelScores::Dist(
                    m.iter()
                        .map(|&(name, x)| (self.vocab.predicates.intern(name), x))
                        .collect(),
                ),
                Kind::Array(a) => RelScores::Dist(
                    self.header_preds
                        .iter()
                        .copied()
                        .zip(a.iter().copied())
                        .collect(),
                ),
                Kind::Single(p, score, layer) => RelScores::Single {
                    predicate: self.vocab.predicates.intern(p),
                    score,
                    layer,
                },
            };
            relations.push(Relation {
                subject,
                object,
                scores,
            });
        }
        if !objs.is_empty() {
            self.has_ids = Some(has_ids);
        }
        self.last_t = Some(t);
        self.last_frame = Some(index);
        self.next_auto_frame = index + 1;
        Some(Frame {
            index,
            t,
            objects,
            relations,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::{Format, ReaderOptions};

    impl<R: BufRead> FrameReader<R> {
        /// Reads a header line the way the `Value` path does.
        fn next_frame_header_only(&mut self, line: &str) {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            let at = crate::input::Location {
                line: 1,
                frame: None,
            };
            self.read_header(&v["header"], &at).unwrap();
        }
    }

    const HEADER: &str = r#"{"header": {"fps": 10, "predicates": ["on", "near"]}}"#;

    /// Lines the fast path must take, and lines it must hand back; every stream must
    /// read the same with and without it (the fuzz check).
    #[test]
    fn takes_plain_lines_and_hands_back_the_rest() {
        let good = [
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 1, 1], "score": 0.5}, {"id": 2, "label": "table", "box": [0, 0, 9, 9]}], "relations": [{"subject": 1, "object": 2, "predicate": "on", "score": 0.8, "layer": "topological"}, {"subject": 2, "object": 1, "scores": {"under": 0.2, "near": 0.7, "a": 0.1}}, {"subject": 1, "object": 2, "scores": [0.3, 0.6], "layer": null}]}"#,
            r#"{"frame": 2.0, "t": 0.25, "objects": [{"id": 1.0, "label": "cup", "box": [0.5, 0, 1, 1], "extra": [1, {"x": null}]}]}"#,
            r#"{"frame": 3, "objects": []}"#,
        ];
        for line in good {
            let input = format!("{HEADER}\n{line}\n");
            let mut r = FrameReader::new(
                input.as_bytes(),
                ReaderOptions {
                    format: Some(Format::Native),
                    ..ReaderOptions::default()
                },
            );
            let mut lines = input.lines();
            r.next_frame_header_only(lines.next().unwrap());
            assert!(
                r.native_fast(lines.next().unwrap()).is_some(),
                "not taken: {line}"
            );
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
        }
        let odd = [
            r#"{"frame": 1, "objects": [["cup", [0, 0, 1, 1]]]}"#,
            r#"[1, [], []]"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 1, 1], "score": null}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 1, 1]}, {"id": null, "label": "cup", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "c\u0075p", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "label": "mug", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "frame": 2, "objects": []}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 1, 1], "score": 1.5}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": " ", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [2, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "cup", "box": [0, 0, 1, 1]}, {"id": 1, "label": "cup", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "a", "box": [0, 0, 1, 1]}, {"id": 2, "label": "b", "box": [0, 0, 1, 1]}], "relations": [{"subject": 1, "object": 2, "scores": {"on": 0.1, "on": 0.2}}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "a", "box": [0, 0, 1, 1]}, {"id": 2, "label": "b", "box": [0, 0, 1, 1]}], "relations": [{"subject": 1, "object": 2, "scores": [0.1]}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "a", "box": [0, 0, 1, 1]}, {"id": 2, "label": "b", "box": [0, 0, 1, 1]}], "relations": [{"subject": 1, "object": 2, "predicate": "on", "layer": "sideways"}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "a", "box": [0, 0, 1, 1]}], "relations": [{"subject": 1, "object": 1, "predicate": "on"}]}"#,
            r#"{"frame": 1, "objects": [{"id": 1, "label": "a", "box": [0, 0, 1, 1]}], "relations": null}"#,
            r#"{"frame": 1, "t": null, "objects": []}"#,
            r#"{"frame": 1, "boxes": []}"#,
            r#"{"frame": 1, "header": {}, "objects": []}"#,
            r#"{"frame": -1, "objects": []}"#,
        ];
        for line in odd {
            let first = r#"{"frame": 0, "objects": []}"#;
            let input = format!("{HEADER}\n{first}\n{line}\n");
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
            let mut r = FrameReader::new(
                input.as_bytes(),
                ReaderOptions {
                    format: Some(Format::Native),
                    ..ReaderOptions::default()
                },
            );
            let mut lines = input.lines();
            r.next_frame_header_only(lines.next().unwrap());
            assert!(r.native_fast(lines.next().unwrap()).is_some());
            assert!(
                r.native_fast(lines.next().unwrap()).is_none(),
                "taken: {line}"
            );
        }
        // Order and time: frames must increase and times not decrease.
        for (a, b) in [
            (
                r#"{"frame": 5, "objects": []}"#,
                r#"{"frame": 5, "objects": []}"#,
            ),
            (
                r#"{"frame": 5, "t": 2, "objects": []}"#,
                r#"{"frame": 6, "t": 1, "objects": []}"#,
            ),
        ] {
            let input = format!("{a}\n{b}\n");
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
        }
    }
}
