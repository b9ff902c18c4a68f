//! `grasp bench`: measurements that compare against a baseline run in the same
//! process, printed as tables. Speed is measured here, never asserted in tests. The
//! drivers are in `grasp-experiments`; this file parses the flags and prints the rows.

use anyhow::{bail, Result};
use grasp_experiments::{goal, models, reach, stats::wilson, stream, sweep, table4};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(clap::Subcommand)]
pub enum What {
    /// `grasp learn` end to end on a long synthetic stream and a short one: wall time and peak memory of each, and the time of the reader alone on the same file (the parse floor).
    Stream(StreamArgs),
    /// Phase I on simulated demonstrations: precision, recall and action accuracy per task length (and --noise levels).
    Sweep(SweepArgs),
    /// Phase II in simulation, the paper's Table IV: action accuracy and task success for 2/4/6 skills, retries off and on.
    Table4(Table4Args),
    /// Goal-based imitation: reach another demonstration's end from a shuffled start by planning, with and without replanning.
    Goal(GoalArgs),
    /// Domains learned from 1, 3, 10 simulated demonstrations scored against the true dinner-table domain.
    Models(ModelsArgs),
    /// Goals one demonstration never showed: random arrangements of its moved objects, planned from its start with the domain learned from it, each plan checked on the true table; generalized schemas beside the paper's.
    Reach(ReachArgs),
}

#[derive(clap::Args)]
pub struct StreamArgs {
    /// Frames of the long stream [default: 73,800 = 41 minutes at 30 fps, the paper's average DAHLIA video].
    #[arg(long, default_value_t = 73_800)]
    pub frames: u64,
    /// Frames of the short stream it is compared with.
    #[arg(long, default_value_t = 300)]
    pub short: u64,
    /// Objects in the scene (one person, a table, a shelf, the rest items).
    #[arg(long, default_value_t = 20)]
    pub objects: usize,
    /// Folder for the generated streams and outputs [default: a temporary folder, removed after].
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Stream(s) => stream(s),
        What::Sweep(s) => sweep(s),
        What::Table4(s) => table4(s),
        What::Goal(s) => goal_bench(s),
        What::Models(s) => models_bench(s),
        What::Reach(s) => reach_bench(s),
    }
}

fn stream(a: StreamArgs) -> Result<()> {
    if a.objects < 4 {
        bail!(
            "--objects {}: need at least 4 (person, table, shelf, one item)",
            a.objects
        );
    }
    println!(
        "grasp learn end to end (parse, graphs, Algorithm 1, outputs), {} objects, ids given",
        a.objects
    );
    println!(
        "{:>10} {:>12} {:>10} {:>12} {:>14} {:>10} {:>10} {:>11}",
        "frames",
        "input MiB",
        "seconds",
        "us/frame",
        "peak RSS MiB",
        "parse s",
        "read s",
        "learn/parse"
    );
    let mut rows = Vec::new();
    for n in [a.short, a.frames] {
        // one stream at a time, so each row prints as soon as it is measured
        let cfg = stream::StreamConfig {
            frames: vec![n],
            objects: a.objects,
            dir: a.dir.clone(),
            exe: std::env::current_exe()?,
        };
        let row = stream::run(&cfg, &|msg| eprintln!("{msg}"))?.remove(0);
        println!(
            "{n:>10} {:>12.1} {:>10.2} {:>12.1} {:>14.1} {:>10.2} {:>10.3} {:>11.2}   ({} actions)",
            row.input_mib,
            row.measure.seconds,
            row.us_per_frame(),
            row.measure.peak_rss_kib as f64 / 1024.0,
            row.floor.parse_s,
            row.floor.read_s,
            row.measure.seconds / row.floor.parse_s,
            row.actions
        );
        rows.push(row);
    }
    let (s, l) = (&rows[0], &rows[1]);
    println!(
        "peak memory long/short: {:.3}; time per frame long/short: {:.2}",
        l.measure.peak_rss_kib as f64 / s.measure.peak_rss_kib as f64,
        (l.measure.seconds / a.frames as f64) / (s.measure.seconds / a.short as f64)
    );
    println!(
        "long stream: grasp learn {:.0} MB/s end to end, {:.2}x the reader alone ({:.0} MB/s, \
         parse floor measured in this run on the same file; reading it without parsing: {:.0} MB/s)",
        l.input_mib * 1.048576 / l.measure.seconds,
        l.measure.seconds / l.floor.parse_s,
        l.input_mib * 1.048576 / l.floor.parse_s,
        l.input_mib * 1.048576 / l.floor.read_s
    );
    Ok(())
}

/// Phase I on simulated demonstrations: precision, recall and action accuracy per
/// task length, then the noise levels at which they break.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// Scenario: dinner (detections + QSR) or kitchen (scene-graph distributions).
    #[arg(long, default_value = "dinner")]
    pub scenario: String,
    /// Seeds per task length.
    #[arg(long, default_value_t = 50)]
    pub seeds: u64,
    /// Task lengths (pick-and-places), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5,6")]
    pub lengths: Vec<usize>,
    /// Also scale each kind of noise up until precision or recall fall below 0.9.
    #[arg(long)]
    pub noise: bool,
    /// Task length used by the noise sweep.
    #[arg(long, default_value_t = 4)]
    pub noise_length: usize,
    /// Phase I parameters (TOML, as `grasp learn --print-config` prints).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Worker threads [default: the number of cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print the true and learned actions of every demonstration that is not all right.
    #[arg(long, short)]
    pub verbose: bool,
}

/// Prints, on stderr, the true and learned actions of each demonstration not all right.
fn print_misses(scored: &sweep::Scored) {
    for m in &scored.misses {
        let mut msg = format!(
            "seed {}: tp {} fp {} fn {}\n",
            m.seed, m.score.tp, m.score.fp, m.score.fn_
        );
        for (i, t) in m.truth.iter().enumerate() {
            msg += &format!("  true    {i}: {t}\n");
        }
        for (start, end, k) in &m.learned {
            msg += &format!("  learned {start}-{end}: {k}\n");
        }
        eprint!("{msg}");
    }
}

fn sweep(a: SweepArgs) -> Result<()> {
    let base = grasp_sim::ScenarioConfig::from_name(&a.scenario).ok_or_else(|| {
        crate::BadInput(anyhow::anyhow!(
            "--scenario {}: expected one of {:?}",
            a.scenario,
            grasp_sim::ScenarioConfig::NAMES
        ))
    })?;
    let learn = match &a.config {
        Some(p) => toml::from_str(&std::fs::read_to_string(p)?)
            .map_err(|e| crate::BadInput(anyhow::anyhow!("{}: {e}", p.display())))?,
        None => grasp_learn::LearnConfig::default(),
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let cfg = sweep::SweepConfig {
        scenario: base,
        seeds: a.seeds,
        learn,
        jobs,
    };
    // Table IV of the paper: action accuracy for 2 / 4 / 6 pick-and-places (real robot, 10 runs).
    let paper = |n: usize| {
        table4::paper_row(n).map_or("-".to_owned(), |p| format!("{:.1}", p.action_accuracy))
    };
    println!(
        "scenario {}, {} seeds per length, default noise",
        a.scenario, a.seeds
    );
    println!(
        "{:>7} {:>6} {:>5} {:>5} {:>10} {:>8} {:>10} {:>13}",
        "length", "TP", "FP", "FN", "precision", "recall", "accuracy", "paper acc."
    );
    let started = Instant::now();
    for &n in &a.lengths {
        let row = sweep::length(&cfg, n)?;
        if a.verbose {
            print_misses(&row.scored);
        }
        let t = &row.scored.tally;
        println!(
            "{n:>7} {:>6} {:>5} {:>5} {:>10.3} {:>8.3} {:>10.3} {:>13}",
            t.tp,
            t.fp,
            t.fn_,
            t.precision(),
            t.recall(),
            t.action_accuracy(),
            paper(n)
        );
    }
    eprintln!("({:.1} s)", started.elapsed().as_secs_f64());
    if a.noise {
        noise_sweep(&cfg, &a)?;
    }
    Ok(())
}

/// Scales one kind of noise at a time (the rest at default) until precision or
/// recall fall below 0.9, and prints each level's figures.
fn noise_sweep(cfg: &sweep::SweepConfig, a: &SweepArgs) -> Result<()> {
    println!(
        "\nnoise sweep at length {}, {} seeds per level (one kind scaled, the rest default)",
        a.noise_length, a.seeds
    );
    println!(
        "{:>26} {:>9} {:>10} {:>8} {:>10}",
        "noise", "level", "precision", "recall", "accuracy"
    );
    for knob in &sweep::KNOBS {
        let k = sweep::noise_knob(cfg, knob, a.noise_length)?;
        let name = k.name;
        for l in &k.levels {
            if a.verbose {
                print_misses(&l.scored);
            }
            let t = &l.scored.tally;
            println!(
                "{name:>26} {:>9.4} {:>10.3} {:>8.3} {:>10.3}",
                l.level,
                t.precision(),
                t.recall(),
                t.action_accuracy()
            );
        }
        match k.broke_at {
            Some(l) => println!("{name:>26} -> precision or recall below 0.9 at {l}"),
            None => println!("{name:>26} -> still at least 0.9 at {}", k.max_level),
        }
    }
    Ok(())
}

/// Table IV again through `grasp serve` and the simulated table as its robot.
fn table4_served(cfg: &table4::Table4Config) -> Result<()> {
    println!(
        "Through grasp serve (the simulated table as a robot-side client on the openpi wire):"
    );
    println!(
        "{:>7} {:>8} {:>22} {:>11} {:>16}",
        "skills", "retries", "task success [95% CI]", "skill calls", "requests/episode"
    );
    let started = Instant::now();
    grasp_experiments::table4_served::run_served(cfg, &mut |r| {
        let (slo, shi) = wilson(r.task_success, r.episodes);
        println!(
            "{:>7} {:>8} {:>8.3} [{slo:.2}, {shi:.2}] {:>11.1} {:>16.1}",
            r.length,
            r.retries,
            r.success_rate(),
            r.calls_per_episode(),
            r.requests as f64 / r.episodes as f64
        );
    })?;
    eprintln!("({:.1} s)", started.elapsed().as_secs_f64());
    Ok(())
}

/// Phase II in simulation (the paper's Table IV): learn a demonstration, reproduce it
/// through a policy bank with the paper's skill success rates, with retries off and on.
#[derive(clap::Args)]
pub struct Table4Args {
    /// Episodes per task length.
    #[arg(long, default_value_t = 200)]
    pub episodes: u64,
    /// Task lengths (pick-and-places; the paper's "skills"), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "2,4,6")]
    pub lengths: Vec<usize>,
    /// Retry settings to compare, comma-separated (0 is the paper's orchestrator).
    #[arg(long, value_delimiter = ',', default_value = "0,2")]
    pub retries: Vec<u32>,
    /// Concurrent episodes.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Every skill always works (isolates perception and orchestration).
    #[arg(long)]
    pub perfect_skills: bool,
    /// Print the outcome of every action of the episodes whose task failed.
    #[arg(long, short)]
    pub verbose: bool,
    /// Also run every episode through `grasp serve` driven by the simulated table as a
    /// robot-side client, and print that table next to the in-process one.
    #[arg(long)]
    pub served: bool,
    /// The table's movable objects, left to right, comma-separated: 1 to 4 of fork, knife, spoon, a class possibly twice (`fork,knife,knife,spoon`) [default: fork,knife,spoon]. Adds a column: actions executed on the wrong instance, of the actions run.
    #[arg(long, value_delimiter = ',')]
    pub objects: Option<Vec<String>>,
    /// The simulated skills never say done, as VLA policies (SmolVLA, pi0, ACT) do not:
    /// once their motion is over they hold still, and the orchestrator must end each
    /// run on its effects (or a stall, or the time limit). Compare with the table
    /// without it: task success and robot time per episode.
    #[arg(long)]
    pub never_done: bool,
    /// A skill run ends as stalled when the scene has not changed for this many seconds of robot
    /// time (as `grasp run --stall-seconds`).
    #[arg(long, default_value_t = 3.0)]
    pub stall_seconds: f64,
}

/// `--objects`, checked.
fn objects_arg(o: &Option<Vec<String>>) -> Result<Option<Vec<String>>> {
    o.as_ref()
        .map(|v| {
            grasp_sim::dinner::check_objects(v)
                .map_err(|e| crate::BadInput(anyhow::anyhow!("--objects: {e}")).into())
        })
        .transpose()
}

fn table4(a: Table4Args) -> Result<()> {
    let paper = |n: usize| match table4::paper_row(n) {
        Some(p) => (
            format!("{:.1}", p.action_accuracy),
            format!("{:.1}", p.task_success),
            format!("{:.1}", p.full_ft),
        ),
        None => ("-".to_owned(), "-".to_owned(), "-".to_owned()),
    };
    let cfg = table4::Table4Config {
        episodes: a.episodes,
        lengths: a.lengths.clone(),
        retries: a.retries.clone(),
        jobs: a.jobs,
        perfect_skills: a.perfect_skills,
        objects: objects_arg(&a.objects)?,
        never_done: a.never_done,
        stall_seconds: a.stall_seconds,
    };
    if !(a.stall_seconds.is_finite() && a.stall_seconds > 0.0 && a.stall_seconds <= 86_400.0) {
        return Err(crate::BadInput(anyhow::anyhow!(
            "--stall-seconds {}: must be a positive number of seconds, at most a day",
            a.stall_seconds
        ))
        .into());
    }
    println!("Phase II in simulation: {} episodes per row, skill success pick knife 0.8 / fork 0.6 / spoon 0.7, place 1.0", a.episodes);
    if a.never_done {
        println!("skills never say done: each run ends on its effects, a stall or its time limit");
    }
    if let Some(o) = &cfg.objects {
        println!("objects on the table: {}", o.join(", "));
    }
    let wrong_head = if cfg.objects.is_some() {
        format!(" {:>17}", "wrong instance")
    } else {
        String::new()
    };
    println!(
        "{:>7} {:>8} {:>22} {:>22} {:>11} {:>10} {:>22} {:>10} {:>11} {:>8}{wrong_head}",
        "skills",
        "retries",
        "action acc. [95% CI]",
        "task success [95% CI]",
        "skill calls",
        "robot s",
        "ended eff/pol/out/stl",
        "paper acc",
        "paper succ",
        "full FT"
    );
    let started = Instant::now();
    table4::run(&cfg, &mut |r| {
        let (n, retries) = (r.length, r.retries);
        if a.verbose {
            for f in &r.failures {
                let mut msg = format!(
                    "seed {}, {n} skills, retries {retries}: ends {:?}\n",
                    f.seed, f.places
                );
                for x in &f.actions {
                    let calls: Vec<String> = x
                        .calls
                        .iter()
                        .map(|c| format!("{}{}", c.skill, if c.effects_seen { "+" } else { "-" }))
                        .collect();
                    msg += &format!(
                        "  {} -> {} after {} attempts [{}]\n",
                        x.action,
                        x.outcome,
                        x.attempts,
                        calls.join(" ")
                    );
                }
                eprint!("{msg}");
            }
        }
        let (alo, ahi) = wilson(r.actions_right, r.episodes);
        let (slo, shi) = wilson(r.task_success, r.episodes);
        let (pa, ps, pf) = paper(n);
        let wrong = if cfg.objects.is_some() {
            format!(" {:>8} of {:>5}", r.wrong_instance, r.targeted)
        } else {
            String::new()
        };
        let e = r.ended;
        let ended = format!("{}/{}/{}/{}", e.effects, e.policy, e.timeout, e.stalled);
        println!(
            "{n:>7} {retries:>8} {:>8.3} [{alo:.2}, {ahi:.2}] {:>8.3} [{slo:.2}, {shi:.2}] {:>11.1} {:>10.1} {ended:>22} {pa:>10} {ps:>11} {pf:>8}{wrong}",
            r.action_accuracy(),
            r.success_rate(),
            r.calls_per_episode(),
            r.robot_seconds_per_episode()
        );
    })?;
    eprintln!("({:.1} s)", started.elapsed().as_secs_f64());
    if a.served {
        table4_served(&cfg)?;
    }
    Ok(())
}

/// Goal-based imitation in simulation: learn the domain from demonstrations, then reach
/// the end configuration of a different demonstration from a shuffled start by planning,
/// with and without replanning.
#[derive(clap::Args)]
pub struct GoalArgs {
    /// Episodes per task length.
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    /// Pick-and-places of the demonstrations learned from, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "2,3,4,5,6")]
    pub lengths: Vec<usize>,
    /// Demonstrations learned from (merged SAM-style when more than one).
    #[arg(long, default_value_t = 1)]
    pub demos: u64,
    /// Replanning limits to compare, comma-separated (0: execute the first plan only).
    #[arg(long, value_delimiter = ',', default_value = "0,3")]
    pub replans: Vec<u32>,
    /// Retries of a failed action before replanning (0: a failed step replans at once).
    #[arg(long, default_value_t = 0)]
    pub retries: u32,
    /// Concurrent episodes.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// The table's movable objects, left to right, comma-separated: 1 to 4 of fork, knife, spoon, a class possibly twice (`fork,knife,knife,spoon`) [default: fork,knife,spoon]. Each object is its own goal object; adds a column: plan steps executed on the wrong instance.
    #[arg(long, value_delimiter = ',')]
    pub objects: Option<Vec<String>>,
}

fn goal_bench(a: GoalArgs) -> Result<()> {
    let cfg = goal::GoalConfig {
        episodes: a.episodes,
        lengths: a.lengths.clone(),
        demos: a.demos,
        replans: a.replans.clone(),
        retries: a.retries,
        jobs: a.jobs,
        objects: objects_arg(&a.objects)?,
    };
    println!(
        "Goal-based imitation in simulation: domain learned from {} demonstration(s), goal = the end of another demonstration, start shuffled; {} episodes per row, paper's skill rates, {} retries per action",
        a.demos, a.episodes, a.retries
    );
    if let Some(o) = &cfg.objects {
        println!("objects on the table: {}", o.join(", "));
    }
    let wrong_head = if cfg.objects.is_some() {
        format!(" {:>15}", "wrong instance")
    } else {
        String::new()
    };
    println!(
        "{:>7} {:>8} {:>22} {:>12} {:>14} {:>10}{wrong_head}",
        "length", "replans", "success [95% CI]", "unsolvable", "step failed", "plans"
    );
    goal::run(&cfg, &mut |r| {
        let (lo, hi) = wilson(r.success, r.episodes);
        let wrong = if cfg.objects.is_some() {
            format!(" {:>15}", r.wrong_instance)
        } else {
            String::new()
        };
        println!(
            "{:>7} {:>8} {:>8.3} [{lo:.2}, {hi:.2}] {:>12.3} {:>14.3} {:>10.2}{wrong}",
            r.length,
            r.replans,
            r.rate(r.success),
            r.rate(r.unsolvable),
            r.rate(r.step_failed),
            r.rate(r.plans)
        );
    })?;
    println!(
        "unsolvable: the learned domain has no plan from the shuffled start to the goal. One demonstration allows only the moves it implies (its schemas, lifted by kind), so a short one reaches few goals: longer demonstrations and --demos N (merged) reach more. step failed: a skill failed at the paper's rates and the replans, if any, ran out. plans: plans made per episode."
    );
    Ok(())
}

/// Action-model scores of domains learned from several demonstrations against the
/// simulator's true domain: grasp's (Phase I on the noisy frames, SAM-style merging) and,
/// on the same demonstrations, n-sam's SAM learner (PyPI `n-sam`) given the simulator's
/// true states and action labels.
///
/// Per number of demonstrations and learner: one row per part (literal level, as `grasp
/// eval --reference`), then a `moves` row: the pick-and-place transitions the learned domain
/// allows against the table's 27 true ones (TP, FP, FN, precision, recall, F1 of the
/// counts pooled over the runs). Fails when the Python has no n-sam.
#[derive(clap::Args)]
pub struct ModelsArgs {
    /// Numbers of demonstrations, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,3,10")]
    pub demos: Vec<u64>,
    /// Pick-and-places per demonstration.
    #[arg(long, default_value_t = 4)]
    pub length: usize,
    /// Repetitions (different demonstrations) per row; counts are pooled.
    #[arg(long, default_value_t = 20)]
    pub runs: u64,
    /// The Python with n-sam installed [default: $GRASP_PYTHON, else .venv/bin/python in the working directory or a folder above the grasp binary, as
    /// scripts/setup-python builds it].
    #[arg(long)]
    pub python: Option<PathBuf>,
    /// SAM's action labels: `reference` (one action per destination over `?o - movable`,
    /// as the true domain lifts them) or `class` (one per object class and destination).
    #[arg(long, default_value = "reference", value_parser = ["reference", "class"])]
    pub sam_labels: String,
}

/// `.venv/bin/python` (what scripts/setup-python builds) in the working directory, else
/// in a folder above the running binary (the checkout of `target/release/grasp`).
fn checkout_venv() -> Option<PathBuf> {
    let venv = |dir: &std::path::Path| dir.join(".venv/bin/python");
    let cwd = std::env::current_dir().ok().map(|d| venv(&d));
    let exe = std::env::current_exe().ok();
    let above = exe
        .iter()
        .flat_map(|e| e.ancestors().skip(1))
        .map(venv)
        .collect::<Vec<_>>();
    cwd.into_iter().chain(above).find(|p| p.is_file())
}

fn models_bench(a: ModelsArgs) -> Result<()> {
    let python = a
        .python
        .clone()
        .or_else(|| std::env::var_os("GRASP_PYTHON").map(PathBuf::from))
        .or_else(checkout_venv)
        .ok_or_else(|| {
            crate::BadInput(anyhow::anyhow!(
                "grasp bench models needs a Python with n-sam: no .venv/bin/python in the working directory or a folder above the grasp binary; pass --python PATH or set GRASP_PYTHON (scripts/setup-python builds .venv in the checkout)"
            ))
        })?;
    let sam_labels = match a.sam_labels.as_str() {
        "class" => grasp_experiments::sam::Labels::Class,
        _ => grasp_experiments::sam::Labels::Reference,
    };
    let cfg = models::ModelsConfig {
        demos: a.demos.clone(),
        length: a.length,
        runs: a.runs,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        python,
        sam_labels,
    };
    println!("learned dinner-table domains ({} pick-and-places per demonstration, {} runs pooled) against the true domain: grasp from the noisy frames, SAM (n-sam, labels: {}) from the true states and actions", a.length, a.runs, sam_labels.name());
    println!(
        "{:>6} {:>8} {:>8} {:>6} {:>6} {:>6} {:>10} {:>8} {:>10} {:>8}",
        "demos", "learner", "part", "TP", "FP", "FN", "micro P", "micro R", "macro P", "macro R"
    );
    for &n in &a.demos {
        let row = models::group(&cfg, n)?;
        for (name, l) in [("grasp", &row.grasp), ("sam", &row.sam)] {
            for p in &l.parts {
                println!(
                    "{n:>6} {name:>8} {:>8} {:>6} {:>6} {:>6} {:>10.3} {:>8.3} {:>10.3} {:>8.3}",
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
            let t = &l.transitions;
            println!(
                "{n:>6} {name:>8} {:>8} {:>6} {:>6} {:>6} {:>10.3} {:>8.3}   F1 {:.3}",
                "moves", t.tp, t.fp, t.fn_, t.precision, t.recall, t.f1
            );
        }
    }
    Ok(())
}

/// How far one demonstration reaches: for each seed, one dinner-table demonstration is
/// learned; goals are random arrangements of the objects it moved, each at a place where it
/// put something, planned from its start with grasp's planner; every plan is executed on
/// the table's true dynamics (each step a real pick-and-place, the learned state equal to
/// the true one, the goal reached). Rows for the default generalized schemas and for the
/// paper's class-level lifting (`grasp learn --paper` without its slack 0), in one run.
#[derive(clap::Args)]
pub struct ReachArgs {
    /// Pick-and-places of the demonstrations, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "4,6")]
    pub lengths: Vec<usize>,
    /// Demonstrations per length (seeds 1 to N).
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Random goals per demonstration.
    #[arg(long, default_value_t = 20)]
    pub goals: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
}

fn reach_bench(a: ReachArgs) -> Result<()> {
    println!(
        "Goals from one demonstration: {} demonstrations per length, {} random arrangements each, planned from the demonstration's start, each plan run on the true table",
        a.seeds, a.goals
    );
    println!(
        "{:<26} {:>7} {:>7} {:>22} {:>8} {:>11} {:>7}",
        "schemas", "length", "goals", "valid plans [95% CI]", "solved", "unsolvable", "limit"
    );
    for (label, model) in [
        ("generalized (default)", grasp_learn::ModelConfig::default()),
        ("class-level (--paper)", grasp_learn::ModelConfig::paper()),
    ] {
        let cfg = reach::ReachConfig {
            lengths: a.lengths.clone(),
            seeds: a.seeds,
            goals: a.goals,
            model,
            jobs: a.jobs,
        };
        for r in reach::run(&cfg)? {
            let (lo, hi) = wilson(r.valid, r.goals);
            println!(
                "{label:<26} {:>7} {:>7} {:>8.3} [{lo:.2}, {hi:.2}] {:>8.3} {:>11.3} {:>7.3}",
                r.length,
                r.goals,
                r.rate(r.valid),
                r.rate(r.solved),
                r.rate(r.unsolvable),
                r.rate(r.limit)
            );
        }
    }
    Ok(())
}
