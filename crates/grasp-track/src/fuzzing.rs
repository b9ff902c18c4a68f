//! The checks of the `det` fuzz target (`fuzz/` at the top of the repository), shared with the
//! stable-toolchain replay of its corpus (`crates/grasp-test-support/tests/fuzz_corpus.rs`).
//! Not a public API.

use crate::mot::{parse_det, read_det, MotError, MotLimits, MotSequence};

/// Reads `data` as a MOTChallenge `det.txt` with [`read_det`], with the default limits and
/// with tiny ones (64-byte lines, 3 detections per frame). Panics when a check fails:
///
/// * every error is a [`MotError::Parse`] naming a line of the input, and its message
///   leads with that line;
/// * every detection read has finite corners with `x1 <= x2`, `y1 <= y2` (w, h >= 0) and
///   a finite score, in a frame from 1 to `num_frames`;
/// * read through small buffers (so that lines are cut by the buffer's end and copied),
///   it gives the same sequence or the same error as read whole;
/// * for UTF-8 input, [`parse_det`] on the text gives the same sequence or an error on the
///   same line.
pub fn det(data: &[u8]) {
    let lines = data.split(|&b| b == b'\n').count();
    let full = read_det(data, &MotLimits::default());
    check(&full, lines);
    let tiny = MotLimits {
        max_line_bytes: 64,
        max_detections_per_frame: 3,
    };
    let tiny_full = read_det(data, &tiny);
    check(&tiny_full, lines);
    for size in [1, 7, 61] {
        for (limits, whole) in [(MotLimits::default(), &full), (tiny, &tiny_full)] {
            let cut = read_det(std::io::BufReader::with_capacity(size, data), &limits);
            match (whole, &cut) {
                (Ok(a), Ok(b)) => assert_eq!(a, b, "{size}-byte buffer: another sequence"),
                (Err(a), Err(b)) => assert_eq!(
                    a.to_string(),
                    b.to_string(),
                    "{size}-byte buffer: another error"
                ),
                (a, b) => panic!("read whole gives {a:?}, through {size}-byte buffers {b:?}"),
            }
        }
    }
    if let Ok(text) = std::str::from_utf8(data) {
        match (&full, parse_det(text)) {
            (Ok(a), Ok(b)) => assert_eq!(a, &b, "read_det and parse_det disagree"),
            (Err(a), Err(b)) => assert_eq!(
                line_of(a),
                line_of(&b),
                "read_det and parse_det fail on different lines: {a} / {b}"
            ),
            (a, b) => panic!("read_det gives {a:?}, parse_det {b:?}"),
        }
    }
}

fn line_of(e: &MotError) -> usize {
    match e {
        MotError::Parse { line, .. } => *line,
        other => panic!("not a parse error: {other}"),
    }
}

fn check(r: &Result<MotSequence, MotError>, lines: usize) {
    match r {
        Err(e) => {
            let line = line_of(e);
            assert!(
                line >= 1 && line <= lines,
                "error names line {line} of {lines}: {e}"
            );
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("line {line}: ")),
                "message does not lead with its line: {msg}"
            );
        }
        Ok(s) => {
            for (f, dets) in s.frames_with_detections() {
                assert!(
                    f >= 1 && f <= s.num_frames(),
                    "frame {f} of {}",
                    s.num_frames()
                );
                for d in dets {
                    let [x1, y1, x2, y2] = d.bbox;
                    assert!(
                        d.bbox.iter().all(|x| x.is_finite()) && d.score.is_finite(),
                        "frame {f}: not finite: {d:?}"
                    );
                    assert!(x1 <= x2 && y1 <= y2, "frame {f}: w or h < 0: {d:?}");
                }
            }
        }
    }
}
