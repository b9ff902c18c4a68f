//! `grasp eval`: learned actions against the ground truth.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_sim::{score_demo, GroundTruth, Tally};
use std::path::PathBuf;

/// Score learned actions against the ground truth, per demonstration and over all.
///
/// Each --report (a report.json of `grasp learn`) is paired with the --truth (a truth.json
/// of `grasp sim`) at the same position. Actions are compared at class level (trigger,
/// moved object's class, and P, E, NE as predicate + other object's class), in order: an
/// alignment of the two sequences gives true positives; learned actions left over are false
/// positives, true ones left over false negatives. A demonstration is right when the whole
/// sequence is (the paper's action accuracy, Table IV).
#[derive(clap::Args)]
pub struct Args {
    /// Ground truth files (truth.json), one per demonstration.
    #[arg(long, required = true)]
    pub truth: Vec<PathBuf>,
    /// Reports (report.json), in the same order as --truth.
    #[arg(long, required = true)]
    pub report: Vec<PathBuf>,
    /// Print the scores as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn read_json(p: &PathBuf) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| BadInput(anyhow!("{}: {e}", p.display())).into())
}

pub fn run(a: Args) -> Result<()> {
    if a.truth.len() != a.report.len() {
        return Err(BadInput(anyhow!(
            "{} --truth files for {} --report files: give one truth per report",
            a.truth.len(),
            a.report.len()
        ))
        .into());
    }
    let mut tally = Tally::default();
    let mut rows = Vec::new();
    for (t, r) in a.truth.iter().zip(&a.report) {
        let truth: GroundTruth = serde_json::from_value(read_json(t)?)
            .map_err(|e| BadInput(anyhow!("{}: not a ground truth file: {e}", t.display())))?;
        let learned = crate::pipeline::report_keys(&read_json(r)?)
            .map_err(|e| BadInput(anyhow!("{}: {e}", r.display())))?;
        let s = score_demo(&learned, &truth.action_keys());
        tally.add(&s);
        rows.push((r.display().to_string(), s));
    }
    if a.json {
        let demos: Vec<_> = rows
            .iter()
            .map(|(r, s)| serde_json::json!({"report": r, "tp": s.tp, "fp": s.fp, "fn": s.fn_, "all_right": s.all_right}))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"demos": demos, "total": tally.summary()})
            )?
        );
        return Ok(());
    }
    println!("{:>4} {:>4} {:>4} {:>6}  report", "TP", "FP", "FN", "right");
    for (r, s) in &rows {
        println!(
            "{:>4} {:>4} {:>4} {:>6}  {r}",
            s.tp,
            s.fp,
            s.fn_,
            if s.all_right { "yes" } else { "no" }
        );
    }
    println!(
        "total: TP {} FP {} FN {}; precision {:.3}, recall {:.3}, action accuracy {:.3} ({} demonstrations)",
        tally.tp,
        tally.fp,
        tally.fn_,
        tally.precision(),
        tally.recall(),
        tally.action_accuracy(),
        rows.len()
    );
    Ok(())
}
