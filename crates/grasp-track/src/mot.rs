//! MOTChallenge text I/O: detections in, tracks out.
//!
//! Input lines are `frame,id,x,y,w,h,score[,class[,...]]` (top-left corner, width, height in
//! pixels; `id` is ignored). An 8th column holding `-1` means "no class"; any other value must
//! be a non-negative integer class. Output lines are `frame,id,x,y,w,h,score,-1,-1,-1` with
//! two decimals for the box and four for the score, the layout of the golden files.
//!
//! Rows are written without `core::fmt` (`scaled`, `RowBuf`). A box number with two
//! decimals is `round(x · 100)` from one multiplication: the product is below 2^52, where
//! every half-integer is a double and rounding is monotonic, so it rounds as the exact
//! value does unless its fraction is exactly one half; those, and numbers out of range,
//! take `zmij`'s shortest decimal and then `core::fmt`. The digits go straight into a
//! buffer that always has room for one more row.

use std::fmt;
use std::io::{self, BufRead, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::{Detection, MultiObjectTracker, Track};

/// Why a MOT file could not be read or written.
#[derive(Debug, Error)]
pub enum MotError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
    /// The input could not be read (not a file: standard input, say).
    #[error("reading input: {0}")]
    Read(#[source] io::Error),
    /// A line is malformed.
    #[error("line {line}: {kind}")]
    Parse {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        kind: ParseErrorKind,
    },
}

/// What is wrong with a MOT line.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParseErrorKind {
    /// Fewer than the 7 required comma-separated columns.
    #[error("expected at least {expected} comma-separated columns, found {found}")]
    TooFewColumns {
        /// Columns found.
        found: usize,
        /// Columns required.
        expected: usize,
    },
    /// A field does not parse as a number.
    #[error("field `{field}` is not a number: {value:?}")]
    NotANumber {
        /// Field name.
        field: &'static str,
        /// The text found.
        value: String,
    },
    /// A field is NaN or infinite.
    #[error("field `{field}` is not finite: {value}")]
    NotFinite {
        /// Field name.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A width or height is negative.
    #[error("field `{field}` is negative: {value}")]
    Negative {
        /// Field name (`w` or `h`).
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The frame number is not a positive integer.
    #[error("field `frame` must be a positive integer, got {value}")]
    BadFrame {
        /// The value.
        value: f64,
    },
    /// The id is not an integer.
    #[error("field `id` must be an integer, got {value}")]
    BadId {
        /// The value.
        value: f64,
    },
    /// The line is longer than the cap.
    #[error("longer than the cap of {cap} bytes per line")]
    LineTooLong {
        /// The cap, in bytes.
        cap: usize,
    },
    /// The line is not UTF-8.
    #[error("not valid UTF-8 (at byte {byte} of the line)")]
    NotUtf8 {
        /// 1-based byte of the line where the bad sequence starts.
        byte: usize,
    },
    /// A frame has more detections than the cap.
    #[error("frame {frame} has more than the cap of {cap} detections per frame")]
    TooManyDetections {
        /// The frame.
        frame: u32,
        /// The cap.
        cap: usize,
    },
    /// The class is neither -1 nor a non-negative integer.
    #[error("field `class` must be -1 or a non-negative integer, got {value}")]
    BadClass {
        /// The value.
        value: f64,
    },
}

/// One parsed line: frame, id and detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotLine {
    /// 1-based frame number.
    pub frame: u32,
    /// The id column (`-1` in detection files).
    pub id: i64,
    /// The detection (corners, score, class).
    pub det: Detection,
}

const FIELDS: [&str; 8] = ["frame", "id", "x", "y", "w", "h", "score", "class"];

/// The value of a plain decimal `-?digits[.digits]` whose digits make an integer of at most
/// 2^53 with at most 22 after the point: both parts are exact doubles, so one division
/// rounds correctly (Clinger's fast path) and gives `str::parse`'s bits at a fraction of its
/// cost (the numbers were most of the reading time of a detections file). `None` for any
/// other text, which then takes `str::parse`.
#[inline(always)]
fn plain_decimal(t: &str) -> Option<f64> {
    let b = t.as_bytes();
    let mut i = 0;
    let x = plain_number(b, &mut i)?;
    (i == b.len()).then_some(x)
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The plain decimal at `b[*i..]` (see [`plain_decimal`]), up to the first byte that is
/// not part of it, with `*i` moved past it; `None` when it is not one.
///
/// Where eight bytes can be loaded at the start of the number (inside `b`), its digits are
/// read eight at a time ([`digit_count`], [`digits_value`]): a number of up to seven
/// characters with its point (`1171.50`, `0.9741`) from that one window with the point taken
/// out, a longer one from a second window at the fraction. The number is then the same
/// integer over the same power of ten as [`plain_number_bytewise`] forms, so the same
/// double. Longer parts, and numbers near the end of `b`, take the byte loop.
#[inline(always)]
fn plain_number(b: &[u8], i: &mut usize) -> Option<f64> {
    const POW10_U: [u64; 8] = [1, 10, 100, 1000, 10_000, 100_000, 1_000_000, 10_000_000];
    let neg = b.get(*i) == Some(&b'-');
    let p = *i + usize::from(neg);
    // The integers below are under 2^53, converted through i64 (one instruction).
    let signed = |x: f64| Some(if neg { -x } else { x });
    if let Some(raw) = b.get(p..p + 8).map(window) {
        let n = digit_count(raw);
        if n == 0 {
            return None;
        }
        if n < 8 && (raw >> (8 * n)) as u8 != b'.' {
            *i = p + n;
            return signed(digits_value(raw, n) as i64 as f64);
        }
        if n < 6 {
            // The point taken out: the fraction's bytes moved down one place, a zero byte
            // (not a digit) shifted in at the top.
            let low = raw & ((1 << (8 * n)) - 1);
            let joined = low | ((raw >> (8 * (n + 1))) << (8 * n));
            let all = digit_count(joined);
            if all == n {
                return None; // `1.`: declined, as the byte loop declines it
            }
            if all < 7 {
                // The fraction ended inside the window.
                *i = p + all + 1;
                return signed(digits_value(joined, all) as i64 as f64 / POW10[all - n]);
            }
        }
        if n < 8 {
            let q = p + n;
            if let Some(fraction) = b.get(q + 1..q + 9).map(window) {
                let f = digit_count(fraction);
                if f == 0 {
                    return None;
                }
                if f < 8 {
                    // Both parts below 10^7: the integer is below 10^14 < 2^53.
                    *i = q + 1 + f;
                    let m = digits_value(raw, n) * POW10_U[f] + digits_value(fraction, f);
                    return signed(m as i64 as f64 / POW10[f]);
                }
            }
        }
    }
    plain_number_bytewise(b, i)
}

/// Eight bytes as a little-endian word: the first byte is the lowest.
#[inline(always)]
fn window(chunk: &[u8]) -> u64 {
    let mut bytes = [0u8; 8];
    bytes.copy_from_slice(chunk);
    u64::from_le_bytes(bytes)
}

/// The length (0 to 8) of the run of ASCII digits that the eight bytes of `raw` start with,
/// found eight bytes at a time ("SWAR": the usual bit tricks of fast number parsers).
#[inline(always)]
fn digit_count(raw: u64) -> usize {
    // Digits become 0..=9 and every other byte something else.
    let x = raw ^ 0x3030_3030_3030_3030;
    // The top bit of each byte that is not 0..=9 (a carry out of such a byte can only mark
    // bytes after it, and only the first one counts).
    let non_digit = (x.wrapping_add(0x7676_7676_7676_7676) | x) & 0x8080_8080_8080_8080;
    (non_digit.trailing_zeros() / 8) as usize
}

/// The value of the first `n` (1 to 8) bytes of `raw`, which are ASCII digits: moved to the
/// top bytes (zeros before them), then summed in pairs, fours and eights (simdjson's
/// eight-digit step).
#[inline(always)]
fn digits_value(raw: u64, n: usize) -> u64 {
    let v = (raw ^ 0x3030_3030_3030_3030) << (8 * (8 - n));
    let v = (v & 0x0f0f_0f0f_0f0f_0f0f).wrapping_mul(2561) >> 8;
    let v = (v & 0x00ff_00ff_00ff_00ff).wrapping_mul(6_553_601) >> 16;
    (v & 0x0000_ffff_0000_ffff).wrapping_mul(42_949_672_960_001) >> 32
}

/// [`plain_number`] one byte at a time (the reference for its fast path, and the path for
/// long digit runs and the end of the line).
#[inline(always)]
fn plain_number_bytewise(b: &[u8], i: &mut usize) -> Option<f64> {
    let neg = b.get(*i) == Some(&b'-');
    *i += usize::from(neg);
    let (mut m, mut digits, mut point) = (0u64, 0usize, None);
    while let Some(&c) = b.get(*i) {
        let d = c.wrapping_sub(b'0');
        if d < 10 {
            // Wrapping: past 19 digits the number is declined below anyway.
            m = m.wrapping_mul(10).wrapping_add(u64::from(d));
            digits += 1;
        } else if c == b'.' && point.is_none() && digits > 0 {
            point = Some(*i + 1);
        } else {
            break;
        }
        *i += 1;
    }
    let e = point.map_or(0, |p| *i - p);
    if digits == 0 || digits > 19 || m > 1 << 53 || e > 22 || point == Some(*i) {
        return None;
    }
    let x = m as f64 / POW10[e];
    Some(if neg { -x } else { x })
}

#[inline(always)]
fn number(field: &'static str, text: &str) -> Result<f64, ParseErrorKind> {
    match plain_decimal(text) {
        Some(v) => Ok(v),
        None => number_slow(field, text),
    }
}

/// [`number`] for what the fast path declines (spaces, exponents, long digit strings, errors).
#[cold]
#[inline(never)]
fn number_slow(field: &'static str, text: &str) -> Result<f64, ParseErrorKind> {
    let t = text.trim();
    let v: f64 = t.parse().map_err(|_| ParseErrorKind::NotANumber {
        field,
        value: t.to_string(),
    })?;
    if !v.is_finite() {
        return Err(ParseErrorKind::NotFinite { field, value: v });
    }
    Ok(v)
}

/// The first eight fields of a line made of plain decimals (`-?digits[.digits]`, at most
/// 19 digits, at most 22 after the point, the integer at most 2^53: `plain_decimal`'s
/// numbers), read in one pass over the bytes, the number of fields, and the line's length.
/// The line is `b` up to its first newline (or all of `b`), so that a reader can parse lines
/// where they lie and find each line's end on the way. `None` for any other line, and for
/// one with fewer than seven fields: those take the general path, which gives the same
/// values (`plain_decimal` equals `str::parse` there) and every error.
#[inline]
fn plain_fields(b: &[u8]) -> Option<([f64; 8], usize, usize)> {
    let mut v = [0.0; 8];
    let mut i = 0;
    for (n, slot) in v.iter_mut().enumerate() {
        *slot = plain_number(b, &mut i)?;
        match b.get(i) {
            None | Some(b'\n') => return (n + 1 >= 7).then_some((v, n + 1, i)),
            Some(b',') => i += 1,
            Some(_) => return None,
        }
    }
    // Eight fields read and a comma after the eighth: the rest are only counted (and must
    // be ASCII, so that a line of bytes read here is text).
    let mut fields = 9;
    for (k, &c) in b[i..].iter().enumerate() {
        match c {
            b'\n' => return Some((v, fields, i + k)),
            b',' => fields += 1,
            0x80.. => return None,
            _ => {}
        }
    }
    Some((v, fields, b.len()))
}

fn parse_fields(line: &str) -> Result<Option<MotLine>, ParseErrorKind> {
    match plain_fields(line.as_bytes()) {
        // A newline inside the text ends a plain line early: that text is not one line.
        Some((v, n, len)) if len == line.len() => plain_line(v, n),
        _ => parse_fields_general(line),
    }
}

/// [`parse_fields`] for a line of bytes (without its newline) that is not plain: it must be
/// UTF-8 (the error names the byte) and takes the general path.
fn parse_bytes_general(line: &[u8]) -> Result<Option<MotLine>, ParseErrorKind> {
    let text = std::str::from_utf8(line).map_err(|e| ParseErrorKind::NotUtf8 {
        byte: e.valid_up_to() + 1,
    })?;
    parse_fields_general(text)
}

/// The line of [`plain_fields`]'s numbers.
#[inline]
fn plain_line(v: [f64; 8], n: usize) -> Result<Option<MotLine>, ParseErrorKind> {
    let class = (n >= 8).then_some(v[7]);
    checked(&[v[0], v[1], v[2], v[3], v[4], v[5], v[6]], || Ok(class))
}

/// [`parse_fields`] for any line: split, then each number through [`number`].
fn parse_fields_general(line: &str) -> Result<Option<MotLine>, ParseErrorKind> {
    if line.trim().is_empty() {
        return Ok(None);
    }
    // The pieces `line.split(',')` gives, found with a plain byte loop (the char searcher
    // cost as much as the numbers); a comma is ASCII, so every cut is a char boundary.
    let mut cols = [""; 8];
    let mut n = 0;
    let mut start = 0;
    for (i, &b) in line.as_bytes().iter().enumerate() {
        if b == b',' {
            if n < 8 {
                cols[n] = &line[start..i];
            }
            n += 1;
            start = i + 1;
        }
    }
    if n < 8 {
        cols[n] = &line[start..];
    }
    n += 1;
    if n < 7 {
        return Err(ParseErrorKind::TooFewColumns {
            found: n,
            expected: 7,
        });
    }
    let mut v = [0.0; 7];
    for i in 0..7 {
        v[i] = number(FIELDS[i], cols[i])?;
    }
    checked(&v, || {
        if n >= 8 {
            number("class", cols[7]).map(Some)
        } else {
            Ok(None)
        }
    })
}

/// The checks and the line of the seven leading numbers; `class` reads the class column,
/// only once the others passed (so a bad frame is reported before a bad class).
fn checked(
    v: &[f64; 7],
    class: impl FnOnce() -> Result<Option<f64>, ParseErrorKind>,
) -> Result<Option<MotLine>, ParseErrorKind> {
    // Integer tests by a round trip through the integer type, inside its range (`fract`
    // is a libm call on the baseline x86-64; these are two instructions), written so that
    // NaN fails them.
    let frame = v[0];
    let frame_ok = frame >= 1.0 && frame <= f64::from(u32::MAX) && f64::from(frame as u32) == frame;
    if !frame_ok {
        return Err(ParseErrorKind::BadFrame { value: frame });
    }
    if !(v[1].abs() <= 9.0e15 && v[1] as i64 as f64 == v[1]) {
        return Err(ParseErrorKind::BadId { value: v[1] });
    }
    for (i, field) in [(4, "w"), (5, "h")] {
        if v[i] < 0.0 {
            return Err(ParseErrorKind::Negative { field, value: v[i] });
        }
    }
    // Finite fields can still sum to an infinite corner (1e308 + 1e308).
    for (i, field) in [(2, "x + w"), (3, "y + h")] {
        let corner = v[i] + v[i + 2];
        if !corner.is_finite() {
            return Err(ParseErrorKind::NotFinite {
                field,
                value: corner,
            });
        }
    }
    let class = match class()? {
        None => None,
        Some(-1.0) => None,
        Some(c) if c >= 0.0 && c <= f64::from(u32::MAX) && f64::from(c as u32) == c => {
            Some(c as u32)
        }
        Some(c) => return Err(ParseErrorKind::BadClass { value: c }),
    };
    Ok(Some(MotLine {
        frame: frame as u32,
        id: v[1] as i64,
        det: Detection::from_xywh(v[2], v[3], v[4], v[5], v[6], class),
    }))
}

/// Parses one line (`line_no` is 1-based, for the error). Blank lines give `Ok(None)`.
///
/// # Errors
///
/// [`MotError::Parse`] (with `line_no`) when the line is malformed: too few columns, a field
/// that is not a finite number, a negative size, a bad frame, id or class.
pub fn parse_line(line: &str, line_no: usize) -> Result<Option<MotLine>, MotError> {
    parse_fields(line).map_err(|kind| MotError::Parse {
        line: line_no,
        kind,
    })
}

/// Parses a whole file's text into its lines (blank lines skipped; a UTF-8 byte-order mark
/// at the start is skipped).
///
/// # Errors
///
/// [`MotError::Parse`] naming the first malformed line (see [`parse_line`]).
pub fn parse_lines(text: &str) -> Result<Vec<MotLine>, MotError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if let Some(l) = parse_line(line, i + 1)? {
            out.push(l);
        }
    }
    Ok(out)
}

/// The longest line [`read_det`] accepts: 64 MiB (without the newline).
pub const MAX_LINE_BYTES: usize = 64 << 20;
/// The most detections one frame may have: 4,096 (association costs grow with the square).
pub const MAX_DETECTIONS_PER_FRAME: usize = 4096;

/// Caps on what a detections file may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotLimits {
    /// The longest line, in bytes ([`MAX_LINE_BYTES`]).
    pub max_line_bytes: usize,
    /// The most detections per frame ([`MAX_DETECTIONS_PER_FRAME`]).
    pub max_detections_per_frame: usize,
}

impl Default for MotLimits {
    fn default() -> Self {
        Self {
            max_line_bytes: MAX_LINE_BYTES,
            max_detections_per_frame: MAX_DETECTIONS_PER_FRAME,
        }
    }
}

/// Detections grouped by frame. Only frames with detections are stored, so memory follows
/// the detections, not the frame numbers; the sequence runs from frame 1 to
/// [`num_frames`](Self::num_frames).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MotSequence {
    /// The detections of each frame that has some, in file order.
    frames: std::collections::BTreeMap<u32, Vec<Detection>>,
    /// The last frame (the last with a detection, or more after [`Self::extend_to`]).
    last: u32,
}

impl MotSequence {
    /// Groups parsed lines by frame; frames without lines are empty.
    pub fn from_lines(lines: &[MotLine]) -> Self {
        let mut s = Self::default();
        for l in lines {
            s.push(l.frame, l.det);
        }
        s
    }

    /// Adds a detection to frame `frame` (1-based; 0 is ignored).
    pub fn push(&mut self, frame: u32, det: Detection) {
        if frame == 0 {
            return;
        }
        self.frames.entry(frame).or_default().push(det);
        self.last = self.last.max(frame);
    }

    /// Makes the sequence at least `num_frames` long (e.g. `seqLength` of `seqinfo.ini`, when
    /// the last frames have no detection).
    pub fn extend_to(&mut self, num_frames: u32) {
        self.last = self.last.max(num_frames);
    }

    /// Last frame number (0 for an empty sequence).
    pub fn num_frames(&self) -> u32 {
        self.last
    }

    /// Total number of detections.
    pub fn num_detections(&self) -> usize {
        self.frames.values().map(Vec::len).sum()
    }

    /// Detections of frame `frame` (1-based); empty outside the sequence.
    pub fn frame(&self, frame: u32) -> &[Detection] {
        self.frames.get(&frame).map(Vec::as_slice).unwrap_or(&[])
    }

    /// `(frame, detections)` for every frame from 1 to the last, empty frames included
    /// (generated lazily: use [`frames_with_detections`](Self::frames_with_detections) and
    /// [`MultiObjectTracker::skip_empty`] for long gaps, as [`run_sequence`] does).
    pub fn iter(&self) -> impl Iterator<Item = (u32, &[Detection])> + '_ {
        (1..=self.last).map(|f| (f, self.frame(f)))
    }

    /// `(frame, detections)` for the frames that have detections, in order.
    pub fn frames_with_detections(&self) -> impl Iterator<Item = (u32, &[Detection])> + '_ {
        self.frames
            .iter()
            .filter(|(_, d)| !d.is_empty())
            .map(|(&f, d)| (f, d.as_slice()))
    }
}

/// Parses `det.txt` text into a sequence (with the default [`MotLimits`]'s detections per
/// frame).
///
/// # Errors
///
/// [`MotError::Parse`] naming the first malformed line (see [`parse_line`]), or the line
/// that gives its frame more detections than the cap ([`ParseErrorKind::TooManyDetections`]).
pub fn parse_det(text: &str) -> Result<MotSequence, MotError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut s = SequenceBuilder::new(MotLimits::default().max_detections_per_frame);
    for (i, line) in text.lines().enumerate() {
        let l = parse_line(line, i + 1)?;
        s.add(l, i + 1)?;
    }
    Ok(s.finish())
}

/// Builds a [`MotSequence`] line by line. The detections of the frame being read are held
/// apart and go into the map when another frame starts, so that the usual file, sorted by
/// frame, costs one map lookup per frame rather than per line.
struct SequenceBuilder {
    seq: MotSequence,
    /// The frame of `held` (0 before the first line).
    frame: u32,
    held: Vec<Detection>,
    /// Detections `frame` had in the map before `held` (a file not sorted by frame).
    before: usize,
    cap: usize,
}

impl SequenceBuilder {
    fn new(cap: usize) -> Self {
        Self {
            seq: MotSequence::default(),
            frame: 0,
            held: Vec::new(),
            before: 0,
            cap,
        }
    }

    /// Adds the detection of line `line_no` (if it has one), refusing one beyond the cap.
    #[inline]
    fn add(&mut self, line: Option<MotLine>, line_no: usize) -> Result<(), MotError> {
        let Some(l) = line else { return Ok(()) };
        if l.frame != self.frame {
            self.flush();
            self.frame = l.frame;
            self.before = self.seq.frames.get(&l.frame).map_or(0, Vec::len);
        }
        if self.before + self.held.len() >= self.cap {
            return Err(MotError::Parse {
                line: line_no,
                kind: ParseErrorKind::TooManyDetections {
                    frame: l.frame,
                    cap: self.cap,
                },
            });
        }
        self.held.push(l.det);
        Ok(())
    }

    fn flush(&mut self) {
        if self.held.is_empty() {
            return;
        }
        let n = self.held.len();
        let held = std::mem::replace(&mut self.held, Vec::with_capacity(n));
        match self.seq.frames.entry(self.frame) {
            // The usual case, a new frame: its vector moves in, uncopied.
            std::collections::btree_map::Entry::Vacant(e) => {
                e.insert(held);
            }
            std::collections::btree_map::Entry::Occupied(mut e) => e.get_mut().extend(held),
        }
        self.seq.last = self.seq.last.max(self.frame);
    }

    fn finish(mut self) -> MotSequence {
        self.flush();
        self.seq
    }
}

/// Reads `det.txt` lines from `input`, one line at a time: no line longer than
/// `limits.max_line_bytes` is held, and no frame gets more than
/// `limits.max_detections_per_frame` detections (both errors name the line). A UTF-8
/// byte-order mark at the start is skipped; a line that is not UTF-8 is an error naming it.
///
/// Lines that lie whole in the reader's buffer are parsed there; only a line cut by the
/// buffer's end is copied (up to the cap) before it is parsed.
///
/// # Errors
///
/// [`MotError::Read`] when `input` fails; [`MotError::Parse`] naming the line that is
/// malformed (see [`parse_line`]), longer than the cap ([`ParseErrorKind::LineTooLong`]), not UTF-8
/// ([`ParseErrorKind::NotUtf8`]) or over its frame's cap of detections
/// ([`ParseErrorKind::TooManyDetections`]).
pub fn read_det<R: BufRead>(mut input: R, limits: &MotLimits) -> Result<MotSequence, MotError> {
    let cap = limits.max_line_bytes;
    let mut s = SequenceBuilder::new(limits.max_detections_per_frame);
    let mut buf = Vec::new();
    let mut line_no = 0;
    loop {
        let avail = match input.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(MotError::Read(e)),
        };
        if avail.is_empty() {
            return Ok(s.finish());
        }
        // The whole lines of the buffer, each parsed where it lies (a plain line's end is
        // found by parsing it); the cut line after them is left for the next round.
        if let Some(last) = memchr::memrchr(b'\n', avail) {
            let whole = &avail[..=last];
            let mut pos = 0;
            while pos < whole.len() {
                line_no += 1;
                pos += read_line(&mut s, &whole[pos..], line_no, cap)? + 1;
            }
            let n = whole.len();
            input.consume(n);
            continue;
        }
        // No newline in the buffer: the line goes on past it (or ends the input).
        buf.clear();
        let end = read_capped(&mut input, &mut buf, cap).map_err(MotError::Read)?;
        line_no += 1;
        match end {
            Capped::Eof => return Ok(s.finish()),
            Capped::TooLong => {
                return Err(MotError::Parse {
                    line: line_no,
                    kind: ParseErrorKind::LineTooLong { cap },
                })
            }
            Capped::Line => {
                read_line(&mut s, &buf, line_no, cap)?;
            }
        }
    }
}

/// Reads the line at the start of `b` (up to its first newline, or all of `b`) into `s`;
/// returns the line's length without the newline. A line longer than `cap` is refused
/// whatever it holds; line 1 may start with a UTF-8 byte-order mark.
#[inline]
fn read_line(
    s: &mut SequenceBuilder,
    b: &[u8],
    line_no: usize,
    cap: usize,
) -> Result<usize, MotError> {
    let err = |kind| MotError::Parse {
        line: line_no,
        kind,
    };
    let bom = if line_no == 1 && b.starts_with(b"\xEF\xBB\xBF") {
        3
    } else {
        0
    };
    let (len, line) = match plain_fields(&b[bom..]) {
        Some((v, n, len)) => (bom + len, plain_line(v, n)),
        None => {
            let len = memchr::memchr(b'\n', b).unwrap_or(b.len());
            if len > cap {
                return Err(err(ParseErrorKind::LineTooLong { cap }));
            }
            (len, parse_bytes_general(&b[bom..len]))
        }
    };
    if len > cap {
        return Err(err(ParseErrorKind::LineTooLong { cap }));
    }
    s.add(line.map_err(err)?, line_no)?;
    Ok(len)
}

#[derive(Debug, PartialEq, Eq)]
enum Capped {
    Eof,
    Line,
    TooLong,
}

/// Appends one line of `input` (its newline too) to `buf`, reading at most `cap` bytes of it
/// besides the newline.
fn read_capped<R: BufRead>(input: &mut R, buf: &mut Vec<u8>, cap: usize) -> io::Result<Capped> {
    loop {
        let avail = match input.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok(if buf.is_empty() {
                Capped::Eof
            } else {
                Capped::Line
            });
        }
        let (take, done) = match memchr::memchr(b'\n', avail) {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        let content = if done { take - 1 } else { take };
        if buf.len() + content > cap {
            return Ok(Capped::TooLong);
        }
        buf.extend_from_slice(&avail[..take]);
        input.consume(take);
        if done {
            return Ok(Capped::Line);
        }
    }
}

/// Reads and parses a `det.txt` file (streaming, with the default [`MotLimits`]).
///
/// # Errors
///
/// [`MotError::Io`] naming `path` when it cannot be opened or read; otherwise as
/// [`read_det`].
pub fn read_det_file(path: impl AsRef<Path>) -> Result<MotSequence, MotError> {
    let path = path.as_ref();
    let io_err = |source| MotError::Io {
        path: path.to_path_buf(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io_err)?;
    read_det(
        io::BufReader::with_capacity(1 << 16, f),
        &MotLimits::default(),
    )
    .map_err(|e| match e {
        MotError::Read(source) => io_err(source),
        other => other,
    })
}

/// One output row `frame,id,x,y,w,h,score,-1,-1,-1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotRow {
    /// 1-based frame.
    pub frame: u32,
    /// 1-based track id.
    pub id: u64,
    /// Top-left x.
    pub x: f64,
    /// Top-left y.
    pub y: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
    /// Score.
    pub score: f64,
}

impl MotRow {
    /// The row of `track` in frame `frame`.
    pub fn from_track(frame: u32, t: &Track) -> Self {
        let [x1, y1, x2, y2] = t.bbox;
        Self {
            frame,
            id: t.id,
            x: x1,
            y: y1,
            w: x2 - x1,
            h: y2 - y1,
            score: t.score,
        }
    }

    /// Reads a track row from a parsed line (the inverse of the `Display` format, for
    /// comparing result files).
    pub fn from_line(l: &MotLine) -> Self {
        let [x1, y1, x2, y2] = l.det.bbox;
        Self {
            frame: l.frame,
            id: l.id.max(0) as u64,
            x: x1,
            y: y1,
            w: x2 - x1,
            h: y2 - y1,
            score: l.det.score,
        }
    }
}

impl fmt::Display for MotRow {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{},{},{:.2},{:.2},{:.2},{:.2},{:.4},-1,-1,-1",
            self.frame, self.id, self.x, self.y, self.w, self.h, self.score
        )
    }
}

/// Runs `tracker` over every frame of `seq` from 1 to the last, collecting the output rows in
/// the tracker's order. The gaps between frames with detections go through
/// [`MultiObjectTracker::skip_empty`], which ages the tracks as empty frames do (and outputs
/// nothing, as empty frames do), so time follows the detections, not the frame numbers.
pub fn run_sequence<T: MultiObjectTracker + ?Sized>(
    tracker: &mut T,
    seq: &MotSequence,
) -> Vec<MotRow> {
    let mut rows = Vec::new();
    let mut out = Vec::new();
    let mut done = 0u32; // frames fed so far
    for (frame, dets) in seq.frames_with_detections() {
        tracker.skip_empty(u64::from(frame - done - 1));
        tracker.update_into(dets, &mut out);
        rows.extend(out.iter().map(|t| MotRow::from_track(frame, t)));
        done = frame;
    }
    tracker.skip_empty(u64::from(seq.num_frames() - done));
    rows
}

/// Writes rows, one per line.
///
/// # Errors
///
/// The first [`io::Error`] of `w`.
pub fn write_rows<W: Write>(mut w: W, rows: &[MotRow]) -> io::Result<()> {
    // The bytes of `writeln!(w, "{r}")` for each row, built without the formatting
    // machinery (a sixth of `grasp track`'s instructions went to it) straight into a buffer
    // that always has room for one more row, and written in 64 KiB pieces.
    const FLUSH: usize = 1 << 16;
    let mut out = RowBuf {
        buf: vec![0; FLUSH + ROW_ROOM],
        pos: 0,
        scratch: Vec::new(),
    };
    for r in rows {
        out.row(r);
        if out.pos >= FLUSH {
            w.write_all(&out.buf[..out.pos])?;
            out.pos = 0;
        }
    }
    w.write_all(&out.buf[..out.pos])
}

/// The room a row needs when every number takes [`scaled`]'s path: a frame of 10 digits, an
/// id of 20, four box numbers below 1e9 with 2 decimals (12 bytes each), a score below 1e9
/// with 4 (14), and 16 bytes of commas, `-1` columns and the newline, 110 bytes; and each
/// number is copied in as 32 bytes, the last from at most byte 85, so up to byte 117.
const ROW_ROOM: usize = 128;

/// The output buffer of [`write_rows`]: `buf[..pos]` is written, and at least
/// [`ROW_ROOM`] bytes follow `pos` whenever a row starts.
struct RowBuf {
    buf: Vec<u8>,
    pos: usize,
    /// A number [`scaled`] declines, formatted by [`push_fixed`].
    scratch: Vec<u8>,
}

impl RowBuf {
    /// The line of `r` as its `Display` writes it, and a newline.
    fn row(&mut self, r: &MotRow) {
        self.uint(u64::from(r.frame));
        self.bytes(b",");
        self.uint(r.id);
        for x in [r.x, r.y, r.w, r.h] {
            self.bytes(b",");
            self.fixed::<2>(x);
        }
        self.bytes(b",");
        self.fixed::<4>(r.score);
        self.bytes(b",-1,-1,-1\n");
    }

    fn bytes(&mut self, s: &[u8]) {
        self.buf[self.pos..self.pos + s.len()].copy_from_slice(s);
        self.pos += s.len();
    }

    fn uint(&mut self, v: u64) {
        self.scaled::<0>(v);
    }

    /// [`scaled_text`] copied in as one fixed 32-byte move (the row's room covers the bytes
    /// past the text), `pos` moved past the text only.
    fn scaled<const DEC: usize>(&mut self, r: u64) {
        let (t, start) = scaled_text(r, DEC);
        self.buf[self.pos..self.pos + 32].copy_from_slice(&t[start..start + 32]);
        self.pos += 32 - start;
    }

    fn fixed<const DEC: usize>(&mut self, x: f64) {
        if let Some(r) = scaled(x, DEC) {
            self.scaled::<DEC>(r);
        } else {
            self.scratch.clear();
            push_fixed(&mut self.scratch, x, DEC);
            // Room for this number and for the rest of the row.
            let need = self.pos + self.scratch.len() + ROW_ROOM;
            if need > self.buf.len() {
                self.buf.resize(need, 0);
            }
            let n = self.scratch.len();
            self.buf[self.pos..self.pos + n].copy_from_slice(&self.scratch);
            self.pos += n;
        }
    }
}

/// The text of the integer `r` as a decimal with `dec` (at most 19) digits after the point
/// (`1234, 2` is `12.34`, `5, 2` is `0.05`), written two digits at a time from the end:
/// `t[start..32]` of the returned `(t, start)` (at most 21 bytes). The 32 bytes after it are
/// there so that a caller can copy a fixed 32 bytes from `start`.
#[inline(always)]
fn scaled_text(r: u64, dec: usize) -> ([u8; 64], usize) {
    const PAIRS: [u8; 200] = {
        let mut t = [0u8; 200];
        let mut i = 0;
        while i < 100 {
            t[2 * i] = b'0' + (i / 10) as u8;
            t[2 * i + 1] = b'0' + (i % 10) as u8;
            i += 1;
        }
        t
    };
    let mut t = [0u8; 64];
    let mut i = 32;
    let mut v = r;
    let pair = |t: &mut [u8; 64], i: &mut usize, k: u64| {
        *i -= 2;
        let k = k as usize * 2;
        t[*i..*i + 2].copy_from_slice(&PAIRS[k..k + 2]);
    };
    let mut left = dec;
    while left >= 2 {
        pair(&mut t, &mut i, v % 100);
        v /= 100;
        left -= 2;
    }
    if left == 1 {
        i -= 1;
        t[i] = b'0' + (v % 10) as u8;
        v /= 10;
    }
    if dec > 0 {
        i -= 1;
        t[i] = b'.';
    }
    // The integer part: at least one digit.
    while v >= 100 {
        pair(&mut t, &mut i, v % 100);
        v /= 100;
    }
    if v >= 10 {
        pair(&mut t, &mut i, v);
    } else {
        i -= 1;
        t[i] = b'0' + v as u8;
    }
    (t, i)
}

/// `x` with `dec` decimals as the integer `round(x · 10^dec)`, when one multiplication
/// decides it; `None` otherwise (see [`push_fixed`]).
///
/// For `+0 <= x < 1e9` and `dec <= 4` the product `y` is below 2^52, so every `k + 1/2`
/// near it is a double, and rounding to nearest is monotonic: the exact `x · 10^dec` and
/// `y` lie on the same side of each such boundary, or `y` lands on it. So unless `y`'s
/// fraction is exactly one half, the exact value rounds to the same integer as `y`. A
/// fraction of one half (an exact tie, or a value just beside one), and every other `x`,
/// is declined.
#[inline]
fn scaled(x: f64, dec: usize) -> Option<u64> {
    const SCALE: [f64; 5] = [1.0, 1e1, 1e2, 1e3, 1e4];
    // Positive doubles order as their bits: this is `0 <= x < 1e9` without -0 and NaN.
    if dec < SCALE.len() && x.to_bits() < 1e9f64.to_bits() {
        // Below 1e13 < 2^52, so the fraction below is exact; through i64 because the
        // conversions of a signed integer are single instructions.
        let y = x * SCALE[dec];
        let n = y as i64;
        let frac = y - n as f64;
        if frac != 0.5 {
            return Some((n + i64::from(frac > 0.5)) as u64);
        }
    }
    None
}

/// Appends `x` with `dec` decimals, byte for byte as `format!("{x:.dec$}")` does.
///
/// First path: [`scaled`]'s integer, written with the point put in.
///
/// Second path, for 0 <= x < 1e9: round the shortest decimal that reads back as `x`. Below
/// 1e9 an ulp is far smaller than a unit of the last kept decimal, so no rounding boundary
/// (a decimal ending in 5 one place further) lies between `x` and its shortest decimal
/// unless it is that decimal itself: that tie, negative numbers, exponents and the rest go
/// to the standard formatting, which rounds the exact binary value.
fn push_fixed(out: &mut Vec<u8>, x: f64, dec: usize) {
    if let Some(r) = scaled(x, dec) {
        push_scaled(out, r, dec);
        return;
    }
    if (0.0..1e9).contains(&x) {
        let mut b = zmij::Buffer::new();
        let s = b.format_finite(x).as_bytes();
        if !s.contains(&b'e') {
            let (int, frac) = match s.iter().position(|&c| c == b'.') {
                Some(i) => (&s[..i], &s[i + 1..]),
                None => (s, &b""[..]),
            };
            if !(frac.len() == dec + 1 && frac[dec] == b'5') {
                let start = out.len();
                out.extend_from_slice(int);
                out.push(b'.');
                let keep = frac.len().min(dec);
                out.extend_from_slice(&frac[..keep]);
                out.resize(out.len() + dec - keep, b'0');
                if frac.len() > dec && frac[dec] >= b'5' {
                    // round up, carrying through nines into the integer part
                    let mut i = out.len();
                    loop {
                        if i == start {
                            out.insert(start, b'1');
                            break;
                        }
                        i -= 1;
                        match out[i] {
                            b'.' => {}
                            b'9' => out[i] = b'0',
                            _ => {
                                out[i] += 1;
                                break;
                            }
                        }
                    }
                }
                return;
            }
        }
    }
    // Writing to a Vec cannot fail.
    let _ = write!(out, "{x:.dec$}");
}

/// Appends the integer `r` as a decimal with `dec` digits after the point (see
/// [`scaled_text`]).
fn push_scaled(out: &mut Vec<u8>, r: u64, dec: usize) {
    let (t, start) = scaled_text(r, dec);
    out.extend_from_slice(&t[start..32]);
}

/// Parses a tracks file's text (`frame,id,x,y,w,h,score,...`) into rows.
///
/// # Errors
///
/// [`MotError::Parse`] naming the first malformed line (see [`parse_line`]).
pub fn parse_tracks(text: &str) -> Result<Vec<MotRow>, MotError> {
    Ok(parse_lines(text)?.iter().map(MotRow::from_line).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reproducible random numbers below `n` (xorshift), for the tests' generated inputs.
    fn below(mut seed: u64) -> impl FnMut(u64) -> u64 {
        move |n| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        }
    }

    /// The one-pass reader of plain lines gives what the general path gives, value for
    /// value and error for error, on lines of the bench's shape and on lines that break it
    /// in every way the general path handles.
    #[test]
    fn plain_lines_read_as_the_general_path_reads_them() {
        let mut rnd = below(0x1234_5678_9abc_def1u64);
        let pieces = [
            "1",
            "-1",
            "0",
            "-0",
            "7",
            "12.5",
            "1843.27",
            "0.9512",
            "-12.50",
            "40.00",
            "1.",
            ".5",
            " 3",
            "4 ",
            "1e3",
            "+2",
            "inf",
            "nan",
            "",
            "x",
            "-",
            "4294967296",
            "9007199254740993",
            "12345678901234567890",
            "0.00000000000000000000001",
            "3.5\r",
            "1,5",
            // 2^64 + 5: wraps to 5 in a u64, so only the digit count keeps it out.
            "18446744073709551621",
        ];
        let mut lines: Vec<String> = vec![
            "1,-1,10.5,20.25,30,40,0.9,-1,-1,-1".into(),
            "2,-1,10,20,30,40,0.9".into(),
            "2,-1,10,20,30,40".into(),
            "3,-1,10,20,30,40,0.9,5".into(),
            "3,-1,10,20,30,40,0.9,5,anything, at all".into(),
            "0,-1,1,1,1,1,1".into(),
            "1,2.5,1,1,1,1,1".into(),
            "1,-1,1,1,-1,1,1".into(),
            "1,-1,1,1,1,1,1,2.5".into(),
            "1,-1,1,1,1,1,1,-2".into(),
            "".into(),
            "   ".into(),
        ];
        for _ in 0..20_000 {
            let fields = 5 + rnd(7) as usize;
            let line: Vec<String> = (0..fields)
                .map(|k| {
                    if rnd(4) == 0 {
                        pieces[rnd(pieces.len() as u64) as usize].to_string()
                    } else if k == 0 {
                        format!("{}", 1 + rnd(500))
                    } else {
                        format!("{}.{:02}", rnd(2000), rnd(100))
                    }
                })
                .collect();
            lines.push(line.join(","));
        }
        let mut fast = 0;
        for l in &lines {
            fast += usize::from(plain_fields(l.as_bytes()).is_some());
            if let Some((_, _, len)) = plain_fields(l.as_bytes()) {
                assert_eq!(len, l.len(), "{l:?}");
            }
            // Compared as text: an error may carry a NaN, which is not equal to itself.
            let (a, b) = (parse_fields(l), parse_fields_general(l));
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "{l:?}");
        }
        assert!(fast > 2_000, "only {fast} lines took the one-pass reader");
    }

    /// The eight-bytes-at-a-time reader stops where the byte loop stops and gives its bits,
    /// for numbers followed by every kind of byte (so that the loads see digits, points,
    /// signs, separators and newlines after the number), and declines what it declines.
    #[test]
    fn digit_runs_read_as_the_byte_loop_reads() {
        let mut rnd = below(0x9e37_79b9_7f4a_7c15u64);
        let alphabet = b"0123456789012345678901234567890123456789.-,\n\r e+/:x\xff";
        let mut swar = 0;
        for _ in 0..300_000 {
            let len = rnd(26) as usize;
            let b: Vec<u8> = (0..len)
                .map(|k| match rnd(6) {
                    // mostly numbers of the usual shapes, with noise between
                    0 if k > 0 => b'.',
                    0..=3 => b'0' + rnd(10) as u8,
                    _ => alphabet[rnd(alphabet.len() as u64) as usize],
                })
                .collect();
            let start = rnd(3).min(len as u64) as usize;
            let (mut i, mut j) = (start, start);
            let (a, want) = (plain_number(&b, &mut i), plain_number_bytewise(&b, &mut j));
            assert_eq!(
                a.map(f64::to_bits),
                want.map(f64::to_bits),
                "{:?}",
                String::from_utf8_lossy(&b)
            );
            if want.is_some() {
                assert_eq!(i, j, "{:?}", String::from_utf8_lossy(&b));
            }
            swar += usize::from(b.len() >= start + 9 && want.is_some());
        }
        assert!(
            swar > 20_000,
            "only {swar} numbers could be read eight bytes at a time"
        );
        // Runs of every length 0..=9 in the integer part and in the fraction.
        for n in 0..10 {
            for f in 0..10 {
                let text = format!("{}.{},-1,-1,-1,-1", "7".repeat(n), "3".repeat(f));
                let (mut i, mut j) = (0, 0);
                let (a, want) = (
                    plain_number(text.as_bytes(), &mut i),
                    plain_number_bytewise(text.as_bytes(), &mut j),
                );
                assert_eq!(a.map(f64::to_bits), want.map(f64::to_bits), "{text}");
                assert!(want.is_none() || i == j, "{text}");
            }
        }
    }

    /// Where the fast path answers, it answers `str::parse`'s value, bit for bit; and it
    /// declines what is not a plain decimal, so that `str::parse` keeps deciding those.
    #[test]
    fn plain_decimal_is_parse() {
        let mut texts: Vec<String> = [
            "0",
            "-0",
            "-0.0",
            "0.1",
            "0.3",
            "9007199254740992",
            "9007199254740993",
            "123.456",
            "0.0000000000000000000001",
            "0.00000000000000000000001",
            "-17.25",
            "184.4",
            "1e5",
            "1.",
            ".5",
            "-",
            "",
            "+1",
            " 1",
            "1 ",
            "1.2.3",
            "inf",
            "nan",
            "0x10",
            "1_0",
            "١",
            "18446744073709551616",
            "12345678901234567890.5",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        // The bench's boxes and scores, and a spread of decimals.
        for i in 0..30_000u32 {
            texts.push(format!("{}.{:02}", (i * 7919) % 1900, i % 100));
            texts.push(format!("{:.4}", f64::from(i) / 30_001.0));
            texts.push(format!("-{}", f64::from(i) * 0.37 + 0.013));
        }
        let mut fast = 0;
        for t in &texts {
            match (plain_decimal(t), t.parse::<f64>()) {
                (Some(x), Ok(want)) => {
                    assert_eq!(x.to_bits(), want.to_bits(), "{t}");
                    fast += 1;
                }
                (Some(x), Err(_)) => panic!("{t:?}: fast path gave {x}, str::parse refuses it"),
                (None, _) => {}
            }
        }
        for declined in [
            "1.",
            ".5",
            "+1",
            " 1",
            "1e5",
            "inf",
            "1.2.3",
            "0.00000000000000000000001",
        ] {
            assert_eq!(plain_decimal(declined), None, "{declined}");
        }
        assert!(
            fast > 60_000,
            "the fast path answered only {fast} of {}",
            texts.len()
        );
        // Every number of the shape detection files are written in takes the fast path.
        for t in ["1843.27", "0.9512", "-12.50", "40.00", "7"] {
            assert!(plain_decimal(t).is_some(), "{t}");
        }
    }

    #[test]
    fn rows_are_written_as_display_writes_them() {
        // Values of every kind the fast path sees or hands over: random boxes and scores,
        // decimals one place past the kept ones (ties) and their neighbours, carries,
        // negatives, tiny, huge and non-finite values.
        let mut vals = vec![
            0.0,
            -0.0,
            0.005,
            0.125,
            0.375,
            1.005,
            2.675,
            9.995,
            9.9951,
            99.995,
            999.999,
            0.00005,
            0.99995,
            0.99994,
            1e-7,
            5e-5,
            1e9,
            1.5e9,
            1e300,
            -1.005,
            -3.2,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            123456789.125,
        ];
        let mut state = 9u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20000 {
            let scale = [1.0, 10.0, 1000.0, 1e5, 1e8][(next() * 5.0) as usize];
            vals.push(next() * scale);
            let k = (next() * 1e6).floor();
            for t in [
                k / 1000.0 + 0.0005,
                k / 100.0 + 0.005,
                k / 100000.0 + 0.000005,
            ] {
                // the doubles just above and below (t is positive)
                vals.extend([
                    t,
                    f64::from_bits(t.to_bits() + 1),
                    f64::from_bits(t.to_bits() - 1),
                ]);
            }
        }
        let mut out = Vec::new();
        for &v in &vals {
            for dec in [2, 4] {
                out.clear();
                push_fixed(&mut out, v, dec);
                assert_eq!(String::from_utf8_lossy(&out), format!("{v:.dec$}"), "{v:e}");
            }
        }
        let rows: Vec<MotRow> = vals
            .chunks(5)
            .enumerate()
            .filter(|(_, c)| c.len() == 5)
            .map(|(i, c)| MotRow {
                frame: i as u32 + 1,
                id: (i as u64) * 7919,
                x: c[0],
                y: c[1],
                w: c[2],
                h: c[3],
                score: c[4],
            })
            .collect();
        let mut fast = Vec::new();
        write_rows(&mut fast, &rows).unwrap();
        let slow: String = rows.iter().map(|r| format!("{r}\n")).collect();
        assert_eq!(String::from_utf8(fast).unwrap(), slow);
    }

    fn err(line: &str) -> ParseErrorKind {
        match parse_line(line, 7) {
            Err(MotError::Parse { line: 7, kind }) => kind,
            other => panic!("expected a parse error on line 7, got {other:?}"),
        }
    }

    #[test]
    fn parses_det_line() {
        let l = parse_line("3,-1,10.5,20,30,40,0.9,-1,-1,-1", 1)
            .unwrap()
            .unwrap();
        assert_eq!(l.frame, 3);
        assert_eq!(l.id, -1);
        assert_eq!(l.det.bbox, [10.5, 20.0, 40.5, 60.0]);
        assert_eq!(l.det.score, 0.9);
        assert_eq!(l.det.class, None);
        let l = parse_line("1,-1,0,0,1,1,0.5,4", 1).unwrap().unwrap();
        assert_eq!(l.det.class, Some(4));
        let l = parse_line("1,-1,0,0,1,1,0.5", 1).unwrap().unwrap();
        assert_eq!(l.det.class, None);
        assert!(parse_line("  ", 1).unwrap().is_none());
    }

    #[test]
    fn typed_errors_name_line_and_field() {
        assert_eq!(
            err("1,-1,0,0,1"),
            ParseErrorKind::TooFewColumns {
                found: 5,
                expected: 7
            }
        );
        assert_eq!(
            err("1,-1,abc,0,1,1,0.5"),
            ParseErrorKind::NotANumber {
                field: "x",
                value: "abc".into()
            }
        );
        assert!(matches!(
            err("1,-1,0,0,1,1,NaN"),
            ParseErrorKind::NotFinite { field: "score", .. }
        ));
        assert_eq!(
            err("1,-1,0,0,-3,1,0.5"),
            ParseErrorKind::Negative {
                field: "w",
                value: -3.0
            }
        );
        assert!(matches!(
            err("0,-1,0,0,1,1,0.5"),
            ParseErrorKind::BadFrame { .. }
        ));
        assert!(matches!(
            err("1.5,-1,0,0,1,1,0.5"),
            ParseErrorKind::BadFrame { .. }
        ));
        assert!(matches!(
            err("1,-1,0,0,1,1,0.5,2.5"),
            ParseErrorKind::BadClass { .. }
        ));
        let msg = parse_line("1,-1,0,0,1,-2,0.5", 12).unwrap_err().to_string();
        assert_eq!(msg, "line 12: field `h` is negative: -2");
    }

    #[test]
    fn groups_by_frame_with_gaps() {
        let seq = parse_det("1,-1,0,0,1,1,0.9\n\n3,-1,0,0,1,1,0.8\n3,-1,5,5,1,1,0.7\n").unwrap();
        assert_eq!(seq.num_frames(), 3);
        assert_eq!(seq.frame(1).len(), 1);
        assert_eq!(seq.frame(2).len(), 0);
        assert_eq!(seq.frame(3).len(), 2);
        assert_eq!(seq.frame(4).len(), 0);
        assert_eq!(seq.iter().count(), 3);
        assert_eq!(seq.num_detections(), 3);
        let e = parse_det("1,-1,0,0,1,1,0.9\n2,-1,x,0,1,1,0.9\n").unwrap_err();
        assert!(matches!(e, MotError::Parse { line: 2, .. }));
    }

    #[test]
    fn row_format_round_trip() {
        let t = Track {
            id: 18,
            bbox: [791.55, 648.2, 791.55 + 41.13, 648.2 + 85.18],
            score: 0.636,
            class: None,
            det_index: Some(0),
        };
        let r = MotRow::from_track(1, &t);
        assert_eq!(
            r.to_string(),
            "1,18,791.55,648.20,41.13,85.18,0.6360,-1,-1,-1"
        );
        let back = parse_tracks(&r.to_string()).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].id, 18);
        assert!((back[0].w - 41.13).abs() < 1e-9);
    }

    // Hostile-input regressions (each failed before its fix).

    const LINE: &str = ",-1,10,10,20,20,0.9\n";

    #[test]
    fn a_huge_frame_number_costs_memory_by_detections() {
        let seq = parse_det(&format!("1{LINE}4000000000{LINE}")).unwrap();
        assert_eq!(seq.num_frames(), 4_000_000_000);
        assert_eq!(seq.num_detections(), 2);
        assert_eq!(seq.frame(4_000_000_000).len(), 1);
        assert_eq!(seq.frame(2).len(), 0);
        let mut t = crate::OcSort::new(crate::OcSortConfig::default()).unwrap();
        let rows = run_sequence(&mut t, &seq);
        // Frame 1 is in the warm-up; the new track of the last frame has no hit yet.
        assert_eq!(rows.len(), 1);
        assert_eq!(t.frame_count(), 4_000_000_000);
    }

    /// Feeds every frame from 1 to the last, empty ones included: what the reference does.
    fn dense<T: MultiObjectTracker>(t: &mut T, seq: &MotSequence) -> Vec<MotRow> {
        let mut rows = Vec::new();
        let mut out = Vec::new();
        for f in 1..=seq.num_frames() {
            t.update_into(seq.frame(f), &mut out);
            rows.extend(out.iter().map(|tr| MotRow::from_track(f, tr)));
        }
        rows
    }

    #[test]
    fn gaps_age_tracks_as_dense_empty_frames() {
        // Two objects, then gaps shorter and longer than max_age (30) and min_hits (3).
        let mut text = String::new();
        let mut frame = 1;
        for gap in [0, 1, 2, 5, 29, 30, 31, 45, 0, 0, 3, 100] {
            frame += gap;
            for k in 0..4 {
                let f = frame + k;
                let x = f as f64 * 0.5;
                text += &format!(
                    "{f},-1,{x},10,20,20,0.9,1\n{f},-1,{},200,30,30,0.4,2\n",
                    300.0 - x
                );
            }
            frame += 4;
        }
        let mut seq = parse_det(&text).unwrap();
        seq.extend_to(seq.num_frames() + 50);
        for use_byte in [false, true] {
            let cfg = crate::OcSortConfig {
                use_byte,
                det_thresh: 0.3,
                ..Default::default()
            };
            let want = dense(&mut crate::OcSort::new(cfg.clone()).unwrap(), &seq);
            let got = run_sequence(&mut crate::OcSort::new(cfg.clone()).unwrap(), &seq);
            assert!(want.len() > 50);
            assert_eq!(got, want);
            let want = dense(
                &mut crate::ClassAwareOcSort::new(cfg.clone()).unwrap(),
                &seq,
            );
            let got = run_sequence(&mut crate::ClassAwareOcSort::new(cfg).unwrap(), &seq);
            assert_eq!(got, want);
        }
    }

    #[test]
    fn a_utf8_byte_order_mark_is_skipped() {
        let seq = parse_det(&format!("\u{feff}1{LINE}2{LINE}")).unwrap();
        assert_eq!(seq.num_detections(), 2);
    }

    #[test]
    fn detections_per_frame_are_capped() {
        let text: String = (0..4097).map(|_| format!("3{LINE}")).collect();
        let e = parse_det(&text).unwrap_err().to_string();
        assert!(e.starts_with("line 4097: frame 3"), "{e}");
        assert!(e.contains("cap of 4096"), "{e}");
        let text: String = (0..4096).map(|_| format!("3{LINE}")).collect();
        assert_eq!(parse_det(&text).unwrap().num_detections(), 4096);
    }

    #[test]
    fn non_utf8_names_the_line() {
        let dir = std::env::temp_dir().join(format!("grasp-mot-utf8-{}", std::process::id()));
        std::fs::write(&dir, b"1,-1,10,10,20,20,0.9\n2,-1,1\xff,10,20,20,0.9\n").unwrap();
        let e = read_det_file(&dir).unwrap_err().to_string();
        let _ = std::fs::remove_file(&dir);
        assert!(e.contains("line 2"), "{e}");
        assert!(e.contains("UTF-8"), "{e}");
    }

    #[test]
    fn read_det_caps_the_line_without_reading_it_all() {
        use std::io::Read as _;
        assert_eq!(MAX_LINE_BYTES, 64 << 20);
        assert_eq!(MAX_DETECTIONS_PER_FRAME, 4096);
        let limits = MotLimits {
            max_line_bytes: 100,
            ..MotLimits::default()
        };
        let endless = io::BufReader::new(
            io::Cursor::new(format!("1{LINE}").into_bytes()).chain(io::repeat(b'1')),
        );
        let e = read_det(endless, &limits).unwrap_err().to_string();
        assert_eq!(e, "line 2: longer than the cap of 100 bytes per line");
        let limits = MotLimits {
            max_detections_per_frame: 2,
            ..MotLimits::default()
        };
        let text = format!("\u{feff}5{LINE}5{LINE}6{LINE}5{LINE}");
        let e = read_det(text.as_bytes(), &limits).unwrap_err().to_string();
        assert_eq!(
            e,
            "line 4: frame 5 has more than the cap of 2 detections per frame"
        );
        let e = read_det(&b"1,-1,10,10,20,20,0.9\n\xfe\n"[..], &limits)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "line 2: not valid UTF-8 (at byte 1 of the line)");
    }

    #[test]
    fn a_box_whose_corner_overflows_is_refused() {
        // Found by the det fuzz target: finite x and w summing past f64::MAX gave a box
        // with an infinite corner, which the Kalman filter turns into NaN.
        assert_eq!(
            err("1,-1,1e308,0,1e308,1,0.5"),
            ParseErrorKind::NotFinite {
                field: "x + w",
                value: f64::INFINITY
            }
        );
        assert!(matches!(
            err("1,-1,0,-1e308,1,-1e308,0.5"),
            ParseErrorKind::Negative { field: "h", .. }
        ));
        assert!(matches!(
            err("1,-1,0,1.5e308,1,1e308,0.5"),
            ParseErrorKind::NotFinite { field: "y + h", .. }
        ));
        let e = read_det(
            &b"1,-1,0,0,1,1,0.5\n4294967295,-1,1e308,1e308,1e308,1e308,1\n"[..],
            &MotLimits::default(),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(e, "line 2: field `x + w` is not finite: inf");
    }
}
