//! Table IV through the served path: each episode's learned task is served by
//! `grasp serve` (`grasp_serve::task_bank` on the openpi wire) and driven by the
//! simulated table as a robot-side client (`grasp_sim_robot::robot`), with the same
//! demonstrations, detector seeds and skill-outcome seeds as [`crate::table4`], so
//! the two tables compare the in-process orchestrator with the served one.

use crate::error::{Error, Result};
use crate::pipeline::learn_frames;
use crate::table4::{Table4Config, BANK_SEED};
use grasp_bank::{Server, ServerConfig};
use grasp_serve::{task_bank, ServeConfig, Task};
use serde::Serialize;
use std::net::SocketAddr;
use std::sync::Arc;

/// One row of the served table: a task length with one retry setting.
#[derive(Debug, Clone, Serialize)]
pub struct ServedRow {
    /// Pick-and-places of the task.
    pub length: usize,
    /// Retries per action.
    pub retries: u32,
    /// Episodes run.
    pub episodes: u64,
    /// Episodes that left every object where the demonstration did.
    pub task_success: u64,
    /// Skill runs over all episodes, from the served results.
    pub skill_calls: u64,
    /// Robot requests over all episodes.
    pub requests: u64,
}

impl ServedRow {
    /// Share of episodes whose task succeeded.
    pub fn success_rate(&self) -> f64 {
        self.task_success as f64 / self.episodes as f64
    }
    /// Skill calls per episode.
    pub fn calls_per_episode(&self) -> f64 {
        self.skill_calls as f64 / self.episodes as f64
    }
}

/// Runs every (length, retries) row through `grasp serve`, in that order; `on_row`
/// hears each row as it is done.
pub fn run_served(
    cfg: &Table4Config,
    on_row: &mut dyn FnMut(&ServedRow),
) -> Result<Vec<ServedRow>> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(cfg.jobs.max(1))
        .enable_all()
        .build()?;
    rt.block_on(async {
        let outcomes = if cfg.perfect_skills {
            grasp_sim::OutcomeModel::perfect()
        } else {
            grasp_sim::OutcomeModel::default()
        };
        let mut rows = Vec::new();
        for &n in &cfg.lengths {
            for &retries in &cfg.retries {
                let outcomes = outcomes.clone();
                let per_seed =
                    crate::par::map_seeds_async(0..cfg.episodes, cfg.jobs, move |seed| {
                        episode(seed, n, retries, outcomes.clone())
                    })
                    .await?;
                let mut row = ServedRow {
                    length: n,
                    retries,
                    episodes: cfg.episodes,
                    task_success: 0,
                    skill_calls: 0,
                    requests: 0,
                };
                for (ok, calls, requests) in per_seed {
                    row.task_success += ok as u64;
                    row.skill_calls += calls;
                    row.requests += requests;
                }
                on_row(&row);
                rows.push(row);
            }
        }
        Ok(rows)
    })
}

/// One served episode: (task success, skill calls, requests).
async fn episode(
    seed: u64,
    n: usize,
    retries: u32,
    outcomes: grasp_sim::OutcomeModel,
) -> Result<(bool, u64, u64)> {
    // The same demonstration and learning as `table4`'s episode.
    let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
    s.set_actions(n);
    let demo = s.generate(seed)?;
    let mut vocab = demo.vocab.clone();
    let learned = learn_frames(
        demo.frames.iter().cloned(),
        &mut vocab,
        &grasp_learn::LearnConfig::default(),
        &grasp_core::LayerTable::default_table(),
    )?;
    let model = grasp_learn::ActionModel::build(&learned, &vocab, "dinner");
    let actions =
        grasp_run::TaskAction::from_report(&model.report(&vocab, serde_json::Value::Null));
    let skills = crate::par::episode_bank(outcomes, BANK_SEED, seed).await?;
    let any = SocketAddr::from(([127, 0, 0, 1], 0));
    let cfg = ServeConfig {
        task: Task::Actions(actions),
        bank_url: format!("ws://{}", skills.local_addr()),
        bank_api_key: None,
        run: grasp_run::RunConfig {
            retries,
            ..Default::default()
        },
        fps: 30.0,
        horizon: grasp_sim_robot::backend::HORIZON,
        classes: Vec::new(),
        observation_keys: vec!["state".into(), "sim".into()],
        max_task_seconds: 3600.0,
    };
    let bank = task_bank(cfg)
        .await
        .map_err(|e| Error::BankStart(Box::new(e)))?;
    let served = Server::bind(
        Arc::new(bank),
        ServerConfig {
            addr: any,
            ..ServerConfig::default()
        },
    )
    .await
    .map_err(|e| Error::BankStart(Box::new(e)))?
    .spawn();
    let e = grasp_sim_robot::robot::drive(
        &format!("ws://{}", served.local_addr()),
        None,
        grasp_sim::WorldConfig::default(),
        seed ^ 0xABCD,
        Some(grasp_sim_robot::episode::final_places(&demo.truth)),
    )
    .await;
    served.shutdown().await?;
    skills.shutdown().await?;
    let e = e?;
    Ok((
        e.task_success == Some(true),
        e.skill_calls() as u64,
        e.requests as u64,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_served_table_matches_the_in_process_one_episode_by_episode() {
        // Same seeds everywhere: the served orchestrator sees the same frames (through
        // the native JSON text) and draws the same skill outcomes, so the counts agree.
        let cfg = Table4Config {
            episodes: 3,
            lengths: vec![2],
            retries: vec![0],
            jobs: 2,
            perfect_skills: false,
            objects: None,
        };
        let local = crate::table4::run(&cfg, &mut |_| {}).unwrap();
        let served = run_served(&cfg, &mut |_| {}).unwrap();
        assert_eq!(served[0].task_success, local[0].task_success);
        assert_eq!(served[0].skill_calls, local[0].skill_calls);
        assert!(served[0].requests > 0);
    }
}
