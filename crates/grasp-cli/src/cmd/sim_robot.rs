//! `grasp sim-robot`: the simulated table as a robot-side client of `grasp serve`.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_openpi::Value;
use grasp_sim::{GroundTruth, NoiseConfig, WorldConfig};
use grasp_sim_robot::episode::final_places;
use grasp_sim_robot::robot::{drive, ServedEpisode};
use std::path::PathBuf;

/// Drive `grasp serve` with the simulated dinner table, as a robot would.
///
/// Each episode starts a fresh table (objects in their loading slots) and runs one task:
/// every request carries the robot's state, the simulator's `sim` entry (for --sim skills)
/// and the frames its simulated detector saw since the last reply (`grasp/frames`); every
/// chunk is executed row by row, an empty chunk with `grasp.hold = n` holds still for n
/// steps, and `done: true` ends the episode. Exit 1 when an action was not done or, with
/// --truth, the table ended otherwise than the demonstration.
#[derive(clap::Args)]
pub struct Args {
    /// The `grasp serve` to drive.
    #[arg(long, default_value = "ws://127.0.0.1:8000")]
    pub server: String,
    /// Key for the server, when it requires one.
    #[arg(long, env = "GRASP_SERVE_API_KEY")]
    pub api_key: Option<String>,
    /// Episodes, one task each (detector seeds --seed, --seed + 1, ...).
    #[arg(long, default_value_t = 1)]
    pub episodes: u64,
    /// Seed of the first episode's detector noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A perfect simulated detector.
    #[arg(long)]
    pub no_noise: bool,
    /// Ground truth of the demonstration (truth.json of `grasp sim`): report whether each
    /// episode ended as demonstrated.
    #[arg(long)]
    pub truth: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let goal = match &a.truth {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let t: GroundTruth = serde_json::from_str(&text)
                .map_err(|e| BadInput(anyhow!("{}: {e}", p.display())))?;
            Some(final_places(&t))
        }
        None => None,
    };
    let mut world = WorldConfig::default();
    if a.no_noise {
        world.noise = NoiseConfig::none();
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let mut failed = 0;
    for i in 0..a.episodes {
        let seed = a.seed + i;
        let e = rt
            .block_on(drive(
                &a.server,
                a.api_key.clone(),
                world.clone(),
                seed,
                goal,
            ))
            .with_context(|| format!("episode {} (seed {seed})", i + 1))?;
        println!(
            "episode {} (seed {seed}): {} requests, {} control steps ({:.1} s at 30 Hz)",
            i + 1,
            e.requests,
            e.steps,
            e.steps as f64 / 30.0
        );
        let not_done = print_results(&e);
        if not_done > 0 || e.task_success == Some(false) {
            failed += 1;
        }
    }
    if failed > 0 {
        return Err(crate::ExitWith(
            1,
            anyhow!(
                "{failed} of {} episodes not completed as demonstrated",
                a.episodes
            ),
        )
        .into());
    }
    Ok(())
}

/// Prints each action's result of a served task and how the table ended; returns how
/// many actions were not done.
pub fn print_results(e: &ServedEpisode) -> usize {
    let results = e
        .grasp
        .get("results")
        .and_then(Value::as_array)
        .map(<[Value]>::to_vec)
        .unwrap_or_default();
    for r in &results {
        let s = |k: &str| r.get(k).and_then(Value::as_str).unwrap_or("").to_owned();
        let skills: Vec<String> = r
            .get("skills")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .map(|c| {
                        let ok = c.get("effects_seen").and_then(Value::as_bool) == Some(true);
                        format!(
                            "{}{}",
                            c.get("skill").and_then(Value::as_str).unwrap_or("?"),
                            if ok { " ok" } else { " failed" }
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        println!(
            "  {:>2}. {}\n      {} [{}]",
            r.get("index").and_then(Value::as_i64).unwrap_or(0) + 1,
            s("action"),
            s("message"),
            skills.join(", ")
        );
    }
    let not_done = e.outcomes().iter().filter(|o| *o != "done").count();
    let places: Vec<String> = e
        .places
        .iter()
        .map(|(o, p)| format!("{o} {}", p.map_or("held", |p| p.as_str())))
        .collect();
    println!(
        "  {}/{} actions done; objects end {}{}",
        results.len() - not_done,
        results.len(),
        places.join(", "),
        match e.task_success {
            Some(true) => "; task succeeded",
            Some(false) => "; task failed: the end differs from the demonstration",
            None => "",
        }
    );
    not_done
}
