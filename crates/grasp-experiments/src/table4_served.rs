//! Table IV through the served path: each episode's learned task is served by
//! `grasp serve` (`grasp_serve::task_policy` on the openpi wire) and driven by the
//! simulated table as a robot-side client (`grasp_sim_robot::robot`), with the same
//! demonstrations, detector seeds and skill-outcome seeds as [`crate::table4`], so
//! the two tables compare the in-process orchestrator with the served one.

use crate::error::{Error, Result};
use crate::table4::{
    learn_episode, run_rows, EpisodeFigures, EpisodeSpec, Table4Config, BANK_SEED,
};
use grasp_openpi::{Server, ServerConfig};
use grasp_serve::{task_policy, ServeConfig, Task};
use std::net::SocketAddr;
use std::sync::Arc;

/// One row of the served table: [`crate::table4::Table4Row`] with its `requests`
/// counted; the instance audit (`wrong_instance`, `targeted`) and `failures` stay
/// empty, since the robot sees only what the wire says.
pub type ServedRow = crate::table4::Table4Row;

/// Runs every (length, retries) row through `grasp serve`, in that order, on the
/// table of `cfg.objects`; `on_row` hears each row as it is done.
///
/// # Errors
///
/// [`Error`] of the first episode that fails: its simulation, learning, bank, `grasp
/// serve` or the robot ([`Error::Robot`]).
pub fn run_served(
    cfg: &Table4Config,
    on_row: &mut dyn FnMut(&ServedRow),
) -> Result<Vec<ServedRow>> {
    run_rows(cfg, episode, on_row)
}

/// One served episode: the same demonstration and learning as `table4`'s, served by
/// `grasp serve` and driven by the simulated table as its robot.
async fn episode(spec: EpisodeSpec) -> Result<EpisodeFigures> {
    let learned = learn_episode(&spec)?;
    let skills =
        crate::par::episode_bank(spec.outcomes.clone(), BANK_SEED, spec.seed, spec.never_done)
            .await?;
    let run = grasp_orchestrator::RunConfig {
        retries: spec.retries,
        ..Default::default()
    };
    let objects: Vec<String> = learned.goal.iter().map(|(c, _)| c.clone()).collect();
    let e = serve_and_drive(
        learned.actions,
        &format!("ws://{}", skills.local_addr()),
        run,
        spec.seed ^ 0xABCD,
        &objects,
        Some(&learned.goal),
    )
    .await;
    skills.shutdown().await?;
    let e = e?;
    Ok(EpisodeFigures {
        actions_right: learned.actions_right,
        task_success: e.task_success == Some(true),
        skill_calls: e.skill_calls() as u64,
        requests: e.requests as u64,
        ..EpisodeFigures::default()
    })
}

/// The served path of one task, in this process: `actions` served by `grasp serve`
/// (`task_policy` on a loopback port, its skills at `bank_url`) and driven to its end by
/// the simulated table of `objects` as the robot (detector seed `robot_seed`); `goal`,
/// the demonstration's end, scores the episode. `grasp demo --served` and the served
/// Table IV run through here.
///
/// # Errors
///
/// [`Error::BankStart`] / [`Error::BankStop`] when a server does not start or stop,
/// [`Error::Robot`] when the served episode fails.
pub async fn serve_and_drive(
    actions: Vec<grasp_orchestrator::TaskAction>,
    bank_url: &str,
    run: grasp_orchestrator::RunConfig,
    robot_seed: u64,
    objects: &[String],
    goal: Option<&[(String, grasp_sim::Place)]>,
) -> Result<grasp_sim_robot::robot::ServedEpisode> {
    let cfg = ServeConfig {
        task: Task::Actions(actions),
        bank_url: bank_url.to_owned(),
        bank_api_key: None,
        run,
        fps: 30.0,
        horizon: grasp_sim_robot::backend::HORIZON,
        classes: Vec::new(),
        observation_keys: vec!["state".into(), "sim".into()],
        max_task_seconds: 3600.0,
    };
    let policy = task_policy(cfg)
        .await
        .map_err(|e| Error::BankStart(Box::new(e)))?;
    let served = Server::bind(
        Arc::new(policy),
        ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            ..ServerConfig::default()
        },
    )
    .await
    .map_err(|e| Error::BankStart(Box::new(e)))?
    .spawn();
    let e = grasp_sim_robot::robot::drive_on(
        &format!("ws://{}", served.local_addr()),
        None,
        grasp_sim::WorldConfig::default(),
        robot_seed,
        objects,
        goal,
    )
    .await;
    served.shutdown().await?;
    Ok(e?)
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
            never_done: false,
            stall_seconds: 3.0,
        };
        let local = crate::table4::run(&cfg, &mut |_| {}).unwrap();
        let served = run_served(&cfg, &mut |_| {}).unwrap();
        assert_eq!(served[0].task_success, local[0].task_success);
        assert_eq!(served[0].skill_calls, local[0].skill_calls);
        assert!(served[0].requests > 0);
    }

    #[test]
    fn both_tables_run_on_the_table_of_objects() {
        // Two knives: the served episodes learn the 4-object demonstrations and the
        // robot sets the 4-object table, as the in-process ones, and agree with them.
        let cfg = |objects: Option<Vec<String>>| Table4Config {
            episodes: 2,
            lengths: vec![2],
            retries: vec![0],
            jobs: 2,
            perfect_skills: false,
            objects,
            never_done: false,
            stall_seconds: 3.0,
        };
        let two_knives: Vec<String> = ["fork", "knife", "knife", "spoon"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let four = cfg(Some(two_knives.clone()));
        let local = crate::table4::run(&four, &mut |_| {}).unwrap();
        let served = run_served(&four, &mut |_| {}).unwrap();
        assert_eq!(served[0].task_success, local[0].task_success);
        assert_eq!(served[0].skill_calls, local[0].skill_calls);
        assert_eq!(served[0].actions_right, local[0].actions_right);
        // The episodes' demonstrations are those of the 4-object table.
        for seed in 0..2 {
            let spec = |objects| EpisodeSpec {
                seed,
                length: 2,
                retries: 0,
                outcomes: grasp_sim::OutcomeModel::perfect(),
                objects,
                never_done: false,
                stall_seconds: 3.0,
            };
            let l = learn_episode(&spec(Some(two_knives.clone()))).unwrap();
            let classes: Vec<&str> = l.goal.iter().map(|(c, _)| c.as_str()).collect();
            assert_eq!(classes, ["fork", "knife", "knife", "spoon"]);
            assert_eq!(learn_episode(&spec(None)).unwrap().goal.len(), 3);
        }
    }
}
