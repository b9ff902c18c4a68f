//! Readers for the frame streams grasp learns from.
//!
//! * the native JSON Lines format (docs/learn.md, "Input: native JSON Lines"): an optional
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
//! One record, one builder. A native frame, from whatever source, is first a
//! [`FrameRecord`] (its fields as given, [`record`]) and then goes through the one
//! [`FrameBuilder`] ([`builder`]), which applies every check and fills a
//! [`Frame`](crate::Frame). [`FrameReader`] is the line framing around it (the cap,
//! the byte-order mark, UTF-8, a cut last line, blank lines, the header line); a JSON
//! line is read into the record by a scanner of the plain line (`scan`), else by
//! serde_json, and both only fill the record: neither checks, so the messages are one
//! code. The robot's msgpack frames (`grasp serve`), Python dicts and a model's frames
//! fill the record directly, never through JSON text. REACT dumps, whose shapes
//! differ, are read from a `serde_json::Value` (`react`, `react_torch`,
//! `react_onnx`) on the builder's shared checks (frame order, time, ids, the cap, the
//! vocabulary).
//!
//! Why the scanner stays: on the 73,800-frame stream of `grasp bench stream`, serde_json's
//! generic deserialization into the record costs about twice the instructions of the
//! scanner on the same lines, and the reader is most of `grasp learn` on such a stream
//! (ARCHITECTURE.md, "Hand-written code, and why", has the figures). The fuzz check
//! reads every input with and without it and requires the same frames, vocabulary and
//! error.
//!
//! A builder can read against a closed vocabulary ([`ReaderOptions::closed_vocab`]):
//! names outside it are looked up, never interned, and what carries them is dropped,
//! so that a long `grasp serve` task keeps the memory it started with.
//!
//! Modules: [`format`](mod@format) (recognition), [`header`], [`record`], [`builder`],
//! `scan`, `react` (shared by the two dump readers), `react_torch`, `react_onnx`,
//! `check` (field checks) and [`error`] (location and error type).

pub mod builder;
mod check;
pub mod error;
pub mod format;
pub mod header;
mod react;
mod react_onnx;
mod react_torch;
pub mod record;
mod scan;

pub use builder::FrameBuilder;
pub use error::{InputError, Location};
pub use format::Format;
pub use header::Header;
pub use record::{BoxRecord, FrameRecord, ObjectRecord, Raw, RelationRecord, ScoresRecord, Text};

use crate::model::Frame;
use crate::vocab::Vocab;
use std::collections::BTreeMap;
use std::io::BufRead;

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
    /// Read against the vocabulary given ([`FrameReader::with_vocab`]) alone: a name
    /// outside it is looked up, never interned, and the objects of other classes (with
    /// the relations naming them), the relations of other predicates and the scores
    /// of other predicates in a distribution (a distribution left empty too) are
    /// dropped, uncounted, after every check. Off by default.
    pub closed_vocab: bool,
}

impl Default for ReaderOptions {
    fn default() -> Self {
        Self {
            format: None,
            fps: None,
            lenient: false,
            max_line_bytes: MAX_LINE_BYTES,
            max_objects: MAX_OBJECTS_PER_FRAME,
            closed_vocab: false,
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
    pub(crate) fn add(&mut self, kind: &str, err: &InputError) {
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

/// A streaming reader of frames: the line framing of a JSON Lines input around a
/// [`FrameBuilder`]. Iterate it to get frames in order.
pub struct FrameReader<R> {
    input: R,
    buf: Vec<u8>,
    builder: FrameBuilder,
    done: bool,
}

impl<R: BufRead> FrameReader<R> {
    /// A reader of `input` with a fresh vocabulary.
    pub fn new(input: R, opts: ReaderOptions) -> Self {
        Self::with_vocab(input, opts, Vocab::default())
    }

    /// A reader that continues `vocab` (so that class and predicate ids agree across
    /// several streams), or reads against it alone ([`ReaderOptions::closed_vocab`]).
    pub fn with_vocab(input: R, opts: ReaderOptions, vocab: Vocab) -> Self {
        Self {
            input,
            buf: Vec::new(),
            builder: FrameBuilder::with_vocab(opts, vocab),
            done: false,
        }
    }

    /// Reads every JSON line through serde_json alone, without the scanner (the fuzz
    /// checks and the measurements compare). Not a public API.
    #[doc(hidden)]
    pub fn without_scanner(mut self) -> Self {
        self.builder.scan = false;
        self
    }

    /// The builder: the stream's checks and state.
    pub fn builder(&self) -> &FrameBuilder {
        &self.builder
    }

    /// The builder, to push frames given in memory ([`FrameBuilder::push_record`]).
    pub fn builder_mut(&mut self) -> &mut FrameBuilder {
        &mut self.builder
    }

    /// The vocabulary, for the next stream.
    pub fn into_vocab(self) -> Vocab {
        self.builder.into_vocab()
    }

    /// The header, once read (empty before the first frame or when there is none).
    pub fn header(&self) -> &Header {
        self.builder.header()
    }

    /// The class and predicate names seen so far.
    pub fn vocab(&self) -> &Vocab {
        self.builder.vocab()
    }

    /// Mutable access, so a caller can pre-intern names (the agent classes, say).
    pub fn vocab_mut(&mut self) -> &mut Vocab {
        self.builder.vocab_mut()
    }

    /// The format in use (known after the first frame line).
    pub fn format(&self) -> Option<Format> {
        self.builder.format()
    }

    /// Whether the stream carries track ids (known after the first frame with objects).
    pub fn has_ids(&self) -> Option<bool> {
        self.builder.has_ids()
    }

    /// What a lenient reader dropped so far.
    pub fn dropped(&self) -> &Dropped {
        self.builder.dropped()
    }

    /// Frames per second: the caller's, else the header's, else 30.
    pub fn fps(&self) -> f64 {
        self.builder.fps()
    }

    /// Reads the next frame into `frame`, reusing its buffers (and its relations'
    /// distributions): `Ok(false)` at the end. A caller that hands the same frame back
    /// each time makes the reader allocate nothing per frame on a native stream of
    /// plain lines, so that glibc's heap stays flat on a long stream (blocks that live
    /// one frame, between the few that live long, fragment it). After an error or the
    /// end it reads no further, as the iterator; `frame` is then unspecified.
    ///
    /// # Errors
    /// The located error of the line ([`InputError`]), or the input's.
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

    /// Reads lines until one gives a frame into `out`; `Ok(false)` at the end.
    fn next_frame(&mut self, out: &mut Frame) -> Result<bool, InputError> {
        let cap = self.builder.opts.max_line_bytes;
        loop {
            self.buf.clear();
            let newline = match read_capped(&mut self.input, &mut self.buf, cap)? {
                LineEnd::Eof => return Ok(false),
                LineEnd::TooLong => return Err(self.builder.too_long()),
                LineEnd::Newline => {
                    self.buf.pop();
                    true
                }
                LineEnd::Unterminated => false,
            };
            if self.builder.line_into(&mut self.buf, newline, out)? {
                return Ok(true);
            }
        }
    }

    /// Reads one line given by the caller instead of the input (a frame handed over in
    /// memory, by the Python binding say), with the checks, line count and messages of a
    /// streamed line; `Ok(None)` for a header, a blank line or a frame a lenient reader
    /// dropped. A trailing newline is optional.
    ///
    /// # Errors
    /// The located error of the line ([`InputError`]).
    pub fn push_line(&mut self, line: &[u8]) -> Result<Option<Frame>, InputError> {
        self.builder.push_line(line)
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
