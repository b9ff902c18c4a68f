//! `grasp plan`: plan with a learned (or any STRIPS + typing) domain.

use crate::{BadInput, ExitWith};
use anyhow::{anyhow, Result};
use grasp_plan::{PlanError, PlanOptions, Strategy};
use std::path::PathBuf;
use std::time::Duration;

/// Find a plan for a PDDL problem with a PDDL domain (the subset grasp writes: STRIPS,
/// typing, negative preconditions).
///
/// The plan goes to standard output (or --out) as one `(action arg ...)` per line and a
/// `; cost = N (unit cost)` line: the format VAL's Validate reads. Exit codes follow Fast
/// Downward: 0 a plan, 11 the problem is provably unsolvable, 12 a search limit was reached,
/// 2 invalid input (the message names the file, line and column).
#[derive(clap::Args)]
pub struct Args {
    /// The domain file.
    #[arg(long)]
    pub domain: PathBuf,
    /// The problem file.
    #[arg(long)]
    pub problem: PathBuf,
    /// Write the plan to this file instead of standard output.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Shortest plan (A* with h_max): slower, for small problems.
    #[arg(long)]
    pub optimal: bool,
    /// Stop searching after this many seconds (exit 12).
    #[arg(long, default_value_t = grasp_plan::DEFAULT_TIME_LIMIT.as_secs_f64())]
    pub time_limit: f64,
    /// Stop searching after expanding this many states (exit 12); bounds the memory the search takes.
    #[arg(long, default_value_t = grasp_plan::DEFAULT_MAX_EXPANSIONS)]
    pub max_expansions: u64,
}

pub fn run(a: Args) -> Result<()> {
    let domain = grasp_plan::read_domain(&a.domain).map_err(|e| BadInput(anyhow!("{e}")))?;
    let problem = grasp_plan::read_problem(&a.problem).map_err(|e| BadInput(anyhow!("{e}")))?;
    if problem.domain != domain.name {
        return Err(BadInput(anyhow!(
            "{}: the problem is for domain `{}`, but {} defines domain `{}`",
            a.problem.display(),
            problem.domain,
            a.domain.display(),
            domain.name
        ))
        .into());
    }
    let mut opts = if a.optimal {
        PlanOptions::optimal()
    } else {
        PlanOptions::default()
    };
    let t = a.time_limit;
    if !(t.is_finite() && t > 0.0 && t <= 1e9) {
        return Err(BadInput(anyhow!(
            "--time-limit {t}: expected a positive number of seconds"
        ))
        .into());
    }
    opts.time_limit = Some(Duration::from_secs_f64(t));
    opts.max_expansions = Some(a.max_expansions);
    if a.optimal {
        opts.strategy = Strategy::Optimal;
    }
    match grasp_plan::plan(&domain, &problem, &opts) {
        Ok(sol) => {
            for w in &sol.warnings.0 {
                eprintln!("warning: {w}");
            }
            let text = sol.plan.to_string();
            match &a.out {
                None => print!("{text}"),
                Some(p) => {
                    let w = |w: &mut dyn std::io::Write| w.write_all(text.as_bytes());
                    crate::write_file(p, &w)?;
                }
            }
            eprintln!(
                "plan of {} steps ({} states expanded, {:.1} ms)",
                sol.plan.len(),
                sol.stats.expanded,
                (sol.stats.ground_time + sol.stats.search_time).as_secs_f64() * 1e3
            );
            Ok(())
        }
        Err(PlanError::Invalid(d)) => Err(BadInput(anyhow!("{d}")).into()),
        Err(e @ PlanError::Unsolvable { .. }) => Err(ExitWith(11, anyhow!("{e}")).into()),
        Err(e @ PlanError::LimitReached { .. }) => Err(ExitWith(12, anyhow!("{e}")).into()),
        // The command sets no cancel flag.
        Err(e @ PlanError::Cancelled { .. }) => Err(anyhow!("{e}")),
    }
}
