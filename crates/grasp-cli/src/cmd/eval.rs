//! `grasp eval`: learned actions against the ground truth.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_sim::{score_demo, GroundTruth, Tally};
use std::path::PathBuf;

/// Score learned actions against the ground truth, per demonstration and over all; or
/// (with --reference) a learned domain against a reference domain.
///
/// Each --report (a report.json of `grasp learn`) is paired with the --truth (a truth.json
/// of `grasp sim`) at the same position. Actions are compared at class level (trigger,
/// moved object's class, and P, E, NE as predicate + other object's class), in order: an
/// alignment of the two sequences gives true positives; learned actions left over are false
/// positives, true ones left over false negatives. A demonstration is right when the whole
/// sequence is (the paper's action accuracy, Table IV).
///
/// With --reference REF.pddl --domain LEARNED.pddl: the syntactic measures of action-model
/// learning. Learned schemas are matched with reference schemas by what they do, not by
/// name: the same trigger, and add effects that unify under the type hierarchy (a learned
/// `?o - knife` schema pairs with a reference `?o - movable` one of the same destination,
/// and the other way round). For each pair and each part (positive and negative
/// preconditions, add and delete effects), TP / FP / FN of the learned literals against the
/// reference's, variables renamed by that unification; precision and recall pooled over all
/// pairs (micro) and averaged per pair (macro). Then the `moves` row: the pick-and-place
/// transitions of the dinner table (each of fork, knife, spoon from below, left of, right of
/// or inside the plate, the others below) that the learned domain allows, against those the
/// reference allows: TP / FP / FN, precision, recall, F1; a wrong move (the object in two
/// places, none, or where it was) is listed. The simulator's true dinner-table domain ships
/// as crates/grasp-sim/data/dinner_reference.pddl.
#[derive(clap::Args)]
pub struct Args {
    /// Ground truth files (truth.json), one per demonstration.
    #[arg(long, required_unless_present = "reference")]
    pub truth: Vec<PathBuf>,
    /// Reports (report.json), in the same order as --truth.
    #[arg(long, required_unless_present = "reference")]
    pub report: Vec<PathBuf>,
    /// A reference domain to score learned domains against.
    #[arg(long, requires = "domain")]
    pub reference: Option<PathBuf>,
    /// Learned domains (domain.pddl) to score against --reference.
    #[arg(long)]
    pub domain: Vec<PathBuf>,
    /// Print the scores as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn read_json(p: &PathBuf) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| BadInput(anyhow!("{}: {e}", p.display())).into())
}

fn read_domain(p: &std::path::Path) -> Result<grasp_plan::Domain> {
    grasp_plan::read_domain(p)
        .map(grasp_plan::LoadedDomain::into_inner)
        .map_err(|e| BadInput(anyhow!("{e}")).into())
}

fn model_scores(reference: &std::path::Path, domains: &[PathBuf], json: bool) -> Result<()> {
    let r = read_domain(reference)?;
    let mut all = Vec::new();
    let table = grasp_experiments::transitions::TableDynamics::dinner();
    for d in domains {
        let learned = read_domain(d)?;
        let s = grasp_sim::model_score::score(&learned, &r);
        let t = grasp_experiments::transitions::score_against(&learned, &r, &table)
            .map_err(|e| BadInput(anyhow!("{}: {e}", d.display())))?;
        if !json {
            println!("{} against {}:", d.display(), reference.display());
            println!(
                "  {:>8} {:>5} {:>5} {:>5} {:>10} {:>8} {:>10} {:>8}",
                "part", "TP", "FP", "FN", "micro P", "micro R", "macro P", "macro R"
            );
            for p in &s.parts {
                println!(
                    "  {:>8} {:>5} {:>5} {:>5} {:>10.3} {:>8.3} {:>10.3} {:>8.3}",
                    p.part,
                    p.counts.tp,
                    p.counts.fp,
                    p.counts.fn_,
                    p.micro_precision,
                    p.micro_recall,
                    p.macro_precision,
                    p.macro_recall
                );
            }
            let only = |w: &str| {
                s.actions
                    .iter()
                    .filter(|a| a.found_in == w)
                    .map(|a| a.action.as_str())
                    .collect::<Vec<_>>()
            };
            let (nl, nr) = (only("learned"), only("reference"));
            if !nr.is_empty() {
                println!("  never learned: {}", nr.join(", "));
            }
            if !nl.is_empty() {
                println!("  not in the reference: {}", nl.join(", "));
            }
            let m = t.summary();
            println!(
                "  {:>8} {:>5} {:>5} {:>5} {:>10.3} {:>8.3}   F1 {:.3}",
                "moves", m.tp, m.fp, m.fn_, m.precision, m.recall, m.f1
            );
            for w in &t.wrong {
                println!(
                    "  wrong move: {} {} the plate -> {{{}}} by {}",
                    w.class,
                    w.from,
                    w.after.join(", "),
                    w.action
                );
            }
        }
        all.push(serde_json::json!({"domain": d.display().to_string(), "score": s, "transitions": t, "transition_summary": t.summary()}));
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&all)?);
    }
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    if let Some(r) = &a.reference {
        return model_scores(r, &a.domain, a.json);
    }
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
        let text =
            std::fs::read_to_string(r).with_context(|| format!("reading {}", r.display()))?;
        let report = grasp_domain::Report::from_json(&text)
            .map_err(|e| BadInput(anyhow!("{}: {e}", r.display())))?;
        let learned = grasp_experiments::pipeline::report_keys(&report);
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
