//! `grasp sim`: write a simulated demonstration and its ground truth to files.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_core::files::write_all_atomic;
use grasp_sim::{NoiseConfig, ScenarioConfig};
use std::path::PathBuf;

/// Write a simulated demonstration (native JSONL frames, detections without ids) and its
/// ground truth (true actions with frame spans, true relations per frame) into a folder.
///
/// dinner: the paper's real-world scenario (a hand places fork, knife and spoon left of,
/// right of or inside a plate; detections only, relations come from QSR).
/// kitchen: people move objects between table, shelf, sink and counter; frames carry full
/// predicate distributions as a scene-graph model gives.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder: frames.jsonl and truth.json.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Scenario name.
    #[arg(long, default_value = "dinner")]
    pub scenario: String,
    /// Number of pick-and-places, 1 to 6.
    #[arg(long, default_value_t = 3)]
    pub actions: usize,
    /// Random seed (same seed, same demonstration).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A perfect detector (no jitter, misses, false positives or confusions).
    #[arg(long)]
    pub no_noise: bool,
    /// dinner: the table's movable objects, left to right, comma-separated: 1 to 4 of fork, knife, spoon, a class possibly twice (`fork,knife,knife,spoon`: two knives, ids 4 and 5) [default: fork,knife,spoon].
    #[arg(long, value_delimiter = ',')]
    pub objects: Option<Vec<String>>,
    /// Full scenario configuration as JSON (`{"scenario": "dinner", "actions": 4, "noise": {...}}`); overrides --scenario and --actions.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn scenario_of(
    name: &str,
    actions: usize,
    config: Option<&PathBuf>,
    no_noise: bool,
) -> Result<ScenarioConfig> {
    let mut s = match config {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text).map_err(|e| BadInput(anyhow!("{}: {e}", p.display())))?
        }
        None => {
            let mut s = ScenarioConfig::from_name(name).ok_or_else(|| {
                BadInput(anyhow!(
                    "--scenario {name}: expected one of {}",
                    ScenarioConfig::NAMES.join(", ")
                ))
            })?;
            s.set_actions(actions);
            s
        }
    };
    if no_noise {
        *s.noise_mut() = NoiseConfig::none();
    }
    Ok(s)
}

/// Applies `--objects` to a scenario.
pub fn with_objects(s: &mut ScenarioConfig, objects: Option<&Vec<String>>) -> Result<()> {
    if let Some(o) = objects {
        s.set_objects(o)
            .map_err(|e| BadInput(anyhow!("--objects: {e}")))?;
    }
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let mut s = scenario_of(&a.scenario, a.actions, a.config.as_ref(), a.no_noise)?;
    with_objects(&mut s, a.objects.as_ref())?;
    let demo = s.generate(a.seed).map_err(|e| BadInput(anyhow!("{e}")))?;
    let frames = |w: &mut dyn std::io::Write| demo.write_frames(w);
    let truth =
        |w: &mut dyn std::io::Write| demo.write_truth(&mut *w).map_err(std::io::Error::from);
    write_all_atomic(&a.out, &[("frames.jsonl", &frames), ("truth.json", &truth)])
        .with_context(|| format!("writing into {}", a.out.display()))?;
    println!(
        "{} frames, {}:",
        demo.frames.len(),
        crate::count(demo.truth.actions.len(), "true action")
    );
    for (i, t) in demo.truth.actions.iter().enumerate() {
        println!(
            "  {:>2}. {}  [frames {}-{}]",
            i + 1,
            t.description,
            t.holding[0],
            t.holding[1]
        );
    }
    println!("wrote {0}/frames.jsonl and {0}/truth.json", a.out.display());
    Ok(())
}
