//! The one builder of frames: every check of a stream (bounds, order, ids,
//! distributions, the per-frame cap, lenient drops) applied once to a
//! [`FrameRecord`], whatever filled it, with the located error
//! (`line 13 (frame 12), objects[3].box: x2 < x1`).
//!
//! It holds what a stream carries from line to line: the vocabulary (open, or closed
//! to the names it was given), whether objects have ids, the last frame number and
//! time, the header and its predicates, what a lenient reader dropped. A JSON line
//! reaches it as text ([`FrameBuilder::push_line`]: the scanner, else serde_json, fills
//! its own record), other sources as a filled record ([`FrameBuilder::push_record`])
//! or, for REACT dumps, as a `serde_json::Value` ([`FrameBuilder::push_value`]).
//!
//! The checks run in the order of the fields of the JSON reader they replace (frame,
//! time, objects in order and each one's label, box, score and id, then relations in
//! order), so that the first fault of a line is the one named, and names are interned
//! in the order they are met, as they always were.

use super::check::{bbox, blank, finite, invalid, kind, score01, uint, View};
use super::record::{FrameRecord, ObjectRecord, Raw, RelationRecord, ScoresRecord, Text};
use super::{scan, Dropped, Format, Header, InputError, Location, ReaderOptions, DEFAULT_FPS};
use crate::model::{Dist, Frame, Layer, Object, PredId, RelScores, Relation};
use crate::vocab::{Interner, Vocab};
use serde_json::Value;
use std::sync::Arc;

/// The id a closed vocabulary gives a name it does not hold: whatever carries it is
/// dropped at the end of the frame ([`FrameBuilder::restrict`]), never interned.
pub(super) const UNKNOWN: u32 = u32::MAX;

/// The predicate lists of a stream's distributions, so that distributions over the
/// same predicates in the same order share one list ([`crate::Dist`]): a frame reads
/// without allocating a list once its lists have been seen.
#[derive(Debug, Default)]
pub(super) struct PredLists {
    /// The lists, the most recently used first.
    lists: Vec<Arc<[PredId]>>,
}

impl PredLists {
    /// The most lists kept; past it the least recently used goes.
    const CAP: usize = 32;

    /// The shared list equal to `preds`, made when new.
    pub(super) fn share(&mut self, preds: &[PredId]) -> Arc<[PredId]> {
        match self.lists.iter().position(|l| **l == *preds) {
            Some(0) => self.lists[0].clone(),
            Some(i) => {
                self.lists[..=i].rotate_right(1);
                self.lists[0].clone()
            }
            None => {
                let l: Arc<[PredId]> = preds.into();
                if self.lists.len() == Self::CAP {
                    self.lists.pop();
                }
                self.lists.insert(0, l.clone());
                l
            }
        }
    }
}

/// The builder's buffers, kept from frame to frame: a long stream allocates nothing
/// per frame here (blocks that live one frame, between the few that live long, grow
/// glibc's heap over a long stream).
#[derive(Debug, Default)]
struct Scratch {
    /// `(id, position in objects)` of the objects that passed, then sorted by id with
    /// the kept position.
    ids: Vec<(u64, usize)>,
    /// Position in `objects` -> position in the frame (`None`: dropped).
    keep: Vec<Option<usize>>,
    /// The label of each kept object, for the interning after the id checks.
    labels: Vec<Text>,
    /// A map distribution's entries in name order, when the source did not sort them.
    order: Vec<u32>,
    /// The predicates of the distribution being read, before they are shared.
    list: Vec<PredId>,
    /// Score vectors of a recycled frame's distributions, for the next frame's
    /// relations.
    pool: Vec<Vec<f64>>,
    /// The most distributions one frame took: the pool keeps no more.
    pool_cap: usize,
    /// The class of each object position in the last frame, the predicate of each
    /// relation position and of each distribution entry: a name that stays at its
    /// position (the usual stream) is not hashed again ([`id_at`]).
    classes: Vec<u32>,
    preds: Vec<u32>,
    dist_preds: Vec<u32>,
}

/// The checks and state of one stream (module docs).
#[derive(Debug)]
pub struct FrameBuilder {
    pub(super) opts: ReaderOptions,
    pub(super) line: usize,
    pub(super) format: Option<Format>,
    pub(super) header: Header,
    pub(super) vocab: Vocab,
    /// Whether the stream's objects carry ids; fixed by the first frame with objects.
    pub(super) has_ids: Option<bool>,
    pub(super) last_frame: Option<u64>,
    /// The time of the last frame read, to check that times do not decrease.
    pub(super) last_t: Option<f64>,
    /// Frame counter for REACT dumps that carry no frame number.
    pub(super) next_auto_frame: u64,
    pub(super) dropped: Dropped,
    /// Header predicate ids, for distributions given as arrays (the list they share).
    pub(super) header_preds: Arc<[PredId]>,
    /// The predicate lists of the distributions read so far, shared between them.
    pub(super) lists: PredLists,
    /// Whether text lines try the scanner before serde_json (off only to check the
    /// one against the other, in the fuzz checks).
    pub(super) scan: bool,
    /// The record text lines are read into, reused from line to line.
    record: FrameRecord,
    /// The buffer of a line pushed by the caller.
    line_buf: Vec<u8>,
    scratch: Scratch,
}

impl FrameBuilder {
    /// A builder with a fresh vocabulary.
    pub fn new(opts: ReaderOptions) -> FrameBuilder {
        FrameBuilder::with_vocab(opts, Vocab::default())
    }

    /// A builder that continues `vocab` (so that class and predicate ids agree across
    /// several streams), or that reads against it alone when the options close it
    /// ([`ReaderOptions::closed_vocab`]).
    pub fn with_vocab(opts: ReaderOptions, vocab: Vocab) -> FrameBuilder {
        FrameBuilder {
            line: 0,
            format: opts.format,
            opts,
            header: Header::default(),
            vocab,
            has_ids: None,
            last_frame: None,
            last_t: None,
            next_auto_frame: 0,
            dropped: Dropped::default(),
            header_preds: Arc::default(),
            lists: PredLists::default(),
            scan: true,
            record: FrameRecord::default(),
            line_buf: Vec::new(),
            scratch: Scratch::default(),
        }
    }

    /// The vocabulary, for the next stream.
    pub fn into_vocab(self) -> Vocab {
        self.vocab
    }

    /// The header, once read (empty before the first frame or when there is none).
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The class and predicate names seen so far.
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// Mutable access, so a caller can pre-intern names (the agent classes, say).
    pub fn vocab_mut(&mut self) -> &mut Vocab {
        &mut self.vocab
    }

    /// The format in use (known after the first frame line).
    pub fn format(&self) -> Option<Format> {
        self.format
    }

    /// Whether the stream carries track ids (known after the first frame with objects).
    pub fn has_ids(&self) -> Option<bool> {
        self.has_ids
    }

    /// What a lenient reader dropped so far.
    pub fn dropped(&self) -> &Dropped {
        &self.dropped
    }

    /// Frames per second: the caller's, else the header's, else 30.
    pub fn fps(&self) -> f64 {
        self.opts.fps.or(self.header.fps).unwrap_or(DEFAULT_FPS)
    }

    /// Reads one line given by the caller (a frame handed over in memory), with the
    /// checks, line count and messages of a streamed line; `Ok(None)` for a header, a
    /// blank line or a frame a lenient reader dropped. A trailing newline is optional.
    ///
    /// # Errors
    /// The located error of the line ([`InputError`]).
    pub fn push_line(&mut self, line: &[u8]) -> Result<Option<Frame>, InputError> {
        let line = line.strip_suffix(b"\n").unwrap_or(line);
        if line.len() > self.opts.max_line_bytes {
            return Err(self.too_long());
        }
        let mut buf = std::mem::take(&mut self.line_buf);
        buf.extend_from_slice(line);
        let mut f = Frame::default();
        let r = self.line_into(&mut buf, true, &mut f);
        self.line_buf = buf;
        Ok(r?.then_some(f))
    }

    /// Reads one native frame (or header) given as a record, counted as a line;
    /// `Ok(None)` for a header or a frame a lenient reader dropped. A REACT dump cannot
    /// be a record: give it to [`push_value`](Self::push_value) (see
    /// [`wants_value`](Self::wants_value)).
    ///
    /// # Errors
    /// The located error of the record ([`InputError`]).
    pub fn push_record(&mut self, rec: &FrameRecord) -> Result<Option<Frame>, InputError> {
        let at = self.next_line();
        let mut f = Frame::default();
        Ok(self.record_into(rec, at, None, &mut f)?.then_some(f))
    }

    /// Reads one line given as a JSON value (a REACT dump in memory, or any line),
    /// counted as a line; as [`push_record`](Self::push_record) otherwise.
    ///
    /// # Errors
    /// The located error of the value ([`InputError`]).
    pub fn push_value(&mut self, v: &Value) -> Result<Option<Frame>, InputError> {
        let at = self.next_line();
        let mut f = Frame::default();
        Ok(self.value_into(v, at, &mut f)?.then_some(f))
    }

    /// The error of a line whose source could not give it as JSON (a Python object
    /// nested past serde_json's limit, say): `line N: not valid JSON: {message}`, the
    /// line counted.
    pub fn push_invalid_json(&mut self, message: impl Into<String>) -> InputError {
        let at = self.next_line();
        InputError::Json {
            at,
            message: message.into(),
        }
    }

    /// Whether `rec` is a REACT dump (by the stream's format, else by its keys), which
    /// this builder reads as a JSON value only.
    pub fn wants_value(&self, rec: &FrameRecord) -> bool {
        rec.kind == Raw::Object
            && rec.header.is_none()
            && matches!(
                self.format.or_else(|| detect(rec)),
                Some(Format::ReactTorch | Format::ReactOnnx)
            )
    }

    /// The next line's location (the line counted).
    fn next_line(&mut self) -> Location {
        self.line += 1;
        Location {
            line: self.line,
            frame: None,
        }
    }

    /// The error of a line over the cap (the line counted).
    pub(super) fn too_long(&mut self) -> InputError {
        let at = self.next_line();
        InputError::Line {
            at,
            message: format!(
                "longer than the cap of {} bytes per line",
                self.opts.max_line_bytes
            ),
        }
    }

    /// Reads the line in `buf` (without its newline; `newline` tells whether it had
    /// one) into `out`; `Ok(false)` for a header, a blank line or a dropped frame.
    /// `buf` comes back emptied, maybe another buffer: a line the scanner takes becomes
    /// its record's text without a copy, and the record's old text the next line's
    /// buffer.
    pub(super) fn line_into(
        &mut self,
        buf: &mut Vec<u8>,
        newline: bool,
        out: &mut Frame,
    ) -> Result<bool, InputError> {
        let at = self.next_line();
        // A UTF-8 byte-order mark some editors write: skip it.
        let bom = if self.line == 1 && buf.starts_with(b"\xEF\xBB\xBF") {
            3
        } else {
            0
        };
        let line = match String::from_utf8(std::mem::take(buf)) {
            Ok(s) => s,
            Err(e) => {
                let valid = e.utf8_error().valid_up_to();
                *buf = e.into_bytes();
                buf.clear();
                let e = InputError::Line {
                    at,
                    message: format!("not valid UTF-8 (at byte {} of the line)", valid - bom + 1),
                };
                return self.unreadable(e, newline);
            }
        };
        let t = line[bom..].trim();
        let start = t.as_ptr() as usize - line.as_ptr() as usize;
        let end = start + t.len();
        if t.is_empty() {
            *buf = line.into_bytes();
            buf.clear();
            return Ok(false);
        }
        if let Some(Format::ReactTorch | Format::ReactOnnx) = self.format {
            let r = match serde_json::from_str::<Value>(t) {
                Ok(v) => self.value_into(&v, at, out),
                Err(e) => self.unreadable(json_error(e, &at, newline), newline),
            };
            *buf = line.into_bytes();
            buf.clear();
            return r;
        }
        let mut rec = std::mem::take(&mut self.record);
        let r = if self.scan && scan::line(&line, start, end, &mut rec).is_some() {
            *buf = rec.set_text(line).into_bytes();
            let text = rec.str(super::record::Text::span(start, end).unwrap_or_default());
            self.record_into(&rec, at, Some(text), out)
        } else {
            let r = match fill_json(&mut rec, &line[start..end]) {
                Ok(()) => self.record_into(&rec, at, Some(&line[start..end]), out),
                Err(e) => self.unreadable(json_error(e, &at, newline), newline),
            };
            *buf = line.into_bytes();
            buf.clear();
            r
        };
        self.record = rec;
        r
    }

    /// A line that does not parse: an error, or a lenient reader's drop of a cut last
    /// line.
    fn unreadable(&mut self, e: InputError, newline: bool) -> Result<bool, InputError> {
        if !newline && self.opts.lenient {
            self.dropped.add("truncated last line", &e);
            return Ok(false);
        }
        Err(e)
    }

    /// A line as a record: its kind, a header, the format, then the frame. `text` is
    /// the line's JSON, to read it again as a value when it is a REACT dump.
    fn record_into(
        &mut self,
        rec: &FrameRecord,
        at: Location,
        text: Option<&str>,
        out: &mut Frame,
    ) -> Result<bool, InputError> {
        if rec.kind != Raw::Object {
            return Err(not_object(&at, kind(rec.kind)));
        }
        if let Some(h) = &rec.header {
            self.read_header_line(h, &at)?;
            return Ok(false);
        }
        let format = match self.format {
            Some(f) => f,
            None => {
                let f = detect(rec).ok_or_else(|| unknown_format(&at))?;
                self.format = Some(f);
                f
            }
        };
        if format != Format::Native {
            let Some(text) = text else {
                return Err(invalid(
                    &at,
                    "line",
                    "a REACT dump read as a native record: give it as a JSON value",
                ));
            };
            let v: Value = serde_json::from_str(text).map_err(|e| json_error(e, &at, true))?;
            return self.frame_of_value(&v, at, format, out);
        }
        if !self.native(rec, at, out)? {
            return Ok(false);
        }
        self.finish_frame(out, Format::Native).map(|()| true)
    }

    /// A line as a JSON value.
    fn value_into(&mut self, v: &Value, at: Location, out: &mut Frame) -> Result<bool, InputError> {
        let Value::Object(obj) = v else {
            return Err(not_object(&at, View::json(Some(v)).kind()));
        };
        if let Some(h) = obj.get("header") {
            self.read_header_line(h, &at)?;
            return Ok(false);
        }
        let format = match self.format {
            Some(f) => f,
            None => {
                let f = Format::detect(obj).ok_or_else(|| unknown_format(&at))?;
                self.format = Some(f);
                f
            }
        };
        self.frame_of_value(v, at, format, out)
    }

    /// A frame line given as a value, in `format`.
    fn frame_of_value(
        &mut self,
        v: &Value,
        at: Location,
        format: Format,
        out: &mut Frame,
    ) -> Result<bool, InputError> {
        let Value::Object(obj) = v else {
            return Err(not_object(&at, View::json(Some(v)).kind()));
        };
        let parsed = match format {
            Format::Native => {
                let mut rec = std::mem::take(&mut self.record);
                // A value is a deserializer that cannot fail on a record.
                let r = match rec.fill(v) {
                    Ok(()) => self.native(&rec, at, out),
                    Err(e) => Err(invalid(&at, "line", e.to_string())),
                };
                self.record = rec;
                return match r {
                    Ok(true) => self.finish_frame(out, format).map(|()| true),
                    other => other,
                };
            }
            Format::ReactTorch => self.react_torch(obj, at),
            Format::ReactOnnx => self.react_onnx(obj, at),
        };
        match parsed? {
            Some(f) => {
                *out = f;
                self.finish_frame(out, format).map(|()| true)
            }
            None => Ok(false), // a dropped frame
        }
    }

    fn read_header_line(&mut self, h: &Value, at: &Location) -> Result<(), InputError> {
        if self.last_frame.is_some() || self.next_auto_frame > 0 {
            return Err(invalid(at, "header", "a header must be the first line"));
        }
        self.read_header(h, at)
    }

    /// The per-frame cap, then (for a closed vocabulary) the names outside it.
    fn finish_frame(&mut self, f: &mut Frame, format: Format) -> Result<(), InputError> {
        self.cap_objects(f, format)?;
        if self.opts.closed_vocab {
            self.restrict(f);
        }
        Ok(())
    }

    /// The id of class `name`: interned, or for a closed vocabulary looked up
    /// ([`UNKNOWN`] when it is not there).
    pub(super) fn class_id(&mut self, name: &str) -> u32 {
        if self.opts.closed_vocab {
            self.vocab.classes.get(name).unwrap_or(UNKNOWN)
        } else {
            self.vocab.classes.intern(name)
        }
    }

    /// The id of predicate `name`, as [`class_id`](Self::class_id).
    pub(super) fn pred_id(&mut self, name: &str) -> u32 {
        if self.opts.closed_vocab {
            self.vocab.predicates.get(name).unwrap_or(UNKNOWN)
        } else {
            self.vocab.predicates.intern(name)
        }
    }

    /// A closed vocabulary's drops: objects of other classes (and the relations that
    /// name them), relations of other predicates, the other predicates' scores of a
    /// distribution (and a distribution left empty). Nothing is counted: they are not
    /// faults, only outside the task.
    fn restrict(&mut self, f: &mut Frame) {
        f.retain_objects(|o| o.class != UNKNOWN);
        // The last list restricted and what is left of it, so that the frame's
        // distributions keep sharing one list (and the scores are filtered in place).
        type List = Arc<[PredId]>;
        let mut last: Option<(List, List)> = None;
        let lists = &mut self.lists;
        let scratch = &mut self.scratch.list;
        f.relations.retain_mut(|r| match &mut r.scores {
            RelScores::Single { predicate, .. } => *predicate != UNKNOWN,
            RelScores::Dist(d) => {
                if d.preds.contains(&UNKNOWN) {
                    let kept = match &last {
                        Some((from, kept)) if Arc::ptr_eq(from, &d.preds) => kept.clone(),
                        _ => {
                            scratch.clear();
                            scratch.extend(d.preds.iter().copied().filter(|&p| p != UNKNOWN));
                            let kept = lists.share(scratch);
                            last = Some((d.preds.clone(), kept.clone()));
                            kept
                        }
                    };
                    let mut i = 0;
                    let from = &d.preds;
                    d.scores.retain(|_| {
                        i += 1;
                        from[i - 1] != UNKNOWN
                    });
                    d.preds = kept;
                }
                !d.is_empty()
            }
        });
    }

    /// At most `max_objects` detections per frame: an error, or for a lenient reader
    /// the highest-scoring ones (in their order; relations naming a dropped one go).
    fn cap_objects(&mut self, f: &mut Frame, format: Format) -> Result<(), InputError> {
        let cap = self.opts.max_objects;
        let n = f.objects.len();
        if n <= cap {
            return Ok(());
        }
        let e = invalid(
            &Location {
                line: self.line,
                frame: Some(f.index),
            },
            if format == Format::Native {
                "objects"
            } else {
                "boxes"
            },
            format!("{n} objects, more than the cap of {cap} per frame"),
        );
        if !self.opts.lenient {
            return Err(e);
        }
        let mut order: Vec<usize> = (0..n).collect();
        // Stable: among equal scores the earlier objects stay.
        order.sort_by(|&a, &b| f.objects[b].score.total_cmp(&f.objects[a].score));
        let mut keep = vec![false; n];
        for &i in &order[..cap] {
            keep[i] = true;
        }
        let mut i = 0;
        f.retain_objects(|_| {
            i += 1;
            keep[i - 1]
        });
        for _ in cap..n {
            self.dropped.add("objects over the per-frame cap", &e);
        }
        Ok(())
    }

    /// Frame number and time; checks the order. `frame` is the frame number found
    /// (absent: `required` makes it an error, else the next automatic number). `Ok(None)`
    /// when a lenient reader drops an out-of-order frame.
    pub(super) fn frame_index(
        &mut self,
        frame: View,
        t: View,
        at: &mut Location,
        required: bool,
    ) -> Result<Option<(u64, f64)>, InputError> {
        let index = match frame {
            View::Absent if required => return Err(invalid(at, "frame", "missing")),
            View::Absent => self.next_auto_frame,
            v => uint(v, at, "frame")?,
        };
        at.frame = Some(index);
        if let Some(last) = self.last_frame {
            if index <= last {
                let e = invalid(
                    at,
                    "frame",
                    format!("frame {index} comes after frame {last}: frames must increase"),
                );
                if self.opts.lenient {
                    self.dropped.add("out-of-order frames", &e);
                    return Ok(None);
                }
                return Err(e);
            }
        }
        let t = match t {
            View::Absent => {
                let fps = self.fps();
                if !(fps.is_finite() && fps > 0.0) {
                    return Err(invalid(
                        at,
                        "t",
                        format!("missing, and the frame rate {fps} is not a positive rate to time the frame by"),
                    ));
                }
                index as f64 / fps
            }
            v => finite(v, at, "t")?,
        };
        if let Some(last) = self.last_t.filter(|&last| t < last) {
            let e = invalid(
                at,
                "t",
                format!("{t} is earlier than the previous frame's {last}: times must not decrease"),
            );
            if self.opts.lenient {
                self.dropped.add("frames with decreasing t", &e);
                return Ok(None);
            }
            return Err(e);
        }
        self.last_t = Some(t);
        self.last_frame = Some(index);
        self.next_auto_frame = index + 1;
        Ok(Some((index, t)))
    }

    /// Records whether this stream has ids; errors when a frame disagrees.
    pub(super) fn check_ids(
        &mut self,
        with: usize,
        without: usize,
        at: &Location,
    ) -> Result<bool, InputError> {
        if with > 0 && without > 0 {
            return Err(invalid(at, "objects[].id", format!("{with} objects have an id and {without} have none: give every object an id, or none")));
        }
        if with + without == 0 {
            return Ok(self.has_ids.unwrap_or(false));
        }
        let this = with > 0;
        match self.has_ids {
            None => self.has_ids = Some(this),
            Some(prev) if prev != this => {
                return Err(invalid(
                    at,
                    "objects[].id",
                    if prev {
                        "objects have no id, but earlier frames have ids"
                    } else {
                        "objects have ids, but earlier frames have none"
                    },
                ))
            }
            _ => {}
        }
        Ok(this)
    }

    /// A native frame record into `out` (its buffers and distributions reused):
    /// `Ok(false)` when a lenient reader drops the frame.
    fn native(
        &mut self,
        rec: &FrameRecord,
        mut at: Location,
        out: &mut Frame,
    ) -> Result<bool, InputError> {
        let Some((index, t)) = self.frame_index(
            View::of(rec, rec.frame),
            View::of(rec, rec.t),
            &mut at,
            true,
        )?
        else {
            return Ok(false);
        };
        let objs: &[ObjectRecord] = match rec.objects {
            Raw::Array => &rec.objs,
            Raw::Absent => {
                if let Some(k) = rec.react_key() {
                    return Err(invalid(
                        &at,
                        "objects",
                        format!("missing, and the line has the REACT key {k:?}: a REACT dump? (--format react-torch or react-onnx)"),
                    ));
                }
                &[]
            }
            other => {
                return Err(invalid(
                    &at,
                    "objects",
                    format!("expected an array, found {}", kind(other)),
                ))
            }
        };
        let with_id = objs.iter().filter(|o| o.id.is_given()).count();
        let has_ids = self.check_ids(with_id, objs.len() - with_id, &at)?;

        // The distributions of the frame recycled, for this frame's relations.
        let mut sc = std::mem::take(&mut self.scratch);
        for r in out.relations.drain(..) {
            if let RelScores::Dist(Dist { scores: mut v, .. }) = r.scores {
                if sc.pool.len() < sc.pool_cap {
                    v.clear();
                    sc.pool.push(v);
                }
            }
        }
        out.objects.clear();
        out.index = index;
        out.t = t;
        let r = self.objects_and_relations(rec, objs, has_ids, &at, &mut sc, out);
        self.scratch = sc;
        r.map(|()| true)
    }

    fn objects_and_relations(
        &mut self,
        rec: &FrameRecord,
        objs: &[ObjectRecord],
        has_ids: bool,
        at: &Location,
        sc: &mut Scratch,
        out: &mut Frame,
    ) -> Result<(), InputError> {
        let lenient = self.opts.lenient;
        sc.ids.clear();
        sc.keep.clear();
        sc.labels.clear();
        // Each object's own checks, in order (its id's uniqueness after).
        let mut failed: Vec<(usize, InputError)> = Vec::new();
        for (i, o) in objs.iter().enumerate() {
            match object(rec, o, i, has_ids, at) {
                Ok((ob, label)) => {
                    if let Some(id) = ob.id {
                        sc.ids.push((id, i));
                    }
                    sc.keep.push(Some(out.objects.len()));
                    sc.labels.push(label);
                    out.objects.push(ob);
                }
                Err(e) if lenient => {
                    sc.keep.push(None);
                    failed.push((i, e));
                }
                Err(e) => {
                    failed.push((i, e));
                    break;
                }
            }
        }
        // Ids: the first of each id stays, a later one is a duplicate (an error, or a
        // lenient drop) at its own place in the order of the objects.
        let mut dups: Vec<(usize, u64)> = Vec::new();
        // Ids usually come in increasing order: then there is nothing to sort or find.
        if has_ids && !sc.ids.windows(2).all(|w| w[0].0 < w[1].0) {
            sc.ids.sort_unstable();
            for w in sc.ids.windows(2) {
                if w[0].0 == w[1].0 {
                    dups.push((w[1].1, w[1].0));
                }
            }
        }
        let dup_error = |i: usize, id: u64| {
            invalid(
                at,
                format!("objects[{i}].id"),
                format!("duplicate id {id} in this frame"),
            )
        };
        if !lenient {
            let first_dup = dups.iter().min_by_key(|d| d.0);
            let fault = match (first_dup, failed.pop()) {
                (Some(&(i, id)), Some((j, _))) if i < j => Some((i, dup_error(i, id))),
                (Some(&(i, id)), None) => Some((i, dup_error(i, id))),
                (_, Some((j, e))) => Some((j, e)),
                (None, None) => None,
            };
            if let Some((at_object, e)) = fault {
                // The classes of the objects before the fault, interned as the
                // reader always has (object by object), so that the vocabulary a
                // caller keeps after an error is the one it always was.
                for t in &sc.labels[..at_object] {
                    let name = rec.str(*t);
                    if self.opts.closed_vocab {
                        continue;
                    }
                    self.vocab.classes.intern(name);
                }
                return Err(e);
            }
        } else if !failed.is_empty() || !dups.is_empty() {
            // Counted in the order of the objects.
            let mut drops: Vec<(usize, InputError)> = failed;
            drops.extend(dups.iter().map(|&(i, id)| (i, dup_error(i, id))));
            drops.sort_by_key(|d| d.0);
            for (_, e) in &drops {
                self.dropped.add("objects", e);
            }
            if !dups.is_empty() {
                let gone: Vec<usize> = dups.iter().filter_map(|d| sc.keep[d.0]).collect();
                let mut k = 0;
                let mut n = 0;
                sc.labels.retain(|_| {
                    k += 1;
                    !gone.contains(&(k - 1))
                });
                out.objects.retain(|_| {
                    n += 1;
                    !gone.contains(&(n - 1))
                });
                let mut next = 0;
                for (i, slot) in sc.keep.iter_mut().enumerate() {
                    if slot.is_some() {
                        if dups.iter().any(|d| d.0 == i) {
                            *slot = None;
                        } else {
                            *slot = Some(next);
                            next += 1;
                        }
                    }
                }
                sc.ids.retain(|&(_, i)| !dups.iter().any(|d| d.0 == i));
            }
        }
        // The ids resolved to kept positions (sorted by id, so searched).
        for e in sc.ids.iter_mut() {
            e.1 = sc.keep[e.1].unwrap_or(usize::MAX);
        }
        // The classes, interned in the order of the objects.
        let closed = self.opts.closed_vocab;
        for (k, t) in sc.labels.iter().enumerate() {
            let name = rec.str(*t);
            out.objects[k].class = id_at(&mut self.vocab.classes, closed, &mut sc.classes, k, name);
        }

        let rels: &[RelationRecord] = match rec.relations {
            Raw::Absent => &[],
            Raw::Array => &rec.rels,
            other => {
                return Err(invalid(
                    at,
                    "relations",
                    format!("expected an array, found {}", kind(other)),
                ))
            }
        };
        let mut n_dist = 0;
        let mut entry = 0;
        for (i, r) in rels.iter().enumerate() {
            let res = self.relation(rec, r, i, has_ids, objs.len(), at, sc, &mut entry);
            match res {
                Ok(rel) => {
                    if matches!(rel.scores, RelScores::Dist(_)) {
                        n_dist += 1;
                    }
                    out.relations.push(rel);
                }
                Err(e) if lenient => self.dropped.add("relations", &e),
                Err(e) => return Err(e),
            }
        }
        sc.pool_cap = sc.pool_cap.max(n_dist);
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn relation(
        &mut self,
        rec: &FrameRecord,
        r: &RelationRecord,
        i: usize,
        has_ids: bool,
        n_objects: usize,
        at: &Location,
        sc: &mut Scratch,
        entry: &mut usize,
    ) -> Result<Relation, InputError> {
        let f = |name: &str| format!("relations[{i}].{name}");
        if r.kind != Raw::Object {
            return Err(invalid(
                at,
                format!("relations[{i}]"),
                format!("expected an object, found {}", kind(r.kind)),
            ));
        }
        let end = |raw: Raw, name: &str| -> Result<usize, InputError> {
            let k = match raw {
                Raw::U64(k) => k,
                Raw::Absent => return Err(invalid(at, f(name), "missing")),
                raw => uint(View::of(rec, raw), at, &f(name))?,
            };
            if has_ids {
                // Ids 1, 2, 3, ... (the usual numbering) are found at once.
                if let Some(&(id, p)) = sc.ids.get((k as usize).wrapping_sub(1)) {
                    if id == k {
                        return Ok(p);
                    }
                }
                match sc.ids.binary_search_by_key(&k, |e| e.0) {
                    Ok(j) => Ok(sc.ids[j].1),
                    Err(_) => Err(invalid(
                        at,
                        f(name),
                        format!("no object with id {k} in this frame"),
                    )),
                }
            } else {
                let p = usize::try_from(k).unwrap_or(usize::MAX);
                if p >= n_objects {
                    return Err(invalid(at, f(name), format!("object position {k} out of range: the frame has {n_objects} objects (no ids in this stream, so relations refer to positions)")));
                }
                sc.keep[p]
                    .ok_or_else(|| invalid(at, f(name), format!("refers to dropped object {k}")))
            }
        };
        let subject = end(r.subject, "subject")?;
        let object = end(r.object, "object")?;
        if subject == object {
            return Err(invalid(
                at,
                f("object"),
                "a relation from an object to itself",
            ));
        }
        let closed = self.opts.closed_vocab;
        let scores = match r.scores {
            ScoresRecord::Map(start, end) => {
                let field = || f("scores");
                let entries = &rec.dist[start as usize..end as usize];
                // A JSON object's entries in name order, the last of a name counting
                // (as a `serde_json::Value` holds them).
                let sorted = entries
                    .windows(2)
                    .all(|w| rec.str(w[0].0) < rec.str(w[1].0));
                if !sorted {
                    sc.order.clear();
                    sc.order.extend(0..entries.len() as u32);
                    sc.order.sort_by(|&a, &b| {
                        rec.str(entries[a as usize].0)
                            .cmp(rec.str(entries[b as usize].0))
                    });
                    // Stable: of equal names the last is last; keep it alone.
                    dedup_last(&mut sc.order, |a, b| {
                        rec.str(entries[a as usize].0) == rec.str(entries[b as usize].0)
                    });
                }
                let n = if sorted {
                    entries.len()
                } else {
                    sc.order.len()
                };
                let mut d = sc.pool.pop().unwrap_or_default();
                d.clear();
                sc.list.clear();
                for k in 0..n {
                    let (name, x) = entries[if sorted { k } else { sc.order[k] as usize }];
                    let name = rec.str(name);
                    let x = match score_fast(x) {
                        Some(x) => x,
                        None => score01(View::of(rec, x), at, &format!("{}.{name}", field()))?,
                    };
                    sc.list.push(id_at(
                        &mut self.vocab.predicates,
                        closed,
                        &mut sc.dist_preds,
                        *entry,
                        name,
                    ));
                    *entry += 1;
                    d.push(x);
                }
                RelScores::Dist(Dist::new(self.lists.share(&sc.list), d))
            }
            ScoresRecord::Array(start, end) => {
                let field = || f("scores");
                let a = &rec.arr[start as usize..end as usize];
                if self.header_preds.is_empty() {
                    return Err(invalid(
                        at,
                        field(),
                        "an array of scores needs the header's \"predicates\" list",
                    ));
                }
                if a.len() != self.header_preds.len() {
                    return Err(invalid(
                        at,
                        field(),
                        format!(
                            "{} scores for {} header predicates",
                            a.len(),
                            self.header_preds.len()
                        ),
                    ));
                }
                let mut d = sc.pool.pop().unwrap_or_default();
                d.clear();
                for (j, &x) in a.iter().enumerate() {
                    d.push(match score_fast(x) {
                        Some(x) => x,
                        None => score01(View::of(rec, x), at, &format!("{}[{j}]", field()))?,
                    });
                }
                RelScores::Dist(Dist::new(self.header_preds.clone(), d))
            }
            ScoresRecord::Other(v) => {
                return Err(invalid(
                    at,
                    f("scores"),
                    format!(
                        "expected an object or an array of scores, found {}",
                        kind(v)
                    ),
                ))
            }
            ScoresRecord::Absent => {
                let p = match r.predicate {
                    Raw::Str(s) if !blank(rec.str(s)) => rec.str(s),
                    Raw::Absent => {
                        return Err(invalid(
                            at,
                            f("predicate"),
                            "missing (give \"predicate\" and \"score\", or \"scores\")",
                        ))
                    }
                    v => {
                        return Err(invalid(
                            at,
                            f("predicate"),
                            format!("expected a predicate name, found {}", kind(v)),
                        ))
                    }
                };
                let score = match r.score {
                    Raw::Absent => 1.0,
                    v => match score_fast(v) {
                        Some(x) => x,
                        None => score01(View::of(rec, v), at, &f("score"))?,
                    },
                };
                let layer = match r.layer {
                    Raw::Absent | Raw::Null => None,
                    Raw::Str(s) => {
                        let s = rec.str(s);
                        Some(Layer::parse(s).ok_or_else(|| {
                            invalid(at, f("layer"), format!("unknown layer {s:?} (functional, topological, part_whole, attributive)"))
                        })?)
                    }
                    v => {
                        return Err(invalid(
                            at,
                            f("layer"),
                            format!("expected a layer name, found {}", kind(v)),
                        ))
                    }
                };
                RelScores::Single {
                    predicate: id_at(&mut self.vocab.predicates, closed, &mut sc.preds, i, p),
                    score,
                    layer,
                }
            }
        };
        Ok(Relation {
            subject,
            object,
            scores,
        })
    }
}

/// One object's checks, in the JSON reader's order: label, box, score, id (its
/// uniqueness is checked after, for the frame). The object, its class not yet set, and
/// its label.
fn object(
    rec: &FrameRecord,
    o: &ObjectRecord,
    i: usize,
    has_ids: bool,
    at: &Location,
) -> Result<(Object, Text), InputError> {
    let f = |name: &str| format!("objects[{i}].{name}");
    if o.kind != Raw::Object {
        return Err(invalid(
            at,
            format!("objects[{i}]"),
            format!("expected an object, found {}", kind(o.kind)),
        ));
    }
    let label = match o.label {
        Raw::Str(s) if !blank(rec.str(s)) => s,
        Raw::Str(_) => return Err(invalid(at, f("label"), "empty label")),
        Raw::Absent => return Err(invalid(at, f("label"), "missing")),
        v => {
            return Err(invalid(
                at,
                f("label"),
                format!("expected a string, found {}", kind(v)),
            ))
        }
    };
    if o.bbox.raw == Raw::Absent {
        return Err(invalid(at, f("box"), "missing"));
    }
    let bbox = bbox(rec, &o.bbox, at, &|| f("box"))?;
    let score = match o.score {
        Raw::Absent => 1.0,
        v => match score_fast(v) {
            Some(x) => x,
            None => score01(View::of(rec, v), at, &f("score"))?,
        },
    };
    let id = if has_ids {
        Some(match o.id {
            Raw::U64(k) => k,
            // An object without an id in a frame with ids was refused before.
            v => uint(View::of(rec, v), at, &f("id"))?,
        })
    } else {
        None
    };
    Ok((
        Object {
            id,
            class: 0,
            bbox,
            score,
        },
        label,
    ))
}

/// A score in [0, 1] without the general path (`None`: take it).
#[inline]
fn score_fast(v: Raw) -> Option<f64> {
    match v {
        Raw::F64(x) if (0.0..=1.0).contains(&x) => Some(x),
        Raw::U64(u @ 0..=1) => Some(u as f64),
        _ => None,
    }
}

/// Removes from the sorted `o` every entry followed by an equal one (`eq`), so the last
/// of each run stays.
fn dedup_last(o: &mut Vec<u32>, eq: impl Fn(u32, u32) -> bool) {
    let mut w = 0;
    for r in 0..o.len() {
        if r + 1 < o.len() && eq(o[r], o[r + 1]) {
            continue;
        }
        o[w] = o[r];
        w += 1;
    }
    o.truncate(w);
}

/// The id of `name`: interned (or looked up, for a `closed` vocabulary), first trying
/// the id `cache` holds for position `i` (a string compare instead of a hash); records
/// the id for the next frame.
#[inline]
fn id_at(interner: &mut Interner, closed: bool, cache: &mut Vec<u32>, i: usize, name: &str) -> u32 {
    if let Some(&id) = cache.get(i) {
        if interner.names().get(id as usize).is_some_and(|n| n == name) {
            return id;
        }
    }
    let id = if closed {
        interner.get(name).unwrap_or(UNKNOWN)
    } else {
        interner.intern(name)
    };
    match cache.get_mut(i) {
        Some(c) => *c = id,
        None => {
            cache.resize(i, UNKNOWN);
            cache.push(id);
        }
    }
    id
}

/// The format a record's keys name: `objects` is native; else the REACT keys decide;
/// else `frame` alone is a native frame without objects (as [`Format::detect`]).
fn detect(rec: &FrameRecord) -> Option<Format> {
    let has = |k: &str| {
        Format::REACT_KEYS
            .iter()
            .position(|n| *n == k)
            .is_some_and(|i| rec.react_keys & (1 << i) != 0)
    };
    if rec.objects != Raw::Absent {
        Some(Format::Native)
    } else if has("pred_labels") || has("pred_rel_scores") {
        Some(Format::ReactTorch)
    } else if has("rels") || has("boxes") {
        Some(Format::ReactOnnx)
    } else if rec.frame != Raw::Absent {
        Some(Format::Native)
    } else {
        None
    }
}

/// Fills `rec` from a JSON line through serde_json, as `serde_json::from_str` reads a
/// value (the same errors, at the same places).
fn fill_json(rec: &mut FrameRecord, text: &str) -> Result<(), serde_json::Error> {
    let mut de = serde_json::Deserializer::from_str(text);
    rec.fill(&mut de)?;
    de.end()
}

fn json_error(e: serde_json::Error, at: &Location, newline: bool) -> InputError {
    InputError::Json {
        at: at.clone(),
        message: if newline {
            e.to_string()
        } else {
            format!("{e} (the last line has no newline: is the input cut?)")
        },
    }
}

fn not_object(at: &Location, found: &str) -> InputError {
    invalid(at, "line", format!("expected a JSON object, found {found}"))
}

fn unknown_format(at: &Location) -> InputError {
    invalid(at, "line", "unknown format: expected a native frame (\"frame\", \"objects\") or a REACT dump (\"boxes\", \"pred_labels\" or \"rels\")")
}
