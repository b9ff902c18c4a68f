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

// A file beside this one (input/scan.rs): the scanner is the fast path's first tier.
#[path = "scan.rs"]
mod scan;

use super::check::uint_of;
use super::FrameReader;
use crate::model::{BBox, Dist, Frame, Layer, NodeId, Object, PredId, RelScores, Relation};
use crate::vocab::Interner;
use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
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

/// A string of the line as its byte range, so that the scratch holding it outlives
/// the line (the reader keeps its buffers from line to line).
#[derive(Debug, Clone, Copy)]
struct Span {
    start: usize,
    end: usize,
}

impl Span {
    /// The span of `s`, a string borrowed from the line that starts at `base`.
    fn of<E: de::Error>(s: &str, base: usize, len: usize) -> Result<Span, E> {
        let start = (s.as_ptr() as usize)
            .checked_sub(base)
            .filter(|&p| p + s.len() <= len)
            .ok_or_else(|| E::custom("a string not borrowed from the line"))?;
        Ok(Span {
            start,
            end: start + s.len(),
        })
    }
    fn of_opt<E: de::Error>(s: Opt<&str>, base: usize, len: usize) -> Result<Opt<Span>, E> {
        Ok(match s {
            Opt::Absent => Opt::Absent,
            Opt::Null => Opt::Null,
            Opt::Val(s) => Opt::Val(Span::of(s, base, len)?),
        })
    }
    fn get(self, text: &str) -> &str {
        &text[self.start..self.end]
    }
}

/// The line's text, for [`Span`]s.
#[derive(Clone, Copy)]
struct Base {
    ptr: usize,
    len: usize,
}

/// The top-level fields; `objects` and `relations` go to the scratch.
#[derive(Default)]
struct Line {
    header: Opt<IgnoredAny>,
    frame: Opt<Number>,
    t: Opt<f64>,
    objects: Opt<()>,
    relations: Opt<()>,
}

#[derive(Default)]
struct Obj {
    id: Opt<Number>,
    label: Opt<Span>,
    bbox: Opt<[f64; 4]>,
    score: Opt<f64>,
}

#[derive(Default)]
struct Rel {
    subject: Opt<Number>,
    object: Opt<Number>,
    scores: Opt<Scores>,
    predicate: Opt<Span>,
    score: Opt<f64>,
    layer: Opt<Span>,
}

/// A distribution: name to score (a range of [`Scratch::dist`]), or scores aligned
/// with the header's predicates (a range of [`Scratch::arr`]).
#[derive(Clone)]
enum Scores {
    Map(std::ops::Range<usize>),
    Array(std::ops::Range<usize>),
}

/// A relation that passed the checks, waiting for the interning.
enum Kind {
    Map(std::ops::Range<usize>),
    Array(std::ops::Range<usize>),
    Single(Span, f64, Option<Layer>),
}

/// The fast path's buffers, kept by the reader from line to line: a long stream
/// allocates nothing per frame here (blocks that live one frame, between the few that
/// live long, grow glibc's heap over a long stream).
#[derive(Default)]
pub(super) struct Scratch {
    objs: Vec<Obj>,
    rels: Vec<Rel>,
    dist: Vec<(Span, f64)>,
    arr: Vec<f64>,
    ids: Vec<(NodeId, usize)>,
    checked: Vec<(usize, usize, Kind)>,
    /// Score vectors of a recycled frame's distributions, for the next frame's
    /// relations.
    pool: Vec<Vec<f64>>,
    /// The predicates of the distribution being read, before they are shared.
    list: Vec<PredId>,
    /// The most distributions one frame took: the pool keeps no more.
    pool_cap: usize,
    /// The class of each object position in the last frame, the predicate of each
    /// relation position and of each distribution entry: a name that stays at its
    /// position (the usual stream) is not hashed again ([`intern_at`]).
    classes: Vec<u32>,
    preds: Vec<u32>,
    dist_preds: Vec<u32>,
}

/// `interner.intern(name)`, first trying the id `cache` holds for position `i`
/// (a string compare instead of a hash); records the id for the next frame.
fn intern_at(interner: &mut Interner, cache: &mut Vec<u32>, i: usize, name: &str) -> u32 {
    if let Some(&id) = cache.get(i) {
        if interner.names().get(id as usize).is_some_and(|n| n == name) {
            return id;
        }
    }
    let id = interner.intern(name);
    match cache.get_mut(i) {
        Some(c) => *c = id,
        None => cache.push(id),
    }
    id
}

/// Which of `names` a key is (`names.len()` for any other key); an escaped key is
/// matched too, as serde's derived structs do.
struct KeySeed(&'static [&'static str]);

impl<'de> DeserializeSeed<'de> for KeySeed {
    type Value = usize;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<usize, D::Error> {
        struct V(&'static [&'static str]);
        impl<'de> Visitor<'de> for V {
            type Value = usize;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a field name")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<usize, E> {
                Ok(self.0.iter().position(|n| *n == s).unwrap_or(self.0.len()))
            }
        }
        d.deserialize_identifier(V(self.0))
    }
}

/// Reads the value of a key seen before as an error (serde's derived structs reject
/// duplicate fields; the `Value` path keeps the last).
fn once<E: de::Error>(seen: &mut u32, k: usize, name: &'static str) -> Result<(), E> {
    if *seen & (1 << k) != 0 {
        return Err(E::duplicate_field(name));
    }
    *seen |= 1 << k;
    Ok(())
}

/// [`Opt`] of what a seed reads.
struct OptSeed<S>(S);

impl<'de, S: DeserializeSeed<'de>> DeserializeSeed<'de> for OptSeed<S> {
    type Value = Opt<S::Value>;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        struct V<S>(S);
        impl<'de, S: DeserializeSeed<'de>> Visitor<'de> for V<S> {
            type Value = Opt<S::Value>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a value or null")
            }
            fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
                Ok(Opt::Null)
            }
            fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
                Ok(Opt::Null)
            }
            fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
                self.0.deserialize(d).map(Opt::Val)
            }
        }
        d.deserialize_option(V(self.0))
    }
}

/// An array of objects (each a JSON object), appended to `Scratch::objs`.
struct ObjsSeed<'s> {
    out: &'s mut Vec<Obj>,
    base: Base,
}

impl<'de> DeserializeSeed<'de> for ObjsSeed<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for ObjsSeed<'_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of objects")
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<(), S::Error> {
        while let Some(o) = s.next_element_seed(MapOnly(ObjSeed(self.base)))? {
            self.out.push(o);
        }
        Ok(())
    }
}

/// A seed read from a JSON object only (serde's derived structs also take an array of
/// their fields in order, which the `Value` path rejects).
struct MapOnly<S>(S);

impl<'de, S: Visitor<'de>> DeserializeSeed<'de> for MapOnly<S> {
    type Value = S::Value;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<S::Value, D::Error> {
        d.deserialize_map(self.0)
    }
}

struct ObjSeed(Base);

impl<'de> Visitor<'de> for ObjSeed {
    type Value = Obj;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<Obj, M::Error> {
        const KEYS: &[&str] = &["id", "label", "box", "score"];
        let Base { ptr, len } = self.0;
        let mut o = Obj::default();
        let mut seen = 0;
        while let Some(k) = m.next_key_seed(KeySeed(KEYS))? {
            match k {
                0 => {
                    once(&mut seen, k, "id")?;
                    o.id = m.next_value()?;
                }
                1 => {
                    once(&mut seen, k, "label")?;
                    o.label = Span::of_opt(m.next_value::<Opt<&'de str>>()?, ptr, len)?;
                }
                2 => {
                    once(&mut seen, k, "box")?;
                    o.bbox = m.next_value()?;
                }
                3 => {
                    once(&mut seen, k, "score")?;
                    o.score = m.next_value()?;
                }
                _ => {
                    m.next_value::<IgnoredAny>()?;
                }
            }
        }
        Ok(o)
    }
}

/// An array of relations, appended to `Scratch::rels` (their distributions to
/// `Scratch::dist` and `Scratch::arr`).
struct RelsSeed<'s> {
    out: &'s mut Vec<Rel>,
    dist: &'s mut Vec<(Span, f64)>,
    arr: &'s mut Vec<f64>,
    base: Base,
}

impl<'de> DeserializeSeed<'de> for RelsSeed<'_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for RelsSeed<'_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of relations")
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<(), S::Error> {
        loop {
            let seed = MapOnly(RelSeed {
                dist: &mut *self.dist,
                arr: &mut *self.arr,
                base: self.base,
            });
            match s.next_element_seed(seed)? {
                Some(r) => self.out.push(r),
                None => return Ok(()),
            }
        }
    }
}

struct RelSeed<'s> {
    dist: &'s mut Vec<(Span, f64)>,
    arr: &'s mut Vec<f64>,
    base: Base,
}

impl<'de> Visitor<'de> for RelSeed<'_> {
    type Value = Rel;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<Rel, M::Error> {
        const KEYS: &[&str] = &["subject", "object", "scores", "predicate", "score", "layer"];
        let Base { ptr, len } = self.base;
        let mut r = Rel::default();
        let mut seen = 0;
        while let Some(k) = m.next_key_seed(KeySeed(KEYS))? {
            if k < KEYS.len() {
                once(&mut seen, k, KEYS[k])?;
            }
            match k {
                0 => r.subject = m.next_value()?,
                1 => r.object = m.next_value()?,
                2 => {
                    r.scores = m.next_value_seed(OptSeed(ScoresSeed {
                        dist: &mut *self.dist,
                        arr: &mut *self.arr,
                        base: self.base,
                    }))?
                }
                3 => r.predicate = Span::of_opt(m.next_value::<Opt<&'de str>>()?, ptr, len)?,
                4 => r.score = m.next_value()?,
                5 => r.layer = Span::of_opt(m.next_value::<Opt<&'de str>>()?, ptr, len)?,
                _ => {
                    m.next_value::<IgnoredAny>()?;
                }
            }
        }
        Ok(r)
    }
}

/// A distribution, appended to the scratch.
struct ScoresSeed<'s> {
    dist: &'s mut Vec<(Span, f64)>,
    arr: &'s mut Vec<f64>,
    base: Base,
}

impl<'de> DeserializeSeed<'de> for ScoresSeed<'_> {
    type Value = Scores;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Scores, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for ScoresSeed<'_> {
    type Value = Scores;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object or an array of scores")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<Scores, M::Error> {
        let start = self.dist.len();
        while let Some((k, x)) = m.next_entry::<&'de str, f64>()? {
            self.dist
                .push((Span::of(k, self.base.ptr, self.base.len)?, x));
        }
        Ok(Scores::Map(start..self.dist.len()))
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<Scores, S::Error> {
        let start = self.arr.len();
        while let Some(x) = s.next_element::<f64>()? {
            self.arr.push(x);
        }
        Ok(Scores::Array(start..self.arr.len()))
    }
}

/// The line: top-level fields, objects and relations into the scratch.
struct LineSeed<'s>(&'s mut Scratch, Base);

impl<'de> Visitor<'de> for LineSeed<'_> {
    type Value = Line;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object")
    }
    fn visit_map<M: MapAccess<'de>>(self, mut m: M) -> Result<Line, M::Error> {
        const KEYS: &[&str] = &["header", "frame", "t", "objects", "relations"];
        let LineSeed(sc, base) = self;
        let mut line = Line::default();
        let mut seen = 0;
        while let Some(k) = m.next_key_seed(KeySeed(KEYS))? {
            if k < KEYS.len() {
                once(&mut seen, k, KEYS[k])?;
            }
            match k {
                0 => line.header = m.next_value()?,
                1 => line.frame = m.next_value()?,
                2 => line.t = m.next_value()?,
                3 => {
                    line.objects = m.next_value_seed(OptSeed(ObjsSeed {
                        out: &mut sc.objs,
                        base,
                    }))?
                }
                4 => {
                    line.relations = m.next_value_seed(OptSeed(RelsSeed {
                        out: &mut sc.rels,
                        dist: &mut sc.dist,
                        arr: &mut sc.arr,
                        base,
                    }))?
                }
                _ => {
                    m.next_value::<IgnoredAny>()?;
                }
            }
        }
        Ok(line)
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

/// The checked box of an object.
fn obj_box(o: &Obj) -> Option<BBox> {
    let Opt::Val(c) = o.bbox else { return None };
    let c = [finite(c[0])?, finite(c[1])?, finite(c[2])?, finite(c[3])?];
    let bbox = BBox::from(c);
    if bbox.x2 < bbox.x1 || bbox.y2 < bbox.y1 {
        return None;
    }
    Some(bbox)
}

impl<R: BufRead> FrameReader<R> {
    /// The frame of a native line when every check passes; `None` sends the line to
    /// the `Value` path. Call only for native, strict reading.
    #[cfg(test)]
    pub(super) fn native_fast(&mut self, text: &str) -> Option<Frame> {
        let mut f = Frame::default();
        self.native_fast_into(text, &mut f).then_some(f)
    }

    /// Reads a native line into `out` (its buffers reused) when every check passes;
    /// `false` sends the line to the `Value` path, and then `out` is as it was but for
    /// its relations' distributions, kept for later frames. Call only for native,
    /// strict reading.
    pub(super) fn native_fast_into(&mut self, text: &str, out: &mut Frame) -> bool {
        let mut sc = std::mem::take(&mut self.scratch);
        // The distributions of the frame recycled, for this frame's relations.
        for r in out.relations.drain(..) {
            if let RelScores::Dist(Dist { scores: mut v, .. }) = r.scores {
                if sc.pool.len() < sc.pool_cap {
                    v.clear();
                    sc.pool.push(v);
                }
            }
        }
        sc.objs.clear();
        sc.rels.clear();
        sc.dist.clear();
        sc.arr.clear();
        sc.ids.clear();
        sc.checked.clear();
        let taken = self.fast_checked(text, &mut sc, out);
        self.scratch = sc;
        taken
    }

    fn fast_checked(&mut self, text: &str, sc: &mut Scratch, out: &mut Frame) -> bool {
        let base = Base {
            ptr: text.as_ptr() as usize,
            len: text.len(),
        };
        // The scanner first; a line it declines goes to the serde seeds.
        if let Some(line) = self.scan.then(|| scan::line(text, sc)).flatten() {
            return self.fast_line(text, line, sc, out).is_some();
        }
        sc.objs.clear();
        sc.rels.clear();
        sc.dist.clear();
        sc.arr.clear();
        let mut de = serde_json::Deserializer::from_str(text);
        let Ok(line) = MapOnly(LineSeed(sc, base)).deserialize(&mut de) else {
            return false;
        };
        if de.end().is_err() {
            return false;
        }
        self.fast_line(text, line, sc, out).is_some()
    }

    fn fast_line(
        &mut self,
        text: &str,
        line: Line,
        sc: &mut Scratch,
        out: &mut Frame,
    ) -> Option<()> {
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
        let Opt::Val(()) = line.objects else {
            return None;
        };
        let objs = &sc.objs;
        let with_id = objs
            .iter()
            .filter(|o| !matches!(o.id, Opt::Absent | Opt::Null))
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
        let ids = &mut sc.ids;
        if has_ids {
            for (i, o) in objs.iter().enumerate() {
                let Opt::Val(n) = &o.id else { return None };
                ids.push((uint_of(n)?, i));
            }
            ids.sort_unstable();
            if ids.windows(2).any(|w| w[0].0 == w[1].0) {
                return None;
            }
        }
        for o in objs {
            let Opt::Val(label) = o.label else {
                return None;
            };
            if label.get(text).trim().is_empty() {
                return None;
            }
            obj_box(o)?;
            opt_score(&o.score)?;
        }
        let n_objects = objs.len();
        let ids = &sc.ids;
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
        match line.relations {
            Opt::Absent | Opt::Val(()) => {}
            Opt::Null => return None,
        }
        let mut n_dist = 0;
        for r in &sc.rels {
            let subject = end(&r.subject)?;
            let object = end(&r.object)?;
            if subject == object {
                return None;
            }
            let kind = match &r.scores {
                Opt::Null => return None,
                Opt::Val(Scores::Map(range)) => {
                    // The `Value` path reads a sorted map (last duplicate wins): sort
                    // by name, and leave duplicates to it (so an unstable sort is the
                    // stable one here).
                    let m = &mut sc.dist[range.clone()];
                    m.sort_unstable_by(|a, b| a.0.get(text).cmp(b.0.get(text)));
                    if m.windows(2).any(|w| w[0].0.get(text) == w[1].0.get(text)) {
                        return None;
                    }
                    for &(_, x) in m.iter() {
                        score01(x)?;
                    }
                    n_dist += 1;
                    Kind::Map(range.clone())
                }
                Opt::Val(Scores::Array(range)) => {
                    let a = &sc.arr[range.clone()];
                    if self.header_preds.is_empty() || a.len() != self.header_preds.len() {
                        return None;
                    }
                    for &x in a {
                        score01(x)?;
                    }
                    n_dist += 1;
                    Kind::Array(range.clone())
                }
                Opt::Absent => {
                    let Opt::Val(p) = r.predicate else {
                        return None;
                    };
                    if p.get(text).trim().is_empty() {
                        return None;
                    }
                    let score = opt_score(&r.score)?;
                    let layer = match r.layer {
                        Opt::Absent | Opt::Null => None,
                        Opt::Val(s) => Some(Layer::parse(s.get(text))?),
                    };
                    Kind::Single(p, score, layer)
                }
            };
            sc.checked.push((subject, object, kind));
        }

        // Accepted: intern in the `Value` path's order and commit the reader's state.
        out.objects.clear();
        for (i, o) in sc.objs.iter().enumerate() {
            let Opt::Val(label) = o.label else {
                unreachable!("checked above")
            };
            let id = match (&o.id, has_ids) {
                (Opt::Val(n), true) => uint_of(n),
                _ => None,
            };
            out.objects.push(Object {
                id,
                class: intern_at(&mut self.vocab.classes, &mut sc.classes, i, label.get(text)),
                bbox: obj_box(o)?,
                score: opt_score(&o.score)?,
            });
        }
        sc.pool_cap = sc.pool_cap.max(n_dist);
        let preds = &mut self.vocab.predicates;
        for (i, (subject, object, kind)) in sc.checked.drain(..).enumerate() {
            let scores = match kind {
                Kind::Map(range) => {
                    let mut d = sc.pool.pop().unwrap_or_default();
                    sc.list.clear();
                    for j in range {
                        let (name, x) = sc.dist[j];
                        sc.list
                            .push(intern_at(preds, &mut sc.dist_preds, j, name.get(text)));
                        d.push(x);
                    }
                    RelScores::Dist(Dist::new(self.lists.share(&sc.list), d))
                }
                Kind::Array(range) => {
                    let mut d = sc.pool.pop().unwrap_or_default();
                    d.extend_from_slice(&sc.arr[range]);
                    RelScores::Dist(Dist::new(self.header_preds.clone(), d))
                }
                Kind::Single(p, score, layer) => RelScores::Single {
                    predicate: intern_at(preds, &mut sc.preds, i, p.get(text)),
                    score,
                    layer,
                },
            };
            out.relations.push(Relation {
                subject,
                object,
                scores,
            });
        }
        if !sc.objs.is_empty() {
            self.has_ids = Some(has_ids);
        }
        self.last_t = Some(t);
        self.last_frame = Some(index);
        self.next_auto_frame = index + 1;
        out.index = index;
        out.t = t;
        Some(())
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

    /// The scanner takes plain lines, numbers written every JSON way among them, and
    /// reads them as the seeds and the `Value` path do (the fuzz check compares all
    /// three); it declines the rest.
    #[test]
    fn scanner_reads_what_the_seeds_read() {
        let taken = [
            r#"{"frame": 1, "t": 0.1, "objects": [{"id": 1, "label": "cup", "box": [-0, 1e2, 1E+2, 1.5e300], "score": 0.30000000000000004}, {"id": 18446744073709551615, "label": "b", "box": [0.1, 0.2, 12345678901234567890123, 3e22]}], "relations": [{"subject": 1, "object": 18446744073709551615, "scores": {"on": 1e-400, "near": 1, "in": 0.0}}, {"subject": 1, "object": 18446744073709551615, "scores": [0.25, 5e-1]}]}"#,
            r#"{"frame":2.0,"objects":[{"id":-0,"label":"a","box":[0,0,1,1]},{"id":3.0,"label":"b","box":[0,0,1,1],"score":1}],"relations":[{"subject":3e0,"object":0,"predicate":"on","layer":"part-whole","score":0}]}"#,
            " {\t\"frame\" : 18446744073709551616 , \"objects\" : [ ] , \"relations\" : [ ] } ",
            r#"{"frame": 9007199254740993, "t": 123456789012345678901234567890, "objects": [{"label": "x", "box": [1, 2, 3, 4]}], "relations": [{"subject": 0, "object": 0.0, "predicate": "on"}]}"#,
            r#"{"objects": [{"label": "x", "box": [1, 2, 3, 4]}], "frame": 4}"#,
        ];
        for line in taken {
            assert!(
                scan::line(line, &mut Scratch::default()).is_some(),
                "declined: {line}"
            );
            let input = format!("{HEADER}\n{line}\n");
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
        }
        let declined = [
            r#"{"frame": 1, "objects": [], "extra": 1}"#,
            r#"{"frame": 1, "objects": [{"label": "c\u0075p", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [0, 0, 1, 1], "score": null}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [0, 0, 1, 1, 2]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [01, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [1., 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [0, 0, 1, 1e999]}]}"#,
            r#"{"frame": 1, "objects": [], }"#,
            r#"{"frame": 1, "frame": 2, "objects": []}"#,
            r#"{"frame": 1, "objects": []} x"#,
            "{\"frame\": 1, \"objects\": [{\"label\": \"a\u{1}b\", \"box\": [0, 0, 1, 1]}]}",
        ];
        for line in declined {
            assert!(
                scan::line(line, &mut Scratch::default()).is_none(),
                "taken: {line}"
            );
            let input = format!("{HEADER}\n{line}\n");
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
        }
    }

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
