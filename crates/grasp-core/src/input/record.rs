//! The typed frame record: one native frame as its source gave it, before any check.
//!
//! Every source of native frames fills a [`FrameRecord`] and hands it to the one
//! builder ([`FrameBuilder`](super::FrameBuilder)), which applies every check (bounds,
//! order, ids, distributions) and fills a [`Frame`](crate::Frame): a JSON line (the
//! scanner, else serde_json), a msgpack map of a robot's request (`grasp-bank`'s
//! `&Value` deserializer), a Python dict (`grasp._native`), a frame a model saw
//! ([`FrameRecord::from_frame`]). So the checks and their messages are one code
//! whatever the source.
//!
//! The record keeps what a check needs to word its error as the JSON reader always
//! has: a field is [`Raw`], the kind of value found (absent, null, a boolean, a number
//! as serde_json holds it, a string, or only *that* it was an array or an object), so
//! `objects[3].label: expected a string, found an array` needs no JSON text. Objects,
//! relations, boxes and distributions keep their items; other keys are skipped (but
//! read, so that a number out of range or a nesting deeper than serde_json's limit is
//! an error wherever it is, as it is for a `serde_json::Value`).
//!
//! Its strings live in one buffer of the record ([`Text`] is a range of it), and its
//! vectors are cleared, not dropped, from one frame to the next: a reader that keeps
//! its record allocates nothing per frame once warm.

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;

use super::format::Format;
use crate::model::{Frame, RelScores};
use crate::vocab::Vocab;

/// A string of a record: a range of its text ([`FrameRecord::str`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Text {
    start: u32,
    end: u32,
}

impl Text {
    /// `start..end` of a record's text, both below 4 GiB.
    pub(super) fn at(start: usize, end: usize) -> Text {
        debug_assert!(start <= end && end <= u32::MAX as usize);
        Text {
            start: start as u32,
            end: end as u32,
        }
    }

    /// `start..end` of a record's text (`None` past 4 GiB).
    pub(super) fn span(start: usize, end: usize) -> Option<Text> {
        Some(Text {
            start: u32::try_from(start).ok()?,
            end: u32::try_from(end).ok()?,
        })
    }
}

/// One field as the source gave it. Numbers are held as serde_json holds them: a
/// non-negative integer as `U64`, a negative one as `I64`, any other number as a
/// finite `F64` (a non-finite float is `Null`, as `serde_json::Value` makes it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Raw {
    /// The key is not there.
    #[default]
    Absent,
    /// `null` (or a NaN or an infinity, which JSON cannot hold).
    Null,
    /// `true` or `false`.
    Bool(bool),
    /// A non-negative integer.
    U64(u64),
    /// A negative integer.
    I64(i64),
    /// Any other number, finite.
    F64(f64),
    /// A string.
    Str(Text),
    /// An array (its items are not kept, except where a field keeps them).
    Array,
    /// An object (its keys are not kept, except where a field keeps them).
    Object,
}

impl Raw {
    /// A float: `F64` when finite, else `Null` (as JSON writes a NaN).
    pub fn float(x: f64) -> Raw {
        if x.is_finite() {
            Raw::F64(x)
        } else {
            Raw::Null
        }
    }

    /// An integer as serde_json holds it (`U64` when not negative).
    pub fn int(i: i64) -> Raw {
        if i >= 0 {
            Raw::U64(i as u64)
        } else {
            Raw::I64(i)
        }
    }

    /// Whether the key is there with a value other than `null` (an object "has an id").
    pub fn is_given(self) -> bool {
        !matches!(self, Raw::Absent | Raw::Null)
    }
}

/// An object's `box`: the kind of value found and, when it is an array, its length
/// and its first four items.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoxRecord {
    /// `Array` when the box is an array, else the kind found (or `Absent`).
    pub raw: Raw,
    /// The array's length.
    pub len: usize,
    /// Its first four items (`[x1, y1, x2, y2]` when it has four).
    pub corners: [Raw; 4],
}

impl BoxRecord {
    /// A box given as four corners.
    pub fn corners(c: [Raw; 4]) -> BoxRecord {
        BoxRecord {
            raw: Raw::Array,
            len: 4,
            corners: c,
        }
    }
}

/// A relation's `scores`: a map from predicate name to score (entries of
/// [`FrameRecord::dist`], in the source's order, duplicates included), an array aligned
/// with the header's predicates (items of [`FrameRecord::arr`]), or another kind.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ScoresRecord {
    /// No `scores` key: the relation gives one predicate.
    #[default]
    Absent,
    /// `start..end` of [`FrameRecord::dist`].
    Map(u32, u32),
    /// `start..end` of [`FrameRecord::arr`].
    Array(u32, u32),
    /// Another kind of value (`null`, a number, ...).
    Other(Raw),
}

/// One item of `objects`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectRecord {
    /// `Object` when the item is an object, else the kind found (its fields are then
    /// all absent).
    pub kind: Raw,
    /// `id`.
    pub id: Raw,
    /// `label`.
    pub label: Raw,
    /// `box`.
    pub bbox: BoxRecord,
    /// `score`.
    pub score: Raw,
}

/// One item of `relations`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RelationRecord {
    /// `Object` when the item is an object, else the kind found.
    pub kind: Raw,
    /// `subject`: an id, or a position when the stream has no ids.
    pub subject: Raw,
    /// `object`, likewise.
    pub object: Raw,
    /// `scores`, a distribution.
    pub scores: ScoresRecord,
    /// `predicate`, when there is no `scores`.
    pub predicate: Raw,
    /// `score` of the predicate.
    pub score: Raw,
    /// `layer`, forcing one.
    pub layer: Raw,
}

/// One native frame line (or header line) as its source gave it (module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameRecord {
    /// `Object` when the line is an object, else the kind found.
    pub kind: Raw,
    /// The `header` key's value when the line has one (a header line).
    pub header: Option<serde_json::Value>,
    /// `frame`.
    pub frame: Raw,
    /// `t`.
    pub t: Raw,
    /// `objects`: `Array` (items in [`FrameRecord::objs`]), absent, or another kind.
    pub objects: Raw,
    /// `relations`: `Array` (items in [`FrameRecord::rels`]), absent, or another kind.
    pub relations: Raw,
    /// Which of the REACT dump keys ([`Format::REACT_KEYS`]) the line has, one bit each.
    pub react_keys: u8,
    /// The items of `objects`.
    pub objs: Vec<ObjectRecord>,
    /// The items of `relations`.
    pub rels: Vec<RelationRecord>,
    /// The entries of every map distribution (name, score).
    pub dist: Vec<(Text, Raw)>,
    /// The items of every array distribution.
    pub arr: Vec<Raw>,
    /// The record's strings.
    text: String,
}

impl FrameRecord {
    /// An empty record (a line with nothing in it; a reader keeps one and refills it).
    pub fn new() -> FrameRecord {
        FrameRecord::default()
    }

    /// Empties the record, keeping its buffers.
    pub fn clear(&mut self) {
        self.kind = Raw::Absent;
        self.header = None;
        self.frame = Raw::Absent;
        self.t = Raw::Absent;
        self.objects = Raw::Absent;
        self.relations = Raw::Absent;
        self.react_keys = 0;
        self.objs.clear();
        self.rels.clear();
        self.dist.clear();
        self.arr.clear();
        self.text.clear();
    }

    /// The string `t` of this record.
    #[inline]
    pub fn str(&self, t: Text) -> &str {
        &self.text[t.start as usize..t.end as usize]
    }

    /// Makes `line` the record's text (the scanner's strings are ranges of it),
    /// giving back the buffer it had, emptied, for the next line.
    pub(super) fn set_text(&mut self, line: String) -> String {
        let cap = line.capacity();
        let mut old = std::mem::replace(&mut self.text, line);
        old.clear();
        // The two buffers take turns holding lines: as large as each other, so that a
        // stream's lines stop growing either once one of them has grown.
        old.reserve(cap);
        old
    }

    /// The record with its strings resolved (two records that say the same compare
    /// equal, wherever their strings lie in their texts).
    #[cfg(test)]
    pub(crate) fn resolved(&self) -> String {
        let mut s = format!(
            "{:?} {:?} {:?} {:?} {:?} {:?} {}",
            self.kind,
            self.header,
            self.frame,
            self.t,
            self.objects,
            self.relations,
            self.react_keys
        );
        let raw = |r: Raw| match r {
            Raw::Str(t) => format!("Str({:?})", self.str(t)),
            r => format!("{r:?}"),
        };
        for o in &self.objs {
            s += &format!(
                " [{} {} {} {} {:?} {} {}]",
                raw(o.kind),
                raw(o.id),
                raw(o.label),
                raw(o.bbox.raw),
                o.bbox.len,
                o.bbox.corners.map(raw).join(","),
                raw(o.score)
            );
        }
        for r in &self.rels {
            let scores = match r.scores {
                ScoresRecord::Map(a, b) => self.dist[a as usize..b as usize]
                    .iter()
                    .map(|(n, x)| format!("{}={}", self.str(*n), raw(*x)))
                    .collect::<Vec<_>>()
                    .join(","),
                ScoresRecord::Array(a, b) => self.arr[a as usize..b as usize]
                    .iter()
                    .map(|x| raw(*x))
                    .collect::<Vec<_>>()
                    .join(","),
                other => format!("{other:?}"),
            };
            s += &format!(
                " <{} {} {} {} {} {} {}>",
                raw(r.kind),
                raw(r.subject),
                raw(r.object),
                scores,
                raw(r.predicate),
                raw(r.score),
                raw(r.layer)
            );
        }
        s
    }

    /// Adds a string to the record's text; `None` past 4 GiB of text.
    pub fn push_str(&mut self, s: &str) -> Option<Text> {
        push_text(&mut self.text, s)
    }

    /// The first REACT key the line has, in [`Format::REACT_KEYS`] order.
    pub fn react_key(&self) -> Option<&'static str> {
        Format::REACT_KEYS
            .iter()
            .enumerate()
            .find(|(i, _)| self.react_keys & (1 << i) != 0)
            .map(|(_, k)| *k)
    }

    /// Fills the record (cleared first) from any serde source of one line: a JSON
    /// value, a msgpack value, a Python dict.
    ///
    /// # Errors
    /// The source's own: JSON that does not parse, a value it cannot give.
    pub fn fill<'de, D: Deserializer<'de>>(&mut self, d: D) -> Result<(), D::Error> {
        self.clear();
        LineSeed(self).deserialize(d)
    }

    /// The record of `f`, whose ids name classes and predicates of `vocab`: what the
    /// native writer writes of it ([`crate::output::frame_value`]), so that a frame made
    /// in memory (a model's, on the server) reads as the same frame written and read
    /// back would. Relations refer to ids when the objects have them, else to positions.
    pub fn from_frame(f: &Frame, vocab: &Vocab) -> FrameRecord {
        let mut r = FrameRecord {
            kind: Raw::Object,
            frame: Raw::U64(f.index),
            t: Raw::float(f.t),
            objects: Raw::Array,
            ..FrameRecord::default()
        };
        for o in &f.objects {
            let label = r.push_text(vocab.class_name(o.class));
            r.objs.push(ObjectRecord {
                kind: Raw::Object,
                id: o.id.map_or(Raw::Absent, Raw::U64),
                label,
                bbox: BoxRecord::corners(o.bbox.to_array().map(Raw::float)),
                score: Raw::float(o.score),
            });
        }
        let end = |i: usize| Raw::U64(f.objects[i].id.unwrap_or(i as u64));
        for rel in &f.relations {
            let mut rr = RelationRecord {
                kind: Raw::Object,
                subject: end(rel.subject),
                object: end(rel.object),
                ..RelationRecord::default()
            };
            match &rel.scores {
                RelScores::Single {
                    predicate,
                    score,
                    layer,
                } => {
                    rr.predicate = r.push_text(vocab.predicate_name(*predicate));
                    rr.score = Raw::float(*score);
                    if let Some(l) = layer {
                        rr.layer = r.push_text(l.as_str());
                    }
                }
                RelScores::Dist(d) => {
                    let start = r.dist.len() as u32;
                    for (p, x) in d.iter() {
                        let Raw::Str(name) = r.push_text(vocab.predicate_name(p)) else {
                            continue;
                        };
                        r.dist.push((name, Raw::float(x)));
                    }
                    rr.scores = ScoresRecord::Map(start, r.dist.len() as u32);
                }
            }
            r.rels.push(rr);
        }
        if !r.rels.is_empty() {
            r.relations = Raw::Array;
        }
        r
    }

    /// A string as a field (`Null` past 4 GiB of text, which no frame has).
    fn push_text(&mut self, s: &str) -> Raw {
        self.push_str(s).map_or(Raw::Null, Raw::Str)
    }
}

fn push_text(text: &mut String, s: &str) -> Option<Text> {
    let start = u32::try_from(text.len()).ok()?;
    let end = u32::try_from(text.len() + s.len()).ok()?;
    text.push_str(s);
    Some(Text { start, end })
}

/// The record's text and distribution entries, for the seeds.
struct Sink<'r> {
    text: &'r mut String,
    dist: &'r mut Vec<(Text, Raw)>,
    arr: &'r mut Vec<Raw>,
}

fn too_long<E: de::Error>() -> E {
    E::custom("the strings of one frame are longer than 4 GiB")
}

/// The visits of a value that is not an array or an object (or, with `seq` / `map`,
/// of one that is but is not wanted there): `$wrap` of its kind. Strings are kept as
/// their kind only (an empty [`Text`]): no message quotes them.
macro_rules! kinds {
    ($wrap:expr) => {
        fn visit_bool<E>(self, b: bool) -> Result<Self::Value, E> {
            Ok($wrap(Raw::Bool(b)))
        }
        fn visit_i64<E>(self, i: i64) -> Result<Self::Value, E> {
            Ok($wrap(Raw::int(i)))
        }
        fn visit_u64<E>(self, u: u64) -> Result<Self::Value, E> {
            Ok($wrap(Raw::U64(u)))
        }
        fn visit_f64<E>(self, x: f64) -> Result<Self::Value, E> {
            Ok($wrap(Raw::float(x)))
        }
        fn visit_str<E>(self, _: &str) -> Result<Self::Value, E> {
            Ok($wrap(Raw::Str(Text::default())))
        }
        fn visit_unit<E>(self) -> Result<Self::Value, E> {
            Ok($wrap(Raw::Null))
        }
        fn visit_none<E>(self) -> Result<Self::Value, E> {
            Ok($wrap(Raw::Null))
        }
        fn visit_some<Q: Deserializer<'de>>(self, d: Q) -> Result<Self::Value, Q::Error> {
            d.deserialize_any(self)
        }
    };
    ($wrap:expr, seq) => {
        fn visit_seq<Q: SeqAccess<'de>>(self, s: Q) -> Result<Self::Value, Q::Error> {
            Skip.visit_seq(s).map(|()| $wrap(Raw::Array))
        }
    };
    ($wrap:expr, map) => {
        fn visit_map<Q: MapAccess<'de>>(self, m: Q) -> Result<Self::Value, Q::Error> {
            Skip.visit_map(m).map(|()| $wrap(Raw::Object))
        }
    };
}

/// Which of `names` a key is (`names.len()` for another key).
struct KeySeed(&'static [&'static str]);

impl<'de> DeserializeSeed<'de> for KeySeed {
    type Value = usize;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<usize, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for KeySeed {
    type Value = usize;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a string key")
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<usize, E> {
        Ok(self.0.iter().position(|n| *n == s).unwrap_or(self.0.len()))
    }
}

/// The top-level keys a record keeps, then the REACT keys it notes.
const LINE_KEYS: [&str; 11] = [
    "frame",
    "t",
    "objects",
    "relations",
    "header",
    "boxes",
    "pred_labels",
    "pred_scores",
    "rel_pair_idxs",
    "pred_rel_scores",
    "rels",
];

/// Reads and drops any value, with the checks a `serde_json::Value` would apply
/// (numbers in range, valid strings, the nesting limit), which serde's `IgnoredAny`
/// skips.
struct Skip;

impl<'de> DeserializeSeed<'de> for Skip {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Skip {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any value")
    }
    kinds!(|_| ());
    fn visit_bytes<E>(self, _: &[u8]) -> Result<(), E> {
        Ok(())
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<(), S::Error> {
        while s.next_element_seed(Skip)?.is_some() {}
        Ok(())
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<(), M::Error> {
        while m.next_key_seed(Skip)?.is_some() {
            m.next_value_seed(Skip)?;
        }
        Ok(())
    }
}

/// One field: its [`Raw`], strings into the record's text, arrays and objects read
/// through and kept as their kind.
struct RawSeed<'r>(&'r mut String);

impl<'de> DeserializeSeed<'de> for RawSeed<'_> {
    type Value = Raw;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Raw, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for RawSeed<'_> {
    type Value = Raw;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any value")
    }
    fn visit_bool<E>(self, b: bool) -> Result<Raw, E> {
        Ok(Raw::Bool(b))
    }
    fn visit_i64<E>(self, i: i64) -> Result<Raw, E> {
        Ok(Raw::int(i))
    }
    fn visit_u64<E>(self, u: u64) -> Result<Raw, E> {
        Ok(Raw::U64(u))
    }
    fn visit_f64<E>(self, x: f64) -> Result<Raw, E> {
        Ok(Raw::float(x))
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<Raw, E> {
        push_text(self.0, s).map(Raw::Str).ok_or_else(too_long)
    }
    fn visit_unit<E>(self) -> Result<Raw, E> {
        Ok(Raw::Null)
    }
    fn visit_none<E>(self) -> Result<Raw, E> {
        Ok(Raw::Null)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Raw, D::Error> {
        d.deserialize_any(self)
    }
    kinds!(|r| r, seq);
    kinds!(|r| r, map);
}

/// The record's top level.
struct LineSeed<'r>(&'r mut FrameRecord);

impl<'de> DeserializeSeed<'de> for LineSeed<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(LineVisitor(self.0))
    }
}

/// Fills the record from its map, or notes the kind of a line that is not one.
struct LineVisitor<'r>(&'r mut FrameRecord);

impl<'de> Visitor<'de> for LineVisitor<'_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a frame")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<(), M::Error> {
        let r = self.0;
        r.kind = Raw::Object;
        // A key given twice: the last value counts, as in a `serde_json::Value`.
        while let Some(k) = m.next_key_seed(KeySeed(&LINE_KEYS))? {
            match k {
                0 => r.frame = m.next_value_seed(RawSeed(&mut r.text))?,
                1 => r.t = m.next_value_seed(RawSeed(&mut r.text))?,
                2 => {
                    r.objs.clear();
                    r.objects = m.next_value_seed(ObjectsSeed {
                        out: &mut r.objs,
                        text: &mut r.text,
                    })?;
                }
                3 => {
                    r.rels.clear();
                    r.relations = m.next_value_seed(RelationsSeed {
                        out: &mut r.rels,
                        sink: Sink {
                            text: &mut r.text,
                            dist: &mut r.dist,
                            arr: &mut r.arr,
                        },
                    })?;
                }
                4 => r.header = Some(m.next_value()?),
                5..=10 => {
                    r.react_keys |= 1 << (k - 5);
                    m.next_value_seed(Skip)?;
                }
                _ => m.next_value_seed(Skip)?,
            }
        }
        Ok(())
    }
    fn visit_seq<S: SeqAccess<'de>>(self, s: S) -> Result<(), S::Error> {
        self.0.kind = Raw::Array;
        Skip.visit_seq(s)
    }
    fn visit_bool<E>(self, b: bool) -> Result<(), E> {
        self.0.kind = Raw::Bool(b);
        Ok(())
    }
    fn visit_i64<E>(self, i: i64) -> Result<(), E> {
        self.0.kind = Raw::int(i);
        Ok(())
    }
    fn visit_u64<E>(self, u: u64) -> Result<(), E> {
        self.0.kind = Raw::U64(u);
        Ok(())
    }
    fn visit_f64<E>(self, x: f64) -> Result<(), E> {
        self.0.kind = Raw::float(x);
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        self.0.kind = Raw::Str(Text::default());
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        self.0.kind = Raw::Null;
        Ok(())
    }
    fn visit_none<E>(self) -> Result<(), E> {
        self.0.kind = Raw::Null;
        Ok(())
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

/// `objects`: the items into the record, or the kind found.
struct ObjectsSeed<'r> {
    out: &'r mut Vec<ObjectRecord>,
    text: &'r mut String,
}

impl<'de> DeserializeSeed<'de> for ObjectsSeed<'_> {
    type Value = Raw;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Raw, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for ObjectsSeed<'_> {
    type Value = Raw;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of objects")
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<Raw, S::Error> {
        while let Some(o) = s.next_element_seed(ItemSeed(ObjectFields(&mut *self.text)))? {
            self.out.push(o);
        }
        Ok(Raw::Array)
    }
    kinds!(|r| r);
    kinds!(|r| r, map);
}

/// `relations`: the items into the record, or the kind found.
struct RelationsSeed<'r> {
    out: &'r mut Vec<RelationRecord>,
    sink: Sink<'r>,
}

impl<'de> DeserializeSeed<'de> for RelationsSeed<'_> {
    type Value = Raw;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Raw, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for RelationsSeed<'_> {
    type Value = Raw;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of relations")
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<Raw, S::Error> {
        let Sink { text, dist, arr } = self.sink;
        loop {
            let seed = ItemSeed(RelationFields(Sink {
                text: &mut *text,
                dist: &mut *dist,
                arr: &mut *arr,
            }));
            match s.next_element_seed(seed)? {
                Some(rel) => self.out.push(rel),
                None => return Ok(Raw::Array),
            }
        }
    }
    kinds!(|r| r);
    kinds!(|r| r, map);
}

/// An item of `objects` or `relations`: its fields when it is an object, else its kind.
struct ItemSeed<S>(S);

/// What an [`ItemSeed`] fills from an object.
trait Fields<'de> {
    type Value;
    /// An item that is not an object: its kind, its fields absent.
    fn with_kind(kind: Raw) -> Self::Value;
    /// The fields of an object.
    fn fill<M: MapAccess<'de>>(self, m: M) -> Result<Self::Value, M::Error>;
}

impl<'de, S: Fields<'de>> DeserializeSeed<'de> for ItemSeed<S> {
    type Value = S::Value;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<S::Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de, S: Fields<'de>> Visitor<'de> for ItemSeed<S> {
    type Value = S::Value;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object")
    }
    fn visit_map<M: MapAccess<'de>>(self, m: M) -> Result<S::Value, M::Error> {
        self.0.fill(m)
    }
    kinds!(S::with_kind);
    kinds!(S::with_kind, seq);
}

/// The fields of one object.
struct ObjectFields<'r>(&'r mut String);

impl<'de> Fields<'de> for ObjectFields<'_> {
    type Value = ObjectRecord;
    fn with_kind(kind: Raw) -> ObjectRecord {
        ObjectRecord {
            kind,
            ..ObjectRecord::default()
        }
    }
    fn fill<M: MapAccess<'de>>(self, mut m: M) -> Result<ObjectRecord, M::Error> {
        const KEYS: &[&str] = &["id", "label", "box", "score"];
        let text = self.0;
        let mut o = Self::with_kind(Raw::Object);
        while let Some(k) = m.next_key_seed(KeySeed(KEYS))? {
            match k {
                0 => o.id = m.next_value_seed(RawSeed(text))?,
                1 => o.label = m.next_value_seed(RawSeed(text))?,
                2 => o.bbox = m.next_value_seed(BoxSeed(text))?,
                3 => o.score = m.next_value_seed(RawSeed(text))?,
                _ => m.next_value_seed(Skip)?,
            }
        }
        Ok(o)
    }
}

/// The fields of one relation.
struct RelationFields<'r>(Sink<'r>);

impl<'de> Fields<'de> for RelationFields<'_> {
    type Value = RelationRecord;
    fn with_kind(kind: Raw) -> RelationRecord {
        RelationRecord {
            kind,
            ..RelationRecord::default()
        }
    }
    fn fill<M: MapAccess<'de>>(self, mut m: M) -> Result<RelationRecord, M::Error> {
        const KEYS: &[&str] = &["subject", "object", "scores", "predicate", "score", "layer"];
        let Sink { text, dist, arr } = self.0;
        let mut r = Self::with_kind(Raw::Object);
        while let Some(k) = m.next_key_seed(KeySeed(KEYS))? {
            match k {
                0 => r.subject = m.next_value_seed(RawSeed(&mut *text))?,
                1 => r.object = m.next_value_seed(RawSeed(&mut *text))?,
                2 => {
                    r.scores = m.next_value_seed(ScoresSeed(Sink {
                        text: &mut *text,
                        dist: &mut *dist,
                        arr: &mut *arr,
                    }))?
                }
                3 => r.predicate = m.next_value_seed(RawSeed(&mut *text))?,
                4 => r.score = m.next_value_seed(RawSeed(&mut *text))?,
                5 => r.layer = m.next_value_seed(RawSeed(&mut *text))?,
                _ => m.next_value_seed(Skip)?,
            }
        }
        Ok(r)
    }
}

/// A `box`: its first four items and its length, or its kind.
struct BoxSeed<'r>(&'r mut String);

impl<'de> DeserializeSeed<'de> for BoxSeed<'_> {
    type Value = BoxRecord;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<BoxRecord, D::Error> {
        d.deserialize_any(self)
    }
}

fn kind_box(raw: Raw) -> BoxRecord {
    BoxRecord {
        raw,
        ..BoxRecord::default()
    }
}

impl<'de> Visitor<'de> for BoxSeed<'_> {
    type Value = BoxRecord;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("[x1, y1, x2, y2]")
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<BoxRecord, S::Error> {
        let mut b = kind_box(Raw::Array);
        loop {
            let more = if b.len < 4 {
                match s.next_element_seed(RawSeed(&mut *self.0))? {
                    Some(r) => {
                        b.corners[b.len] = r;
                        true
                    }
                    None => false,
                }
            } else {
                s.next_element_seed(Skip)?.is_some()
            };
            if !more {
                return Ok(b);
            }
            b.len += 1;
        }
    }
    kinds!(kind_box);
    kinds!(kind_box, map);
}

/// A distribution: map entries or array items into the record, or its kind.
struct ScoresSeed<'r>(Sink<'r>);

impl<'de> DeserializeSeed<'de> for ScoresSeed<'_> {
    type Value = ScoresRecord;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<ScoresRecord, D::Error> {
        d.deserialize_any(self)
    }
}

/// The key of a map distribution: the predicate name, into the record's text.
struct NameSeed<'r>(&'r mut String);

impl<'de> DeserializeSeed<'de> for NameSeed<'_> {
    type Value = Text;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Text, D::Error> {
        d.deserialize_str(self)
    }
}

impl<'de> Visitor<'de> for NameSeed<'_> {
    type Value = Text;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a predicate name")
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<Text, E> {
        push_text(self.0, s).ok_or_else(too_long)
    }
}

impl<'de> Visitor<'de> for ScoresSeed<'_> {
    type Value = ScoresRecord;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object or an array of scores")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<ScoresRecord, M::Error> {
        let Sink { text, dist, .. } = self.0;
        let start = dist.len();
        while let Some(name) = m.next_key_seed(NameSeed(&mut *text))? {
            let x = m.next_value_seed(RawSeed(&mut *text))?;
            dist.push((name, x));
        }
        Ok(ScoresRecord::Map(start as u32, dist.len() as u32))
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut q: S) -> Result<ScoresRecord, S::Error> {
        let Sink { text, arr, .. } = self.0;
        let start = arr.len();
        while let Some(x) = q.next_element_seed(RawSeed(&mut *text))? {
            arr.push(x);
        }
        Ok(ScoresRecord::Array(start as u32, arr.len() as u32))
    }
    kinds!(ScoresRecord::Other);
}
