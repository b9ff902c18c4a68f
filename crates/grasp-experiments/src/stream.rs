//! The stream benchmark: a synthetic demonstration of any length, and the wall time and
//! peak memory of one child `grasp learn` on it.

use crate::error::{Error, Result};
use serde::Serialize;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Writes a synthetic demonstration with ids: a person moves one item every 5 s
/// between the table and the shelf (held 50 frames), every item always detected,
/// one relation per item, so the frames look like a REACT ONNX stream.
///
/// # Errors
///
/// [`Error::TooFewObjects`] for fewer objects than the scene needs; [`Error::Create`] or
/// [`Error::Io`] when the file cannot be written.
pub fn write_stream(path: &Path, frames: u64, objects: usize) -> Result<()> {
    if objects < 4 {
        return Err(Error::TooFewObjects(objects));
    }
    let mut w = BufWriter::new(std::fs::File::create(path).map_err(|source| Error::Create {
        path: path.to_path_buf(),
        source,
    })?);
    writeln!(
        w,
        r#"{{"header": {{"source": "grasp bench", "fps": 30, "agent_classes": ["person"]}}}}"#
    )?;
    let items = objects - 3;
    // item i is on the shelf when odd moves happened to it
    let mut on_shelf = vec![false; items];
    let mut line = String::with_capacity(4096);
    for k in 0..frames {
        let cycle = k / 150;
        let phase = k % 150;
        let moving = (cycle as usize) % items;
        let held = (40..90).contains(&phase);
        if phase == 90 {
            on_shelf[moving] = !on_shelf[moving];
        }
        line.clear();
        line.push_str(&format!(r#"{{"frame": {k}, "objects": [{{"id": 1, "label": "person", "box": [10, 40, 120, 400], "score": 0.95}}, {{"id": 2, "label": "table", "box": [150, 300, 600, 360], "score": 0.9}}, {{"id": 3, "label": "shelf", "box": [150, 40, 600, 70], "score": 0.9}}"#));
        for (i, &shelf) in on_shelf.iter().enumerate() {
            let x = 160.0 + (i as f64) * 400.0 / items as f64;
            let y = if held && i == moving {
                180.0
            } else if shelf {
                20.0
            } else {
                270.0
            };
            let j = ((k * 31 + i as u64 * 17) % 7) as f64 * 0.3;
            line.push_str(&format!(r#", {{"id": {}, "label": "item{}", "box": [{:.1}, {:.1}, {:.1}, {:.1}], "score": 0.8}}"#, i + 4, i % 5, x + j, y + j, x + 15.0 + j, y + 30.0 + j));
        }
        line.push_str(
            r#"], "relations": [{"subject": 2, "object": 3, "predicate": "near", "score": 0.6}"#,
        );
        for (i, &shelf) in on_shelf.iter().enumerate() {
            if held && i == moving {
                line.push_str(&format!(
                    r#", {{"subject": 1, "object": {}, "predicate": "holding", "score": 0.7}}"#,
                    i + 4
                ));
            } else {
                let on = if shelf { 3 } else { 2 };
                line.push_str(&format!(
                    r#", {{"subject": {}, "object": {on}, "predicate": "on", "score": 0.8}}"#,
                    i + 4
                ));
            }
        }
        line.push_str("]}\n");
        w.write_all(line.as_bytes())?;
    }
    w.flush()?;
    Ok(())
}

/// Wall time and peak resident memory of one child process.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measure {
    /// Wall seconds from spawn to exit.
    pub seconds: f64,
    /// Peak resident memory in KiB (`wait4`'s `ru_maxrss` of that one child).
    pub peak_rss_kib: i64,
}

/// Runs a command to its end and measures it with `wait4`'s resource usage of that one
/// child; a non-zero exit is an error.
///
/// # Errors
///
/// [`Error::Spawn`] when the child does not start, [`Error::Wait`] when waiting for it
/// fails, [`Error::ChildFailed`] when it exits with an error.
pub fn measure(cmd: &mut Command) -> Result<Measure> {
    let start = Instant::now();
    let child = cmd.spawn().map_err(Error::Spawn)?;
    let waited = crate::wait4::wait4(child.id() as libc::pid_t);
    let seconds = start.elapsed().as_secs_f64();
    let (status, peak_rss_kib) = waited.map_err(Error::Wait)?;
    if !(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0) {
        return Err(Error::ChildFailed(status));
    }
    Ok(Measure {
        seconds,
        peak_rss_kib,
    })
}

/// What reading a stream costs with no learning: the floor `grasp learn` is compared with,
/// measured in this process on the same file right after the child ran (the page cache is as
/// warm for both).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Floor {
    /// Wall seconds to read the file in 64 KiB blocks and count its lines (I/O alone).
    pub read_s: f64,
    /// Wall seconds to decode every frame with the reader `grasp learn` uses (I/O and
    /// JSON parsing, no graphs, no Algorithm 1, no outputs).
    pub parse_s: f64,
    /// Frames the reader returned.
    pub frames: u64,
}

/// Measures [`Floor`] on `path`: the lines, then the frames.
///
/// # Errors
///
/// [`Error::Io`] when the file cannot be read, [`Error::Input`] when a frame does not
/// read.
pub fn floor(path: &Path) -> Result<Floor> {
    use std::io::Read;
    let start = Instant::now();
    let mut f = std::fs::File::open(path)?;
    let mut buf = vec![0u8; 1 << 16];
    let mut lines = 0u64;
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        lines += buf[..n].iter().filter(|&&b| b == b'\n').count() as u64;
    }
    let read_s = start.elapsed().as_secs_f64();
    std::hint::black_box(lines);
    let start = Instant::now();
    let input = std::io::BufReader::with_capacity(1 << 16, std::fs::File::open(path)?);
    let mut frames = 0u64;
    // One frame refilled, as `grasp learn` reads: the floor of the learner's own reader.
    let mut reader = grasp_core::input::FrameReader::new(input, Default::default());
    let mut frame = grasp_core::Frame::default();
    while reader.next_into(&mut frame)? {
        std::hint::black_box(&frame);
        frames += 1;
    }
    Ok(Floor {
        read_s,
        parse_s: start.elapsed().as_secs_f64(),
        frames,
    })
}

/// The stream benchmark's settings.
#[derive(Debug, Clone, Serialize)]
pub struct StreamConfig {
    /// Frame counts of the streams, in order (the CLI: the short one, then the long one).
    pub frames: Vec<u64>,
    /// Objects in the scene (one person, a table, a shelf, the rest items; at least 4).
    pub objects: usize,
    /// Folder for the generated streams and outputs (`None`: a temporary folder, removed
    /// after).
    pub dir: Option<PathBuf>,
    /// The `grasp` executable to run `grasp learn` with.
    pub exe: PathBuf,
}

/// One stream's figures.
#[derive(Debug, Clone, Serialize)]
pub struct StreamRow {
    /// Frames of the stream.
    pub frames: u64,
    /// Size of the input in MiB.
    pub input_mib: f64,
    /// Wall time and peak memory of `grasp learn` on it.
    pub measure: Measure,
    /// Actions the report lists.
    pub actions: usize,
    /// Reading the same file with no learning, measured right after.
    pub floor: Floor,
}

impl StreamRow {
    /// Microseconds per frame.
    pub fn us_per_frame(&self) -> f64 {
        self.measure.seconds * 1e6 / self.frames as f64
    }
}

/// Writes each stream, runs `grasp learn --quiet` on it as a child, then measures the
/// [`Floor`] on the same file; `progress` hears which file is being written.
///
/// # Errors
///
/// Those of [`write_stream`], [`measure`] and [`floor`].
pub fn run(cfg: &StreamConfig, progress: &dyn Fn(&str)) -> Result<Vec<StreamRow>> {
    if cfg.objects < 4 {
        return Err(Error::TooFewObjects(cfg.objects));
    }
    let tmp;
    let dir = match &cfg.dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            d.clone()
        }
        None => {
            tmp = tempfile::Builder::new().prefix("grasp-bench-").tempdir()?;
            tmp.path().to_path_buf()
        }
    };
    let mut rows = Vec::new();
    for &n in &cfg.frames {
        let input = dir.join(format!("stream-{n}.jsonl"));
        progress(&format!("writing {} ({n} frames)...", input.display()));
        write_stream(&input, n, cfg.objects)?;
        let input_mib = std::fs::metadata(&input)?.len() as f64 / (1 << 20) as f64;
        let out = dir.join(format!("out-{n}"));
        let measure = measure(
            Command::new(&cfg.exe)
                .arg("learn")
                .arg(&input)
                .arg("--out")
                .arg(&out)
                .arg("--quiet"),
        )?;
        let report =
            grasp_domain::Report::from_json(&std::fs::read_to_string(out.join("report.json"))?)?;
        let floor = floor(&input)?;
        rows.push(StreamRow {
            frames: n,
            input_mib,
            measure,
            actions: report.actions.len(),
            floor,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measure_reads_the_peak_of_the_child_just_waited() {
        // A child that holds about 30 MB, then one that holds next to nothing: each peak is
        // its own (the largest of every child so far would repeat the first).
        let big = measure(
            Command::new("sh")
                .arg("-c")
                .arg("x=$(head -c 30000000 /dev/zero | tr '\\0' a); echo ${#x} >/dev/null"),
        )
        .unwrap();
        let small = measure(&mut Command::new("true")).unwrap();
        assert!(big.peak_rss_kib > 25_000, "{big:?}");
        assert!(
            small.peak_rss_kib > 0 && small.peak_rss_kib < big.peak_rss_kib / 2,
            "{small:?}"
        );
        assert!(big.seconds > 0.0 && small.seconds > 0.0);
        // A failing child is an error with its raw status (exit code 1).
        match measure(&mut Command::new("false")) {
            Err(Error::ChildFailed(status)) => assert_eq!(status, 1 << 8),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_stream_has_a_header_and_one_line_per_frame() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.jsonl");
        write_stream(&p, 300, 5).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text.lines().count(), 301);
        assert!(text.lines().next().unwrap().contains("header"));
        assert!(matches!(
            write_stream(&p, 10, 3),
            Err(Error::TooFewObjects(3))
        ));
    }

    #[test]
    fn the_floor_reads_every_frame_and_fails_on_a_bad_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.jsonl");
        write_stream(&p, 300, 5).unwrap();
        let f = floor(&p).unwrap();
        assert_eq!(f.frames, 300);
        assert!(f.read_s >= 0.0 && f.parse_s > 0.0);
        std::fs::write(&p, "{\"frame\": 0, \"objects\": 7}\n").unwrap();
        assert!(matches!(floor(&p), Err(Error::Input(_))));
    }
}
