//! Domains learned from several simulated demonstrations scored against the simulator's
//! true dinner-table domain, literal by literal and by the transitions they allow: grasp
//! (Phase I on the noisy frames, SAM-style merging) and, on the same demonstrations,
//! n-sam's SAM given the true states and action labels ([`crate::sam`]).

use crate::error::{Error, Result};
use crate::pipeline::learn_domain;
use crate::sam::{self, Labels, Skeleton};
use grasp_domain::Domain;
use grasp_eval::model_score::{self, ModelScore};
use grasp_eval::transitions::{self, TransitionScore, TransitionSummary};
use serde::Serialize;
use std::path::PathBuf;

/// The models benchmark's settings.
#[derive(Debug, Clone, Serialize)]
pub struct ModelsConfig {
    /// Numbers of demonstrations, one row group each.
    pub demos: Vec<u64>,
    /// Pick-and-places per demonstration.
    pub length: usize,
    /// Repetitions (different demonstrations) per group; counts are pooled.
    pub runs: u64,
    /// Worker threads.
    pub jobs: usize,
    /// The Python with n-sam that runs the SAM baseline.
    pub python: PathBuf,
    /// How SAM's action labels are lifted.
    pub sam_labels: Labels,
}

/// One learner's scores for one number of demonstrations.
#[derive(Debug, Clone, Serialize)]
pub struct LearnerRow {
    /// One row per part of the domain (positive and negative preconditions, add and
    /// delete effects): counts pooled over the runs, micro scores of the pooled
    /// counts, macro scores averaged over the runs.
    pub parts: Vec<model_score::PartSummary>,
    /// Transition-level counts pooled over the runs ([`grasp_eval::transitions`]), with the
    /// precision, recall and F1 of the pooled counts.
    pub transitions: TransitionSummary,
}

/// The rows of one number of demonstrations.
#[derive(Debug, Clone, Serialize)]
pub struct ModelsRow {
    /// Demonstrations per domain.
    pub demos: u64,
    /// grasp's learned domains.
    pub grasp: LearnerRow,
    /// n-sam's SAM on the same demonstrations' true states and labels.
    pub sam: LearnerRow,
}

fn scored(d: &Domain, reference: &Domain) -> Result<(ModelScore, TransitionScore)> {
    let t = transitions::score(d, &grasp_sim::dinner::table_dynamics())?;
    Ok((model_score::score(d, reference)?, t))
}

/// Learns `cfg.runs` domains from `n` demonstrations each (seeds
/// `50_000 + run * 100 + d`) with grasp and with SAM, and scores both against the true
/// domain.
///
/// # Errors
///
/// [`Error`] when a demonstration cannot be simulated or learned, SAM cannot be run
/// ([`Error::Sam`]) or a domain cannot be scored ([`Error::Score`], [`Error::Transitions`]).
pub fn group(cfg: &ModelsConfig, n: u64) -> Result<ModelsRow> {
    let reference =
        grasp_plan::parse_domain(grasp_sim::dinner::REFERENCE).map_err(Error::Reference)?;
    let skel = Skeleton::new(&reference, cfg.sam_labels);
    let scores = crate::par::map_seeds(0..cfg.runs, cfg.jobs, |run| -> Result<_> {
        let seeds: Vec<u64> = (0..n).map(|d| 50_000 + run * 100 + d).collect();
        let (domain, _) = learn_domain(&seeds, cfg.length)?;
        let truths = seeds
            .iter()
            .map(|&seed| {
                let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
                s.set_actions(cfg.length);
                Ok(s.generate(seed)?.truth)
            })
            .collect::<Result<Vec<_>>>()?;
        let sam_domain = sam::learn(&skel, &truths, &cfg.python)?;
        Ok((
            scored(&domain, &reference)?,
            scored(&sam_domain, &reference)?,
        ))
    })?;
    let grasp: Vec<_> = scores.iter().map(|(g, _)| g).collect();
    let sam: Vec<_> = scores.iter().map(|(_, s)| s).collect();
    Ok(ModelsRow {
        demos: n,
        grasp: pool(&grasp),
        sam: pool(&sam),
    })
}

/// Pools the runs' scores in run order, so the sums are the same whatever the threads.
fn pool(scores: &[&(ModelScore, TransitionScore)]) -> LearnerRow {
    let mut transitions = TransitionSummary::default();
    for (_, t) in scores {
        transitions.add(t);
    }
    let mut pooled: Vec<model_score::PartSummary> = Vec::new();
    let mut macro_sum: Vec<[f64; 2]> = Vec::new();
    for (s, _) in scores {
        for (i, p) in s.parts.iter().enumerate() {
            match pooled.get_mut(i) {
                Some(q) => {
                    q.counts.tp += p.counts.tp;
                    q.counts.fp += p.counts.fp;
                    q.counts.fn_ += p.counts.fn_;
                    macro_sum[i][0] += p.macro_precision;
                    macro_sum[i][1] += p.macro_recall;
                }
                None => {
                    pooled.push(p.clone());
                    macro_sum.push([p.macro_precision, p.macro_recall]);
                }
            }
        }
    }
    let r = scores.len().max(1) as f64;
    let parts = pooled
        .iter()
        .zip(&macro_sum)
        .map(|(p, m)| model_score::PartSummary {
            part: p.part,
            counts: p.counts,
            micro_precision: p.counts.precision(),
            micro_recall: p.counts.recall(),
            macro_precision: m[0] / r,
            macro_recall: m[1] / r,
        })
        .collect();
    LearnerRow { parts, transitions }
}
