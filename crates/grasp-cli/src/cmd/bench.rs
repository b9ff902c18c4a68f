//! `grasp bench`: measurements that compare against a baseline run in the same
//! process, printed as tables. Speed is measured here, never asserted in tests.

use anyhow::{bail, Context, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(clap::Subcommand)]
pub enum What {
    /// `grasp learn` end to end on a long synthetic stream and a short one: wall time and peak memory of each.
    Stream(StreamArgs),
}

#[derive(clap::Args)]
pub struct StreamArgs {
    /// Frames of the long stream [default: 73,800 = 41 minutes at 30 fps, the paper's average DAHLIA video].
    #[arg(long, default_value_t = 73_800)]
    pub frames: u64,
    /// Frames of the short stream it is compared with.
    #[arg(long, default_value_t = 300)]
    pub short: u64,
    /// Objects in the scene (one person, a table, a shelf, the rest items).
    #[arg(long, default_value_t = 20)]
    pub objects: usize,
    /// Folder for the generated streams and outputs [default: a temporary folder, removed after].
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Stream(s) => stream(s),
    }
}

/// Writes a synthetic demonstration with ids: a person moves one item every 5 s
/// between the table and the shelf (held 50 frames), every item always detected,
/// one relation per item, so the frames look like a REACT ONNX stream.
pub fn write_stream(path: &Path, frames: u64, objects: usize) -> Result<()> {
    if objects < 4 {
        bail!("--objects {objects}: need at least 4 (person, table, shelf, one item)");
    }
    let mut w = BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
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

/// Runs a command and returns (wall seconds, peak resident memory in KiB) from
/// `wait4`'s resource usage of that one child.
fn measure(cmd: &mut Command) -> Result<(f64, i64)> {
    let start = Instant::now();
    let child = cmd.spawn().context("starting grasp learn")?;
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: plain libc call with valid pointers; the child is ours and not yet waited.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let secs = start.elapsed().as_secs_f64();
    if r != pid {
        bail!("wait4 failed: {}", std::io::Error::last_os_error());
    }
    if !(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0) {
        bail!("grasp learn failed (status {status})");
    }
    Ok((secs, usage.ru_maxrss))
}

fn stream(a: StreamArgs) -> Result<()> {
    let tmp;
    let dir = match &a.dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            d.clone()
        }
        None => {
            tmp = tempdir()?;
            tmp.0.clone()
        }
    };
    let exe = std::env::current_exe()?;
    println!(
        "grasp learn end to end (parse, graphs, Algorithm 1, outputs), {} objects, ids given",
        a.objects
    );
    println!(
        "{:>10} {:>12} {:>10} {:>12} {:>14}",
        "frames", "input MiB", "seconds", "us/frame", "peak RSS MiB"
    );
    let mut rows = Vec::new();
    for n in [a.short, a.frames] {
        let input = dir.join(format!("stream-{n}.jsonl"));
        eprintln!("writing {} ({n} frames)...", input.display());
        write_stream(&input, n, a.objects)?;
        let size = std::fs::metadata(&input)?.len() as f64 / (1 << 20) as f64;
        let out = dir.join(format!("out-{n}"));
        let (secs, rss) = measure(
            Command::new(&exe)
                .arg("learn")
                .arg(&input)
                .arg("--out")
                .arg(&out)
                .arg("--quiet"),
        )?;
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json"))?)?;
        let actions = report["actions"].as_array().map_or(0, |v| v.len());
        println!(
            "{n:>10} {size:>12.1} {secs:>10.2} {:>12.1} {:>14.1}   ({actions} actions)",
            secs * 1e6 / n as f64,
            rss as f64 / 1024.0
        );
        rows.push((secs, rss));
    }
    let (s, l) = (rows[0], rows[1]);
    println!(
        "peak memory long/short: {:.3}; time per frame long/short: {:.2}",
        l.1 as f64 / s.1 as f64,
        (l.0 / a.frames as f64) / (s.0 / a.short as f64)
    );
    Ok(())
}

/// A temporary folder removed on drop.
struct TempDir(PathBuf);
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
fn tempdir() -> Result<TempDir> {
    let p = std::env::temp_dir().join(format!("grasp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&p)?;
    Ok(TempDir(p))
}
