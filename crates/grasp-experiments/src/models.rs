//! Domains learned from several simulated demonstrations (SAM merging) scored against
//! the simulator's true dinner-table domain, literal by literal and by the transitions
//! they allow.

use crate::error::{Error, Result};
use crate::pipeline::learn_domain;
use crate::transitions::{self, TableDynamics, TransitionSummary};
use grasp_sim::model_score;
use serde::Serialize;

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
}

/// The rows of one number of demonstrations.
#[derive(Debug, Clone, Serialize)]
pub struct ModelsRow {
    /// Demonstrations merged per domain.
    pub demos: u64,
    /// One row per part of the domain (positive and negative preconditions, add and
    /// delete effects): counts pooled over the runs, micro scores of the pooled
    /// counts, macro scores averaged over the runs.
    pub parts: Vec<model_score::PartSummary>,
    /// Transition-level counts pooled over the runs ([`crate::transitions`]), with the
    /// precision, recall and F1 of the pooled counts.
    pub transitions: TransitionSummary,
}

/// Learns `cfg.runs` domains from `n` demonstrations each (seeds
/// `50_000 + run * 100 + d`) and scores them against the true domain.
pub fn group(cfg: &ModelsConfig, n: u64) -> Result<ModelsRow> {
    let reference =
        grasp_plan::parse_domain(model_score::DINNER_REFERENCE).map_err(Error::Reference)?;
    let scores = crate::par::map_seeds(0..cfg.runs, cfg.jobs, |run| -> Result<_> {
        let seeds: Vec<u64> = (0..n).map(|d| 50_000 + run * 100 + d).collect();
        let (domain, _) = learn_domain(&seeds, cfg.length)?;
        let t = transitions::score(&domain, &TableDynamics::dinner())?;
        Ok((model_score::score(&domain, &reference), t))
    })?;
    let mut pooled_t = TransitionSummary::default();
    for (_, t) in &scores {
        pooled_t.add(t);
    }
    // pooled in run order, so the sums are the same whatever the threads
    let mut pooled: Vec<model_score::PartSummary> = Vec::new();
    let mut macro_sum: Vec<[f64; 2]> = Vec::new();
    for (s, _) in &scores {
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
                    macro_sum.push([0.0 + p.macro_precision, 0.0 + p.macro_recall]);
                }
            }
        }
    }
    let r = cfg.runs as f64;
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
    Ok(ModelsRow {
        demos: n,
        parts,
        transitions: pooled_t,
    })
}
