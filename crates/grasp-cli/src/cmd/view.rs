//! `grasp view`: one self-contained HTML page of what a run learned and did.

use crate::BadInput;
use anyhow::{anyhow, Result};
use grasp_domain::Report;
use grasp_view::{PageInput, RunResults, Timeline};
use std::fs::File;
use std::io::{BufReader, Write};
use std::path::{Path, PathBuf};

/// Write one HTML page of a run: the continuous scene graph over time, the actions and their
/// windows, the objects, the learned domain and problem, and the Phase II calls.
///
/// The page is a single file with its script, styles and drawings inline (no network): open it
/// from disk. It shows one lane per pair of objects and layer (colour: the refined predicate,
/// opacity: its confidence), a mark per learned action (click it for P, E and NE) with the
/// functional episode and the zeta windows it was read from shaded, a scrubber over the tracked
/// boxes, the domain and problem with each schema linked to its actions, and, for a Phase II
/// result, a lane of skill calls with their outcome and attempts. Without timeline.jsonl
/// (`grasp learn --timeline`) the page has the actions, domain and runs but no lanes or boxes.
#[derive(clap::Args)]
pub struct Args {
    /// A folder written by `grasp learn` or `grasp demo`: report.json is needed; domain.pddl,
    /// problem.pddl, timeline.jsonl and results.json are shown when present.
    pub dir: PathBuf,
    /// The page to write [default: DIR/view.html].
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// A Phase II result (`grasp run --out results.json`) [default: DIR/results.json when present].
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// The scene graph's history (`grasp learn --timeline`) [default: DIR/timeline.jsonl when present].
    #[arg(long)]
    pub timeline: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("view.html"));
    write_view(&a.dir, &out, a.timeline.as_deref(), a.results.as_deref())?;
    println!("wrote {}", out.display());
    Ok(())
}

fn read_text(p: &Path) -> Result<String> {
    std::fs::read_to_string(p).map_err(|e| BadInput(anyhow!("reading {}: {e}", p.display())).into())
}

/// `given`, or `dir/name` when that exists.
fn optional(dir: &Path, name: &str, given: Option<&Path>) -> Option<PathBuf> {
    match given {
        Some(p) => Some(p.to_path_buf()),
        None => Some(dir.join(name)).filter(|p| p.exists()),
    }
}

/// Builds the page of folder `dir` and writes it to `out` whole (or not at all).
pub fn write_view(
    dir: &Path,
    out: &Path,
    timeline: Option<&Path>,
    results: Option<&Path>,
) -> Result<()> {
    let report_path = dir.join("report.json");
    let report = Report::from_json(&read_text(&report_path)?)
        .map_err(|e| BadInput(anyhow!("{}: {e}", report_path.display())))?;
    let domain = optional(dir, "domain.pddl", None)
        .map(|p| read_text(&p))
        .transpose()?;
    let problem = optional(dir, "problem.pddl", None)
        .map(|p| read_text(&p))
        .transpose()?;
    let timeline = match optional(dir, "timeline.jsonl", timeline) {
        Some(p) => {
            let f =
                File::open(&p).map_err(|e| BadInput(anyhow!("opening {}: {e}", p.display())))?;
            Some(
                Timeline::read(BufReader::with_capacity(1 << 16, f))
                    .map_err(|e| BadInput(anyhow!("{}: {e}", p.display())))?,
            )
        }
        None => None,
    };
    let results: Option<RunResults> = match optional(dir, "results.json", results) {
        Some(p) => Some(
            RunResults::from_json(&read_text(&p)?)
                .map_err(|e| BadInput(anyhow!("{}: {e}", p.display())))?,
        ),
        None => None,
    };
    let title = dir.display().to_string();
    let input = PageInput {
        title: &title,
        report: &report,
        domain: domain.as_deref(),
        problem: problem.as_deref(),
        timeline: timeline.as_ref(),
        results: results.as_ref(),
    };
    let mut page = Vec::new();
    grasp_view::write_page(&input, &mut page).map_err(|e| match e {
        grasp_view::PageError::Mismatch(_) => {
            anyhow::Error::new(BadInput(anyhow!("{}: {e}", dir.display())))
        }
        e => anyhow::Error::new(e),
    })?;
    let w = |w: &mut dyn Write| w.write_all(&page);
    crate::write_file(out, &w)
}
