//! Goal-based imitation in simulation: learn the domain from demonstrations, then reach
//! the end configuration of a different demonstration from a shuffled start by
//! planning, with and without replanning.

use crate::error::Result;
use crate::pipeline::learn_domain_on;
use grasp_orchestrator::goal::GoalOutcome;
use grasp_sim::Place;
use serde::Serialize;

/// Seed of the simulated banks' skill outcomes (mixed with each episode's seed).
pub const BANK_SEED: u64 = 13;

/// Goal mode's settings.
#[derive(Debug, Clone, Serialize)]
pub struct GoalConfig {
    /// Episodes per row.
    pub episodes: u64,
    /// Pick-and-places of the demonstrations learned from.
    pub lengths: Vec<usize>,
    /// Demonstrations learned from (merged SAM-style when more than one).
    pub demos: u64,
    /// Replanning limits to compare (0: execute the first plan only).
    pub replans: Vec<u32>,
    /// Retries of a failed action before replanning.
    pub retries: u32,
    /// Concurrent episodes (and runtime worker threads).
    pub jobs: usize,
    /// The table's movable objects (`fork, knife, knife, spoon`: two knives);
    /// `None`: fork, knife, spoon.
    pub objects: Option<Vec<String>>,
}

/// One row: a task length with one replanning limit, as counts over the episodes.
#[derive(Debug, Clone, Serialize)]
pub struct GoalRow {
    /// Pick-and-places of the demonstrations.
    pub length: usize,
    /// Replanning limit.
    pub replans: u32,
    /// Episodes run.
    pub episodes: u64,
    /// Episodes that reached the goal.
    pub success: u64,
    /// Episodes with no plan to the goal.
    pub unsolvable: u64,
    /// Episodes ended by a failed step with no replanning left.
    pub step_failed: u64,
    /// Plans made over all episodes.
    pub plans: u64,
    /// Plan steps executed on the wrong instance over all episodes.
    pub wrong_instance: u64,
}

impl GoalRow {
    /// `k` as a share of the episodes.
    pub fn rate(&self, k: u64) -> f64 {
        k as f64 / self.episodes as f64
    }
}

/// The shuffled start of episode `e`: each object at a random place, drawn from the
/// simulator's generator (its own stream, so nothing else shifts when it changes).
pub fn shuffled_start(e: u64) -> [Place; 3] {
    let v = shuffled_start_of(e, 3);
    [v[0], v[1], v[2]]
}

/// [`shuffled_start`] for `n` objects: a place with three objects already (the
/// most it has slots for) is not drawn again; the loading area has a slot for each.
pub fn shuffled_start_of(e: u64, n: usize) -> Vec<Place> {
    const PLACES: [Place; 4] = [Place::Loading, Place::Left, Place::Right, Place::Inside];
    let mut rng = grasp_sim::rng::SimRng::stream(e, "bench/goal/start");
    let mut out: Vec<Place> = Vec::with_capacity(n);
    for _ in 0..n {
        let free: Vec<Place> = PLACES
            .iter()
            .copied()
            .filter(|&p| p == Place::Loading || out.iter().filter(|&&q| q == p).count() < 3)
            .collect();
        out.push(*rng.pick(&free).expect("the loading area is always free"));
    }
    out
}

/// Runs every (length, replans) row in that order on a runtime of `cfg.jobs` threads;
/// `on_row` hears each row as it is done. Each episode has its own simulated bank (see
/// [`crate::table4::run`]), so the figures do not depend on `jobs`.
///
/// # Errors
///
/// [`Error`](crate::Error) of the first episode that fails: its simulation, learning, bank or orchestrator
/// (see [`Error`](crate::Error)).
pub fn run(cfg: &GoalConfig, on_row: &mut dyn FnMut(&GoalRow)) -> Result<Vec<GoalRow>> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cfg.jobs.max(1))
        .enable_all()
        .build()?;
    rt.block_on(async {
        let mut rows = Vec::new();
        for &n in &cfg.lengths {
            for &replans in &cfg.replans {
                let (demos, retries) = (cfg.demos, cfg.retries);
                let objects = cfg.objects.clone();
                let per_seed = crate::par::map_seeds_async(0..cfg.episodes, cfg.jobs, move |e| {
                    episode(e, n, demos, retries, replans, objects.clone())
                })
                .await?;
                let mut row = GoalRow {
                    length: n,
                    replans,
                    episodes: cfg.episodes,
                    success: 0,
                    unsolvable: 0,
                    step_failed: 0,
                    plans: 0,
                    wrong_instance: 0,
                };
                for (ok, outcome, plans, wrong) in per_seed {
                    row.wrong_instance += wrong as u64;
                    row.success += ok as u64;
                    row.unsolvable += matches!(outcome, GoalOutcome::Unsolvable) as u64;
                    row.step_failed += matches!(outcome, GoalOutcome::StepFailed { .. }) as u64;
                    row.plans += plans as u64;
                }
                on_row(&row);
                rows.push(row);
            }
        }
        Ok(rows)
    })
}

async fn episode(
    e: u64,
    n: usize,
    demos: u64,
    retries: u32,
    replans: u32,
    objects: Option<Vec<String>>,
) -> Result<(bool, GoalOutcome, u32, usize)> {
    let seeds: Vec<u64> = (0..demos).map(|d| e * 1000 + d).collect();
    let (domain, _) = learn_domain_on(&seeds, n, objects.as_deref())?;
    let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
    s.set_actions(n);
    if let Some(o) = &objects {
        s.set_objects(o)?;
    }
    let other = s.generate(e * 1000 + 999)?;
    let goal = grasp_sim_robot::episode::final_places_of(&other.truth);
    let bank =
        crate::par::episode_bank(grasp_sim::OutcomeModel::default(), BANK_SEED, e, false).await?;
    let url = format!("ws://{}", bank.local_addr());
    let result = grasp_sim_robot::episode::reach_goal_on(
        &domain,
        &goal,
        &shuffled_start_of(e, goal.len()),
        grasp_sim::WorldConfig::default(),
        e ^ 0x600D,
        &url,
        grasp_orchestrator::RunConfig {
            retries,
            ..Default::default()
        },
        replans,
    )
    .await;
    bank.shutdown().await?;
    let g = result?;
    Ok((
        g.success,
        g.result.outcome,
        g.result.plans,
        g.wrong_instance,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_start_is_a_function_of_the_episode() {
        assert_eq!(shuffled_start(7), shuffled_start(7));
        let all: std::collections::HashSet<_> = (0..50).map(shuffled_start).collect();
        assert!(all.len() > 10, "starts vary: {}", all.len());
        for e in 0..50 {
            let four = shuffled_start_of(e, 4);
            assert_eq!(
                &four[..3],
                &shuffled_start(e)[..],
                "the first three as before"
            );
            for p in [Place::Left, Place::Right, Place::Inside] {
                assert!(four.iter().filter(|&&q| q == p).count() <= 3);
            }
        }
    }
}
