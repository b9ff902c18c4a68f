//! `grasp run`: Phase II, reproduce learned actions with a policy bank.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_openpi::{Client, ClientConfig};
use grasp_orchestrator::{ActionOutcome, ActionResult, Orchestrator, TaskAction};
use grasp_sim::{GroundTruth, NoiseConfig, Place, WorldConfig};
use grasp_sim_robot::episode::final_places;
use grasp_sim_robot::SimEnv;
use std::io::BufRead;
use std::path::PathBuf;

/// What to reproduce, and how hard to try: the flags `grasp run` and `grasp serve` share.
#[derive(clap::Args)]
pub struct TaskArgs {
    /// Actions: report.json of `grasp learn`, or a JSON Lines action stream (`grasp learn
    /// --actions-jsonl`); `grasp run` reads - as standard input, reproducing actions as they come.
    #[arg(long, required_unless_present = "goal")]
    pub actions: Option<PathBuf>,
    /// Goal mode: a PDDL problem whose goal to reach (objects matched by class); plans from the
    /// live scene with --domain, executes the plan through the skills, replans when a step fails.
    #[arg(long, requires = "domain", conflicts_with = "actions")]
    pub goal: Option<PathBuf>,
    /// The learned domain for --goal.
    #[arg(long)]
    pub domain: Option<PathBuf>,
    /// Goal mode: plans after the first when a step fails.
    #[arg(long, default_value_t = 3)]
    pub replans: u32,
    /// Extra attempts of an action whose effects are missing (0 = the paper's orchestrator).
    #[arg(long, default_value_t = 2)]
    pub retries: u32,
    /// Perception parameters of the live scene graph, a TOML file in the layout of `grasp learn
    /// --print-config` (tracking, QSR, agent classes, theta). Default: those `grasp learn`
    /// recorded in the report.json of --actions (so the robot's scene is perceived as the
    /// demonstration was), else the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A skill run ends as stalled when the scene has not changed for this many seconds of robot
    /// time (no refined relation changed, no agent moved more than a few pixels).
    #[arg(long, default_value_t = 3.0)]
    pub stall_seconds: f64,
}

impl TaskArgs {
    /// The orchestrator's parameters: --retries, --stall-seconds, and the perception of
    /// [`TaskArgs::perception`].
    pub fn run_config(&self) -> Result<grasp_orchestrator::RunConfig> {
        if !(self.stall_seconds.is_finite()
            && self.stall_seconds > 0.0
            && self.stall_seconds <= grasp_bank::bounds::MAX_SECONDS)
        {
            return Err(BadInput(anyhow!(
                "--stall-seconds {}: must be a positive number of seconds, at most a day",
                self.stall_seconds
            ))
            .into());
        }
        Ok(grasp_orchestrator::RunConfig {
            retries: self.retries,
            stall_seconds: self.stall_seconds,
            perception: self.perception()?,
            ..grasp_orchestrator::RunConfig::default()
        })
    }

    /// The live scene graph's perception: --config, else what `grasp learn` recorded in
    /// the report of --actions (`extra.config`), else the defaults.
    pub fn perception(&self) -> Result<grasp_orchestrator::LearnConfig> {
        if let Some(p) = &self.config {
            let text = std::fs::read_to_string(p)
                .map_err(|e| BadInput(anyhow!("--config {}: {e}", p.display())))?;
            return Ok(toml::from_str(&text)
                .map_err(|e| BadInput(anyhow!("--config {}: {e}", p.display())))?);
        }
        match &self.actions {
            Some(path) if path.as_os_str() != "-" => recorded_config(path),
            _ => Ok(grasp_orchestrator::LearnConfig::default()),
        }
    }

    /// The task to serve, read whole: the actions of the file, or the goal with its
    /// domain (`grasp serve`).
    pub fn serve_task(&self) -> Result<grasp_serve::Task> {
        Ok(match (&self.goal, &self.domain, &self.actions) {
            (Some(goal), Some(domain), _) => grasp_serve::Task::Goal {
                domain: grasp_plan::read_domain(domain)
                    .map_err(|e| BadInput(anyhow!("{e}")))?
                    .into(),
                goal: goal_places_of(goal)?,
                replans: self.replans,
            },
            (None, _, Some(actions)) => grasp_serve::Task::Actions(read_actions(actions)?),
            _ => unreachable!("clap requires --actions, or --goal with --domain"),
        })
    }
}

/// Reproduce learned actions, one by one, with the skills of a policy bank.
///
/// Each action is mapped to skills by their signatures (a move of the knife from below the
/// plate to its right becomes pick_knife then place_right). Its preconditions are checked
/// on the live continuous scene graph, built from the environment's perception with the
/// Phase I stack; an action whose preconditions fail is skipped (the paper's behaviour).
/// Each skill runs until its effects hold on the live graph, the policy says done (the registry's
/// `until` says which may end it), the scene stops changing for --stall-seconds, or its time
/// limit in the robot's time; then its effects are checked, and the action is attempted again up
/// to --retries times.
///
/// --actions takes a report.json of `grasp learn`, or a JSON Lines stream of actions
/// (`grasp learn --actions-jsonl`), read as it grows: with `-` the actions are reproduced
/// while `grasp learn` is still reading the demonstration (open-ended imitation).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub task: TaskArgs,
    /// The policy bank (`grasp bank serve`), an openpi-compatible websocket URL.
    #[arg(long, default_value = "ws://127.0.0.1:8000")]
    pub bank: String,
    /// Key for the bank, when it requires one.
    #[arg(long, env = "GRASP_BANK_API_KEY")]
    pub api_key: Option<String>,
    /// Environment: sim (the simulated dinner table).
    #[arg(long, default_value = "sim")]
    pub env: String,
    /// Seed of the simulated world's perception noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A perfect simulated detector.
    #[arg(long)]
    pub no_noise: bool,
    /// Ground truth of the demonstration (truth.json of `grasp sim`): report whether the task ended as demonstrated.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Write the results (per action and skill: attempts, outcome, durations) here as JSON.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
}

pub fn print_result(r: &ActionResult) {
    let calls: Vec<String> = r
        .calls
        .iter()
        .map(|c| {
            format!(
                "{}{}",
                c.skill,
                if c.effects_seen { " ok" } else { " failed" }
            )
        })
        .collect();
    // Robot time: control steps at 30 Hz (the simulator runs far faster than that).
    let steps: usize = r.calls.iter().map(|c| c.steps).sum();
    println!(
        "  {:>2}. {}\n      {} [{}] ({} attempt{}, {:.1} s of robot time)",
        r.index + 1,
        r.action,
        r.outcome,
        calls.join(", "),
        r.attempts,
        if r.attempts == 1 { "" } else { "s" },
        steps as f64 / 30.0
    );
}

/// Prints the binding warnings after the first `printed` (to standard error) and
/// returns how many there are.
pub fn print_warnings(w: &[grasp_orchestrator::BindingWarning], printed: usize) -> usize {
    for w in w.iter().skip(printed) {
        eprintln!("warning: {w}");
    }
    w.len()
}

pub fn run(a: Args) -> Result<()> {
    if a.env != "sim" {
        return Err(BadInput(anyhow!("--env {}: the built-in environment is sim; a real robot implements grasp_orchestrator::Environment", a.env)).into());
    }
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
    if let Some(out) = &a.out {
        check_out(out)?;
    }
    let mut world = WorldConfig::default();
    if a.no_noise {
        world.noise = NoiseConfig::none();
    }
    if let Some(goal) = &a.task.goal {
        return run_goal(&a, goal, world, goal_places_of(goal)?);
    }
    let actions = a
        .task
        .actions
        .clone()
        .expect("clap requires --actions without --goal");
    let label = actions.display().to_string();
    // A file is read and checked whole before any robot time is spent; standard
    // input is a stream, reproduced as it grows.
    let preloaded = if actions.as_os_str() == "-" {
        None
    } else {
        Some(read_actions(&actions)?)
    };
    let input: Box<dyn BufRead> = Box::new(std::io::BufReader::new(std::io::stdin()));
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let results = rt.block_on(async {
        let mut o = orchestrator(&a, world).await?;
        println!(
            "Phase II: {} in the bank at {}",
            crate::count(o.skills().len(), "skill"),
            a.bank
        );
        let mut results = Vec::new();
        let mut warned = 0;
        if let Some(actions) = preloaded {
            o.check_bindings(&actions);
            warned = print_warnings(o.warnings(), warned);
            for (index, act) in actions.iter().enumerate() {
                let r = o.run_action(index, act).await;
                warned = print_warnings(o.warnings(), warned);
                print_result(&r);
                results.push(r);
            }
            let places = o.env().world.places();
            return Ok::<_, anyhow::Error>((results, places, o.steps()));
        }
        let next = |lines: &mut dyn Iterator<Item = std::io::Result<String>>,
                    index: usize|
         -> Result<Option<Vec<TaskAction>>> {
            // One JSON document per line (an action stream), or a whole report.
            #[allow(clippy::while_let_on_iterator)] // `lines` is unsized: no by_ref
            while let Some(line) = lines.next() {
                let line = line?;
                if line.trim().is_empty() {
                    continue;
                }
                return Ok(Some(TaskAction::from_json(&line).map_err(|e| {
                    BadInput(anyhow!("{label}: action {}: {e}", index + 1))
                })?));
            }
            Ok(None)
        };
        // A pretty-printed report spans many lines: read it whole.
        let mut lines: Box<dyn Iterator<Item = std::io::Result<String>>> = Box::new(input.lines());
        let mut first = String::new();
        let mut pending: Vec<String> = Vec::new();
        let mut report: Option<Vec<TaskAction>> = None;
        for l in lines.by_ref() {
            let l = l?;
            if l.trim().is_empty() {
                continue;
            }
            first = l;
            break;
        }
        if first.trim() == "{" {
            pending.push(first);
            for l in lines.by_ref() {
                pending.push(l?);
            }
            // Parsed once and read as a value: no text between.
            let v: serde_json::Value = serde_json::from_str(&pending.join("\n"))
                .map_err(|e| BadInput(anyhow!("{label}: {e}")))?;
            report = Some(
                TaskAction::from_value(v)
                    .map_err(|e| BadInput(anyhow!("{label}: action 1: {e}")))?,
            );
            lines = Box::new(std::iter::empty());
        } else if !first.is_empty() {
            lines = Box::new(std::iter::once(Ok(first)).chain(lines));
        }
        let mut index = 0;
        while let Some(actions) = match report.take() {
            Some(actions) => Some(actions),
            None => next(&mut *lines, index)?,
        } {
            o.check_bindings(&actions);
            warned = print_warnings(o.warnings(), warned);
            for act in actions {
                let r = o.run_action(index, &act).await;
                warned = print_warnings(o.warnings(), warned);
                print_result(&r);
                results.push(r);
                index += 1;
            }
        }
        let places = o.env().world.places();
        Ok::<_, anyhow::Error>((results, places, o.steps()))
    })?;
    let (results, places, steps) = results;
    let done = results
        .iter()
        .filter(|r| r.outcome == ActionOutcome::Done)
        .count();
    let success = goal.map(|g| places.iter().zip(g).all(|((_, p), g)| *p == Some(g)));
    println!(
        "{done}/{} actions done, {} skill calls, {steps} control steps ({:.1} s at 30 Hz); objects end: {}",
        results.len(),
        results.iter().map(|r| r.calls.len()).sum::<usize>(),
        steps as f64 / 30.0,
        grasp_sim::dinner::describe_places(&places)
    );
    if let Some(s) = success {
        println!(
            "task {}",
            if s {
                "succeeded: every object where the demonstration left it"
            } else {
                "failed: the end differs from the demonstration"
            }
        );
    }
    if let Some(out) = &a.out {
        let text =
            grasp_domain::RunResults::new(results.iter().collect(), Some(places), steps, success)
                .to_json()?;
        let w = |w: &mut dyn std::io::Write| w.write_all(text.as_bytes());
        crate::write_file(out, &w)?;
        println!("wrote {}", out.display());
    }
    // The exit code says whether the reproduction went through: every action done
    // and, with --truth, the task ended as demonstrated.
    let failed = results.len() - done;
    if success == Some(false) {
        return Err(crate::ExitWith(
            1,
            anyhow!("the task failed: the end differs from the demonstration"),
        )
        .into());
    }
    if failed > 0 {
        return Err(
            crate::ExitWith(1, anyhow!("{failed} of {} actions not done", results.len())).into(),
        );
    }
    Ok(())
}

/// The actions of a file: a report (pretty or on one line), or an action stream
/// (one JSON line per action), every version checked.
pub(crate) fn read_actions(path: &std::path::Path) -> Result<Vec<TaskAction>> {
    let label = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| BadInput(anyhow!("{label}: {e}")))?;
    let text = text.trim_start_matches('\u{feff}');
    if serde_json::from_str::<serde::de::IgnoredAny>(text).is_ok() {
        return TaskAction::from_json(text).map_err(|e| BadInput(anyhow!("{label}: {e}")).into());
    }
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        out.extend(
            TaskAction::from_json(line)
                .map_err(|e| BadInput(anyhow!("{label}: line {}: {e}", i + 1)))?,
        );
    }
    Ok(out)
}

/// The perception parameters a report.json records under `extra.config`; the defaults
/// for an action stream or a report without them.
fn recorded_config(path: &std::path::Path) -> Result<grasp_orchestrator::LearnConfig> {
    let label = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| BadInput(anyhow!("{label}: {e}")))?;
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text.trim_start_matches('\u{feff}'))
    else {
        return Ok(grasp_orchestrator::LearnConfig::default());
    };
    match v.pointer("/extra/config") {
        None | Some(serde_json::Value::Null) => Ok(grasp_orchestrator::LearnConfig::default()),
        Some(c) => Ok(serde_json::from_value(c.clone()).map_err(|e| {
            BadInput(anyhow!(
                "{label}: extra.config (the perception parameters grasp learn recorded): {e}; give --config to set them"
            ))
        })?),
    }
}

/// Refuses an --out that cannot be written before any robot time is spent.
fn check_out(out: &std::path::Path) -> Result<()> {
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    if !dir.is_dir() {
        return Err(BadInput(anyhow!(
            "--out {}: folder {} does not exist",
            out.display(),
            dir.display()
        ))
        .into());
    }
    if out.is_dir() {
        return Err(BadInput(anyhow!("--out {}: is a folder, not a file", out.display())).into());
    }
    Ok(())
}

/// The simulated table, the bank's client and the orchestrator over them.
async fn orchestrator(a: &Args, world: WorldConfig) -> Result<Orchestrator<SimEnv>> {
    let env = SimEnv::new(world, a.seed, [Place::Loading; 3]).map_err(|e| anyhow!("{e}"))?;
    let client = Client::connect(
        &a.bank,
        ClientConfig {
            api_key: a.api_key.clone(),
            ..ClientConfig::default()
        },
    )
    .await
    .with_context(|| format!("connecting to the policy bank at {}", a.bank))?;
    Ok(Orchestrator::new(env, client, a.task.run_config()?).await?)
}

/// The goal's atoms, read from a problem file.
pub(crate) fn goal_places_of(
    goal: &std::path::Path,
) -> Result<Vec<grasp_orchestrator::goal::GoalAtom>> {
    let p = grasp_plan::read_problem(goal).map_err(|e| BadInput(anyhow!("{e}")))?;
    let atoms = grasp_orchestrator::goal::goal_instances(&p);
    if atoms.is_empty() {
        return Err(BadInput(anyhow!(
            "{}: the goal names no relation between typed objects",
            goal.display()
        ))
        .into());
    }
    Ok(atoms)
}

fn run_goal(
    a: &Args,
    goal: &std::path::Path,
    world: WorldConfig,
    atoms: Vec<grasp_orchestrator::goal::GoalAtom>,
) -> Result<()> {
    if let Some(out) = &a.out {
        check_out(out)?;
    }
    let dpath = a
        .task
        .domain
        .as_ref()
        .expect("clap requires --domain with --goal");
    let domain = grasp_plan::read_domain(dpath).map_err(|e| BadInput(anyhow!("{e}")))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (r, places) = rt.block_on(async {
        let mut o = orchestrator(a, world).await?;
        println!(
            "Goal mode: reaching the goal of {} with {} ({} in the bank)",
            goal.display(),
            dpath.display(),
            crate::count(o.skills().len(), "skill")
        );
        let r =
            grasp_orchestrator::goal::run_goal_instances(&mut o, &domain, &atoms, a.task.replans)
                .await;
        Ok::<_, anyhow::Error>((r, o.env().world.places()))
    })?;
    for s in &r.steps {
        print_result(s);
    }
    println!(
        "{} after {} plan(s), {} steps; objects end: {}",
        r.outcome,
        r.plans,
        r.steps.len(),
        grasp_sim::dinner::describe_places(&places)
    );
    if let Some(out) = &a.out {
        let text =
            serde_json::to_string_pretty(&serde_json::json!({"goal": r, "places": places}))? + "\n";
        let w = |w: &mut dyn std::io::Write| w.write_all(text.as_bytes());
        crate::write_file(out, &w)?;
    }
    if r.outcome == grasp_orchestrator::goal::GoalOutcome::Reached {
        Ok(())
    } else {
        Err(crate::ExitWith(1, anyhow!("the goal was not reached: {}", r.outcome)).into())
    }
}
