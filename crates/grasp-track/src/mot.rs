//! MOTChallenge text I/O: detections in, tracks out.
//!
//! Input lines are `frame,id,x,y,w,h,score[,class[,...]]` (top-left corner, width, height in
//! pixels; `id` is ignored). An 8th column holding `-1` means "no class"; any other value must
//! be a non-negative integer class. Output lines are `frame,id,x,y,w,h,score,-1,-1,-1` with
//! two decimals for the box and four for the score, the layout of the golden files.

use std::fmt;
use std::io::{self, Write};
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

fn number(field: &'static str, text: &str) -> Result<f64, ParseErrorKind> {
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

fn parse_fields(line: &str) -> Result<Option<MotLine>, ParseErrorKind> {
    if line.trim().is_empty() {
        return Ok(None);
    }
    let mut cols = [""; 8];
    let mut n = 0;
    for c in line.split(',') {
        if n < 8 {
            cols[n] = c;
        }
        n += 1;
    }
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
    let frame = v[0];
    if frame < 1.0 || frame.fract() != 0.0 || frame > f64::from(u32::MAX) {
        return Err(ParseErrorKind::BadFrame { value: frame });
    }
    if v[1].fract() != 0.0 || v[1].abs() > 9.0e15 {
        return Err(ParseErrorKind::BadId { value: v[1] });
    }
    for (i, field) in [(4, "w"), (5, "h")] {
        if v[i] < 0.0 {
            return Err(ParseErrorKind::Negative { field, value: v[i] });
        }
    }
    let class = if n >= 8 {
        let c = number("class", cols[7])?;
        if c == -1.0 {
            None
        } else if c >= 0.0 && c.fract() == 0.0 && c <= f64::from(u32::MAX) {
            Some(c as u32)
        } else {
            return Err(ParseErrorKind::BadClass { value: c });
        }
    } else {
        None
    };
    Ok(Some(MotLine {
        frame: frame as u32,
        id: v[1] as i64,
        det: Detection::from_xywh(v[2], v[3], v[4], v[5], v[6], class),
    }))
}

/// Parses one line (`line_no` is 1-based, for the error). Blank lines give `Ok(None)`.
pub fn parse_line(line: &str, line_no: usize) -> Result<Option<MotLine>, MotError> {
    parse_fields(line).map_err(|kind| MotError::Parse {
        line: line_no,
        kind,
    })
}

/// Parses a whole file's text into its lines (blank lines skipped).
pub fn parse_lines(text: &str) -> Result<Vec<MotLine>, MotError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if let Some(l) = parse_line(line, i + 1)? {
            out.push(l);
        }
    }
    Ok(out)
}

/// Detections grouped by frame, frames `1..=num_frames`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MotSequence {
    /// `frames[f - 1]` holds the detections of frame `f`, in file order.
    frames: Vec<Vec<Detection>>,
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
        let f = frame as usize;
        if self.frames.len() < f {
            self.frames.resize_with(f, Vec::new);
        }
        self.frames[f - 1].push(det);
    }

    /// Makes the sequence at least `num_frames` long (e.g. `seqLength` of `seqinfo.ini`, when
    /// the last frames have no detection).
    pub fn extend_to(&mut self, num_frames: u32) {
        if self.frames.len() < num_frames as usize {
            self.frames.resize_with(num_frames as usize, Vec::new);
        }
    }

    /// Last frame number (0 for an empty sequence).
    pub fn num_frames(&self) -> u32 {
        self.frames.len() as u32
    }

    /// Total number of detections.
    pub fn num_detections(&self) -> usize {
        self.frames.iter().map(Vec::len).sum()
    }

    /// Detections of frame `frame` (1-based); empty outside the sequence.
    pub fn frame(&self, frame: u32) -> &[Detection] {
        frame
            .checked_sub(1)
            .and_then(|i| self.frames.get(i as usize))
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }

    /// `(frame, detections)` for every frame from 1 to the last, empty frames included.
    pub fn iter(&self) -> impl Iterator<Item = (u32, &[Detection])> + '_ {
        self.frames
            .iter()
            .enumerate()
            .map(|(i, f)| (i as u32 + 1, f.as_slice()))
    }
}

/// Parses `det.txt` text into a sequence.
pub fn parse_det(text: &str) -> Result<MotSequence, MotError> {
    Ok(MotSequence::from_lines(&parse_lines(text)?))
}

/// Reads and parses a `det.txt` file.
pub fn read_det_file(path: impl AsRef<Path>) -> Result<MotSequence, MotError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| MotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_det(&text)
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

/// Runs `tracker` over every frame of `seq` from 1 to the last (frames without detections are
/// fed as empty), collecting the output rows in the tracker's order.
pub fn run_sequence<T: MultiObjectTracker + ?Sized>(
    tracker: &mut T,
    seq: &MotSequence,
) -> Vec<MotRow> {
    let mut rows = Vec::new();
    let mut out = Vec::new();
    for (frame, dets) in seq.iter() {
        tracker.update_into(dets, &mut out);
        rows.extend(out.iter().map(|t| MotRow::from_track(frame, t)));
    }
    rows
}

/// Writes rows, one per line.
pub fn write_rows<W: Write>(mut w: W, rows: &[MotRow]) -> io::Result<()> {
    for r in rows {
        writeln!(w, "{r}")?;
    }
    Ok(())
}

/// Parses a tracks file's text (`frame,id,x,y,w,h,score,...`) into rows.
pub fn parse_tracks(text: &str) -> Result<Vec<MotRow>, MotError> {
    Ok(parse_lines(text)?.iter().map(MotRow::from_line).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
