//! `grasp eval`: learned actions against the ground truth.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_eval::{GroundTruth, ReportScores};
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
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub what: Option<EvalWhat>,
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

/// Reads a domain and runs the planner's checks on it (undeclared symbols, a cycle in
/// the types, ...): a domain with errors is not scored.
fn read_domain(p: &std::path::Path) -> Result<grasp_plan::Domain> {
    let d = grasp_plan::read_domain(p).map_err(|e| BadInput(anyhow!("{e}")))?;
    let diags = grasp_plan::check_domain(&d);
    if diags.has_errors() {
        let errors: Vec<String> = diags.errors().map(ToString::to_string).collect();
        return Err(BadInput(anyhow!("{}", errors.join("\n"))).into());
    }
    Ok(d.into_inner())
}

fn model_scores(reference: &std::path::Path, domains: &[PathBuf], json: bool) -> Result<()> {
    let r = read_domain(reference)?;
    let mut all = Vec::new();
    let table = grasp_sim::dinner::table_dynamics();
    for d in domains {
        let learned = read_domain(d)?;
        let s = grasp_eval::model_score::score(&learned, &r).map_err(|e| {
            BadInput(anyhow!(
                "{} against {}: {e}",
                d.display(),
                reference.display()
            ))
        })?;
        let t = grasp_eval::transitions::score_against(&learned, &r, &table)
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
    if let Some(EvalWhat::Sgg(s)) = a.what {
        return eval_sgg(s);
    }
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
    let mut scores = ReportScores::default();
    for (t, r) in a.truth.iter().zip(&a.report) {
        let truth: GroundTruth = serde_json::from_value(read_json(t)?)
            .map_err(|e| BadInput(anyhow!("{}: not a ground truth file: {e}", t.display())))?;
        let text =
            std::fs::read_to_string(r).with_context(|| format!("reading {}", r.display()))?;
        let report = grasp_domain::Report::from_json(&text)
            .map_err(|e| BadInput(anyhow!("{}: {e}", r.display())))?;
        scores.add(r.display().to_string(), &report, &truth);
    }
    if a.json {
        // Through a serde_json::Value, whose objects keep their keys sorted.
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::to_value(&scores)?)?
        );
        return Ok(());
    }
    println!("{:>4} {:>4} {:>4} {:>6}  report", "TP", "FP", "FN", "right");
    for d in &scores.demos {
        println!(
            "{:>4} {:>4} {:>4} {:>6}  {}",
            d.tp,
            d.fp,
            d.fn_,
            if d.all_right { "yes" } else { "no" },
            d.report
        );
    }
    let total = &scores.total;
    println!(
        "total: TP {} FP {} FN {}; precision {:.3}, recall {:.3}, action accuracy {:.3} ({} demonstrations)",
        total.tally.tp,
        total.tally.fp,
        total.tally.fn_,
        total.precision,
        total.recall,
        total.action_accuracy,
        scores.demos.len()
    );
    Ok(())
}

#[derive(clap::Subcommand)]
pub enum EvalWhat {
    /// Score a scene-graph model's frames: Recall@K and mean Recall@K with graph constraint.
    Sgg(SggArgs),
}

/// Recall@K and mean Recall@K of scene-graph frames against a COCO-style ground truth.
///
/// The rules of Scene-Graph-Benchmark (graph constraint): per image the predicted
/// triplets are ranked by predicate score x subject score x object score, one predicate
/// per ordered pair (the argmax of a distribution); a prediction hits a ground-truth
/// triplet when both classes and the predicate match and both boxes have IoU >= 0.5.
/// R@K averages the fraction of ground-truth triplets hit by the top K over images with
/// relations; mR@K averages, over all predicates of the ground truth's vocabulary, the
/// per-predicate recall (a predicate no image has counts 0). Frames are matched to
/// images by file name (the "image" field `grasp perceive` writes) when every frame has
/// one, else by position.
#[derive(clap::Args)]
pub struct SggArgs {
    /// Ground truth: COCO-style scene-graph JSON (images, annotations, categories,
    /// rel_categories, rel_annotations; the IndoorVG COCO-format layout).
    #[arg(long)]
    pub truth: PathBuf,
    /// Predicted frames (native JSON Lines, as `grasp perceive` writes).
    #[arg(long)]
    pub frames: PathBuf,
    /// The K of Recall@K, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "20,50,100")]
    pub k: Vec<usize>,
    /// Print the scores as JSON.
    #[arg(long)]
    pub json: bool,
}

fn eval_sgg(a: SggArgs) -> Result<()> {
    use grasp_core::input::{FrameReader, ReaderOptions};
    use grasp_core::RelScores;
    use grasp_eval::sgg::{self, norm, Scored, Triplet};
    use std::io::BufRead;
    if a.k.is_empty() || a.k.contains(&0) {
        return Err(BadInput(anyhow!("--k: give positive Ks")).into());
    }
    let text = std::fs::read_to_string(&a.truth)
        .map_err(|e| BadInput(anyhow!("reading {}: {e}", a.truth.display())))?;
    let gt = sgg::GroundTruth::from_json(&text)
        .map_err(|e| BadInput(anyhow!("{}: {e}", a.truth.display())))?;
    let open = || {
        std::fs::File::open(&a.frames)
            .map(std::io::BufReader::new)
            .map_err(|e| BadInput(anyhow!("opening {}: {e}", a.frames.display())))
    };
    // Pass 1: the image name of each frame line.
    let mut names: Vec<Option<String>> = Vec::new();
    for line in open()?.lines() {
        let line = line.with_context(|| format!("reading {}", a.frames.display()))?;
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
            continue;
        };
        if v.get("header").is_none() && v.is_object() {
            names.push(v.get("image").and_then(|s| s.as_str()).map(str::to_owned));
        }
    }
    let base = |s: &str| {
        std::path::Path::new(s)
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let by_name: std::collections::HashMap<String, usize> = gt
        .images
        .iter()
        .enumerate()
        .filter_map(|(i, im)| im.file_name.as_deref().map(|f| (base(f), i)))
        .collect();
    let use_names = !names.is_empty() && names.iter().all(Option::is_some);
    let mut preds: Vec<Option<Vec<Scored>>> = vec![None; gt.images.len()];
    let mut reader = FrameReader::new(open()?, ReaderOptions::default());
    let (mut k, mut unmatched) = (0usize, 0usize);
    while let Some(frame) = reader.next() {
        let frame = frame.map_err(|e| BadInput(anyhow!("{}: {e}", a.frames.display())))?;
        let slot = if use_names {
            names
                .get(k)
                .and_then(|n| by_name.get(&base(n.as_deref().unwrap_or(""))).copied())
        } else {
            (k < gt.images.len()).then_some(k)
        };
        k += 1;
        let Some(slot) = slot else {
            unmatched += 1;
            continue;
        };
        let vocab = reader.vocab();
        let ranked = sgg::rank(
            frame
                .relations
                .iter()
                .filter_map(|r| {
                    let (p, score) = match &r.scores {
                        RelScores::Single {
                            predicate, score, ..
                        } => (*predicate, *score),
                        RelScores::Dist(d) => d.iter().max_by(|x, y| x.1.total_cmp(&y.1))?,
                    };
                    let (s, o) = (&frame.objects[r.subject], &frame.objects[r.object]);
                    Some((
                        r.subject,
                        r.object,
                        Scored {
                            triplet: Triplet {
                                subject: norm(vocab.class_name(s.class)),
                                subject_box: s.bbox,
                                predicate: norm(vocab.predicate_name(p)),
                                object: norm(vocab.class_name(o.class)),
                                object_box: o.bbox,
                            },
                            score: score * s.score * o.score,
                        },
                    ))
                })
                .collect(),
        );
        preds[slot] = Some(ranked);
    }
    if unmatched > 0 {
        eprintln!(
            "warning: {unmatched} of {k} frames match no ground-truth image ({})",
            if use_names {
                "by file name"
            } else {
                "more frames than images"
            }
        );
    }
    let s = sgg::evaluate(&gt, &preds, &a.k);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(());
    }
    println!(
        "{} images with relations ({} without a frame), {} ground-truth triplets, {} predicates",
        s.images,
        s.images_unpredicted,
        s.gt_triplets,
        gt.predicates.len()
    );
    for (i, k) in s.ks.iter().enumerate() {
        println!(
            "R@{k}: {:.4}   mR@{k}: {:.4}",
            s.recall[i], s.mean_recall[i]
        );
    }
    Ok(())
}
