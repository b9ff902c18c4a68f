//! Readers for the frame streams grasp learns from.
//!
//! * the native JSON Lines format (README.md, "Input: native JSON Lines"): an optional
//!   header line, then one frame per line;
//! * REACT / SGG-Benchmark PyTorch post-processor dumps, one JSON object per line:
//!   `boxes` (N,4) xyxy, `pred_labels` (N,) 1-based, `pred_scores` (N,),
//!   `rel_pair_idxs` (R,2), `pred_rel_scores` (R,C+1) with background in column 0;
//! * REACT ONNX dumps, one JSON object per line: `boxes` (N,6)
//!   `[x1,y1,x2,y2,label,score]` in the letterboxed 640 frame, `rels` (M,5)
//!   `[subj, obj, label, triplet_score, rel_score]`.
//!
//! The reader streams: it holds one line at a time, so memory does not grow with the
//! length of the input. A line is at most [`MAX_LINE_BYTES`] (64 MiB) and a frame at most
//! [`MAX_OBJECTS_PER_FRAME`] (4,096) detections; a UTF-8 byte-order mark at the start is
//! skipped; times (`t`) must not decrease. Every error names the line, the frame when known, and the
//! field (`line 13 (frame 12), objects[3].box: x2 < x1`).
//!
//! Modules: [`format`](mod@format) (recognition), [`header`], `native` and `fast` (its
//! typed fast path, which accepts or hands the line to `native`), `react` (shared by the
//! two dump readers), `react_torch`, `react_onnx`, `check` (field checks) and
//! [`error`] (location and error type).

mod check;
pub mod error;
mod fast;
pub mod format;
pub mod header;
mod native;
mod react;
mod react_onnx;
mod react_torch;

pub use error::{InputError, Location};
pub use format::Format;
pub use header::Header;

use crate::model::{Frame, PredId};
use crate::vocab::Vocab;
use check::{finite, invalid, kind, uint};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::sync::Arc;

/// Default frame rate when neither the header nor the caller gives one.
pub const DEFAULT_FPS: f64 = 30.0;
/// The longest line a reader accepts, in bytes (64 MiB, without the newline): a longer
/// line is an error naming it, and is never held in memory whole.
pub const MAX_LINE_BYTES: usize = 64 << 20;
/// The most detections (objects, or a REACT dump's boxes) one frame may carry: 4,096.
/// The tracker's cost grows with the square of it.
pub const MAX_OBJECTS_PER_FRAME: usize = 4096;

/// How to read a stream.
#[derive(Debug, Clone)]
pub struct ReaderOptions {
    /// `None`: recognize the format from the first frame line.
    pub format: Option<Format>,
    /// Overrides the header's fps.
    pub fps: Option<f64>,
    /// Drop bad objects, relations and out-of-order frames with a count instead of
    /// failing (the warning names the first item dropped of each kind).
    pub lenient: bool,
    /// The longest line accepted, in bytes ([`MAX_LINE_BYTES`] by default).
    pub max_line_bytes: usize,
    /// The most detections per frame ([`MAX_OBJECTS_PER_FRAME`] by default). A lenient
    /// reader keeps the highest-scoring ones and counts the others as dropped.
    pub max_objects: usize,
}

impl Default for ReaderOptions {
    fn default() -> Self {
        Self {
            format: None,
            fps: None,
            lenient: false,
            max_line_bytes: MAX_LINE_BYTES,
            max_objects: MAX_OBJECTS_PER_FRAME,
        }
    }
}

/// What a lenient reader dropped, by kind of fault.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Dropped {
    /// Per kind of fault (`objects`, `relations`, `out-of-order frames`), how many were dropped.
    pub counts: BTreeMap<String, usize>,
    /// The first dropped item of each kind, for the warning message.
    pub first: BTreeMap<String, String>,
}

impl Dropped {
    fn add(&mut self, kind: &str, err: &InputError) {
        *self.counts.entry(kind.to_owned()).or_default() += 1;
        self.first
            .entry(kind.to_owned())
            .or_insert_with(|| err.to_string());
    }
    /// How many items were dropped in all.
    pub fn total(&self) -> usize {
        self.counts.values().sum()
    }
}

/// The predicate lists of a stream's distributions, so that distributions over the
/// same predicates in the same order share one list ([`crate::Dist`]): a frame reads
/// without allocating a list once its lists have been seen.
#[derive(Debug, Default)]
struct PredLists {
    /// The lists, the most recently used first.
    lists: Vec<Arc<[PredId]>>,
}

impl PredLists {
    /// The most lists kept; past it the least recently used goes.
    const CAP: usize = 32;

    /// The shared list equal to `preds`, made when new.
    fn share(&mut self, preds: &[PredId]) -> Arc<[PredId]> {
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

/// A streaming reader of frames. Iterate it to get frames in order.
pub struct FrameReader<R> {
    input: R,
    buf: Vec<u8>,
    line: usize,
    opts: ReaderOptions,
    format: Option<Format>,
    header: Header,
    vocab: Vocab,
    /// Whether the stream's objects carry ids; fixed by the first frame with objects.
    has_ids: Option<bool>,
    last_frame: Option<u64>,
    /// The time of the last frame read, to check that times do not decrease.
    last_t: Option<f64>,
    /// Frame counter for REACT dumps that carry no frame number.
    next_auto_frame: u64,
    dropped: Dropped,
    /// Header predicate ids, for distributions given as arrays (the list they share).
    header_preds: Arc<[PredId]>,
    /// The predicate lists of the distributions read so far, shared between them.
    lists: PredLists,
    /// Whether native lines try the typed fast path first (off only to check it
    /// against the `Value` path, in the fuzz checks).
    fast: bool,
    /// Whether the fast path tries its scanner before its serde seeds (off only to
    /// check the one against the other, in the fuzz checks).
    scan: bool,
    /// The fast path's buffers, reused from line to line.
    scratch: fast::Scratch,
    done: bool,
}

impl<R: BufRead> FrameReader<R> {
    /// A reader of `input` with a fresh vocabulary.
    pub fn new(input: R, opts: ReaderOptions) -> Self {
        Self {
            input,
            buf: Vec::new(),
            line: 0,
            format: opts.format,
            opts,
            header: Header::default(),
            vocab: Vocab::default(),
            has_ids: None,
            last_frame: None,
            last_t: None,
            next_auto_frame: 0,
            dropped: Dropped::default(),
            header_preds: Arc::default(),
            lists: PredLists::default(),
            fast: true,
            scan: true,
            scratch: fast::Scratch::default(),
            done: false,
        }
    }

    /// Reads every line through the `Value` path alone (the fuzz checks compare).
    pub(crate) fn without_fast_path(mut self) -> Self {
        self.fast = false;
        self
    }

    /// Reads native lines through the fast path's serde seeds alone, without its
    /// scanner (the fuzz checks compare).
    pub(crate) fn without_scanner(mut self) -> Self {
        self.scan = false;
        self
    }

    /// A reader that continues `vocab` (so that class and predicate ids agree across
    /// several streams).
    pub fn with_vocab(input: R, opts: ReaderOptions, vocab: Vocab) -> Self {
        let mut r = Self::new(input, opts);
        r.vocab = vocab;
        r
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
    /// Reads the next frame into `frame`, reusing its buffers (and its relations'
    /// distributions): `Ok(false)` at the end. A caller that hands the same frame back
    /// each time makes the reader allocate nothing per frame on the native fast path,
    /// so that glibc's heap stays flat on a long stream (blocks that live one frame,
    /// between the few that live long, fragment it). After an error or the end it
    /// reads no further, as the iterator; `frame` is then unspecified.
    pub fn next_into(&mut self, frame: &mut Frame) -> Result<bool, InputError> {
        if self.done {
            return Ok(false);
        }
        let r = self.next_frame(frame);
        if !matches!(r, Ok(true)) {
            self.done = true;
        }
        r
    }

    /// Reads the next line into `out`; `Ok(false)` at the end.
    fn next_frame(&mut self, out: &mut Frame) -> Result<bool, InputError> {
        loop {
            self.buf.clear();
            let end = read_capped(&mut self.input, &mut self.buf, self.opts.max_line_bytes)?;
            let newline = match end {
                LineEnd::Eof => return Ok(false),
                LineEnd::TooLong => {
                    self.line += 1;
                    return Err(self.too_long());
                }
                LineEnd::Newline => true,
                LineEnd::Unterminated => false,
            };
            let buf = std::mem::take(&mut self.buf);
            let parsed = self.parse_line(&buf, newline, out);
            self.buf = buf;
            if parsed? {
                return Ok(true);
            }
        }
    }

    fn too_long(&self) -> InputError {
        InputError::Line {
            at: Location {
                line: self.line,
                frame: None,
            },
            message: format!(
                "longer than the cap of {} bytes per line",
                self.opts.max_line_bytes
            ),
        }
    }

    /// Reads one line given by the caller instead of the input (a frame handed over in
    /// memory, by the Python binding say), with the checks, line count and messages of a
    /// streamed line; `Ok(None)` for a header, a blank line or a frame a lenient reader
    /// dropped. A trailing newline is optional.
    pub fn push_line(&mut self, line: &[u8]) -> Result<Option<Frame>, InputError> {
        let line = line.strip_suffix(b"\n").unwrap_or(line);
        if line.len() > self.opts.max_line_bytes {
            self.line += 1;
            return Err(self.too_long());
        }
        let mut f = Frame::default();
        Ok(self.parse_line(line, true, &mut f)?.then_some(f))
    }

    /// Parses one line (without its newline; `newline` tells whether it had one) into
    /// `out`; `Ok(false)` for a header, a blank line or a dropped frame.
    fn parse_line(
        &mut self,
        raw: &[u8],
        newline: bool,
        out: &mut Frame,
    ) -> Result<bool, InputError> {
        self.line += 1;
        let at = Location {
            line: self.line,
            frame: None,
        };
        let mut raw = raw;
        if self.line == 1 {
            // A UTF-8 byte-order mark some editors write: skip it.
            raw = raw.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(raw);
        }
        let parsed = match std::str::from_utf8(raw) {
            Err(e) => Err(InputError::Line {
                at: at.clone(),
                message: format!(
                    "not valid UTF-8 (at byte {} of the line)",
                    e.valid_up_to() + 1
                ),
            }),
            Ok(text) => {
                let text = text.trim();
                if text.is_empty() {
                    return Ok(false);
                }
                if self.fast
                    && self.format == Some(Format::Native)
                    && !self.opts.lenient
                    && self.native_fast_into(text, out)
                {
                    return self.cap_objects(out, Format::Native).map(|()| true);
                }
                serde_json::from_str::<Value>(text).map_err(|e| InputError::Json {
                    at: at.clone(),
                    message: if newline {
                        e.to_string()
                    } else {
                        format!("{e} (the last line has no newline: is the input cut?)")
                    },
                })
            }
        };
        let value = match parsed {
            Ok(v) => v,
            // A stream cut mid-line: a lenient reader drops the last line.
            Err(e) if !newline && self.opts.lenient => {
                self.dropped.add("truncated last line", &e);
                return Ok(false);
            }
            Err(e) => return Err(e),
        };
        let Value::Object(obj) = value else {
            return Err(invalid(
                &at,
                "line",
                format!("expected a JSON object, found {}", kind(&value)),
            ));
        };
        if let Some(h) = obj.get("header") {
            if self.last_frame.is_some() || self.next_auto_frame > 0 {
                return Err(invalid(&at, "header", "a header must be the first line"));
            }
            self.read_header(h, &at)?;
            return Ok(false);
        }
        let format = match self.format {
            Some(f) => f,
            None => {
                let f = Format::detect(&obj).ok_or_else(|| {
                    invalid(&at, "line", "unknown format: expected a native frame (\"frame\", \"objects\") or a REACT dump (\"boxes\", \"pred_labels\" or \"rels\")")
                })?;
                self.format = Some(f);
                f
            }
        };
        let parsed = match format {
            Format::Native => self.native(&obj, at),
            Format::ReactTorch => self.react_torch(&obj, at),
            Format::ReactOnnx => self.react_onnx(&obj, at),
        };
        match parsed {
            Ok(Some(f)) => {
                *out = f;
                self.cap_objects(out, format).map(|()| true)
            }
            Ok(None) => Ok(false), // a dropped frame
            Err(e) => Err(e),
        }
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

    /// Frame number and time; checks the order. `Ok(None)` when a lenient reader
    /// drops an out-of-order frame.
    fn frame_index(
        &mut self,
        obj: &Map<String, Value>,
        at: &mut Location,
        required: bool,
    ) -> Result<Option<(u64, f64)>, InputError> {
        let index =
            match obj
                .get("frame")
                .or_else(|| if required { None } else { obj.get("image_id") })
            {
                Some(v) => uint(v, at, "frame")?,
                None if required => return Err(invalid(at, "frame", "missing")),
                None => self.next_auto_frame,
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
        let t = match obj.get("t") {
            Some(v) => finite(v, at, "t")?,
            None => {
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
    fn check_ids(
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
}

/// How [`read_capped`] ended a line.
pub(crate) enum LineEnd {
    /// No byte left.
    Eof,
    /// A line and its newline.
    Newline,
    /// The last line, without a newline.
    Unterminated,
    /// The line is longer than the cap (what was read of it is discarded).
    TooLong,
}

/// Appends one line of `input` (with its newline) to `buf`, reading at most `cap` bytes
/// of it besides the newline, so that an endless line costs `cap` bytes, not all memory.
pub(crate) fn read_capped<R: BufRead>(
    input: &mut R,
    buf: &mut Vec<u8>,
    cap: usize,
) -> std::io::Result<LineEnd> {
    loop {
        let avail = match input.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok(if buf.is_empty() {
                LineEnd::Eof
            } else {
                LineEnd::Unterminated
            });
        }
        // memchr: the byte-at-a-time scan was a tenth of the reader's instructions.
        let (take, done) = match memchr::memchr(b'\n', avail) {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        let content = if done { take - 1 } else { take };
        if buf.len() + content > cap {
            buf.clear();
            return Ok(LineEnd::TooLong);
        }
        buf.extend_from_slice(&avail[..take]);
        input.consume(take);
        if done {
            return Ok(LineEnd::Newline);
        }
    }
}

impl<R: BufRead> Iterator for FrameReader<R> {
    type Item = Result<Frame, InputError>;

    fn next(&mut self) -> Option<Self::Item> {
        // A fresh frame each time: the caller keeps it.
        let mut f = Frame::default();
        match self.next_into(&mut f) {
            Ok(true) => Some(Ok(f)),
            Ok(false) => None,
            Err(e) => Some(Err(e)),
        }
    }
}

#[cfg(test)]
mod tests;
