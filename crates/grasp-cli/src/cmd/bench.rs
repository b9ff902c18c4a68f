//! `grasp bench`: measurements that compare against a baseline run in the same
//! process, printed as tables. Speed is measured here, never asserted in tests.

use anyhow::{bail, Context, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(clap::Subcommand)]
pub enum What {
    /// `grasp learn` end to end on a long synthetic stream and a short one: wall time and peak memory of each.
    Stream(StreamArgs),
    /// Phase I on simulated demonstrations: precision, recall and action accuracy per task length (and --noise levels).
    Sweep(SweepArgs),
    /// Phase II in simulation, the paper's Table IV: action accuracy and task success for 2/4/6 skills, retries off and on.
    Table4(Table4Args),
    /// Goal-based imitation: reach another demonstration's end from a shuffled start by planning, with and without replanning.
    Goal(GoalArgs),
    /// Domains learned from 1, 3, 10 simulated demonstrations scored against the true dinner-table domain.
    Models(ModelsArgs),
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
    }
}

/// Writes a synthetic demonstration with ids: a person moves one item every 5 s
/// between the table and the shelf (held 50 frames), every item always detected,
/// one relation per item, so the frames look like a REACT ONNX stream.
pub fn write_stream(path: &Path, frames: u64, objects: usize) -> Result<()> {
    if objects < 4 {
        bail!("--objects {objects}: need at least 4 (person, table, shelf, one item)");
    }
    let mut w = BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    writeln!(
        w,
        r#"{{"header": {{"source": "grasp bench", "fps": 30, "agent_classes": ["person"]}}}}"#
    )?;
    let items = objects - 3;
    // item i is on the shelf when odd moves happened to it
    let mut on_shelf = vec![false; items];
    let mut line = String::with_capacity(4096);
    for k in 0..frames {
        let cycle = k / 150;
        let phase = k % 150;
        let moving = (cycle as usize) % items;
        let held = (40..90).contains(&phase);
        if phase == 90 {
            on_shelf[moving] = !on_shelf[moving];
        }
        line.clear();
        line.push_str(&format!(r#"{{"frame": {k}, "objects": [{{"id": 1, "label": "person", "box": [10, 40, 120, 400], "score": 0.95}}, {{"id": 2, "label": "table", "box": [150, 300, 600, 360], "score": 0.9}}, {{"id": 3, "label": "shelf", "box": [150, 40, 600, 70], "score": 0.9}}"#));
        for (i, &shelf) in on_shelf.iter().enumerate() {
            let x = 160.0 + (i as f64) * 400.0 / items as f64;
            let y = if held && i == moving {
                180.0
            } else if shelf {
                20.0
            } else {
                270.0
            };
            let j = ((k * 31 + i as u64 * 17) % 7) as f64 * 0.3;
            line.push_str(&format!(r#", {{"id": {}, "label": "item{}", "box": [{:.1}, {:.1}, {:.1}, {:.1}], "score": 0.8}}"#, i + 4, i % 5, x + j, y + j, x + 15.0 + j, y + 30.0 + j));
        }
        line.push_str(
            r#"], "relations": [{"subject": 2, "object": 3, "predicate": "near", "score": 0.6}"#,
        );
        for (i, &shelf) in on_shelf.iter().enumerate() {
            if held && i == moving {
                line.push_str(&format!(
                    r#", {{"subject": 1, "object": {}, "predicate": "holding", "score": 0.7}}"#,
                    i + 4
                ));
            } else {
                let on = if shelf { 3 } else { 2 };
                line.push_str(&format!(
                    r#", {{"subject": {}, "object": {on}, "predicate": "on", "score": 0.8}}"#,
                    i + 4
                ));
            }
        }
        line.push_str("]}\n");
        w.write_all(line.as_bytes())?;
    }
    w.flush()?;
    Ok(())
}

/// Runs a command and returns (wall seconds, peak resident memory in KiB) from
/// `wait4`'s resource usage of that one child.
fn measure(cmd: &mut Command) -> Result<(f64, i64)> {
    let start = Instant::now();
    let child = cmd.spawn().context("starting grasp learn")?;
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: plain libc call with valid pointers; the child is ours and not yet waited.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let secs = start.elapsed().as_secs_f64();
    if r != pid {
        bail!("wait4 failed: {}", std::io::Error::last_os_error());
    }
    if !(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0) {
        bail!("grasp learn failed (status {status})");
    }
    Ok((secs, usage.ru_maxrss))
}

fn stream(a: StreamArgs) -> Result<()> {
    let tmp;
    let dir = match &a.dir {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            d.clone()
        }
        None => {
            tmp = tempdir()?;
            tmp.0.clone()
        }
    };
    let exe = std::env::current_exe()?;
    println!(
        "grasp learn end to end (parse, graphs, Algorithm 1, outputs), {} objects, ids given",
        a.objects
    );
    println!(
        "{:>10} {:>12} {:>10} {:>12} {:>14}",
        "frames", "input MiB", "seconds", "us/frame", "peak RSS MiB"
    );
    let mut rows = Vec::new();
    for n in [a.short, a.frames] {
        let input = dir.join(format!("stream-{n}.jsonl"));
        eprintln!("writing {} ({n} frames)...", input.display());
        write_stream(&input, n, a.objects)?;
        let size = std::fs::metadata(&input)?.len() as f64 / (1 << 20) as f64;
        let out = dir.join(format!("out-{n}"));
        let (secs, rss) = measure(
            Command::new(&exe)
                .arg("learn")
                .arg(&input)
                .arg("--out")
                .arg(&out)
                .arg("--quiet"),
        )?;
        let report =
            grasp_domain::Report::from_json(&std::fs::read_to_string(out.join("report.json"))?)?;
        let actions = report.actions.len();
        println!(
            "{n:>10} {size:>12.1} {secs:>10.2} {:>12.1} {:>14.1}   ({actions} actions)",
            secs * 1e6 / n as f64,
            rss as f64 / 1024.0
        );
        rows.push((secs, rss));
    }
    let (s, l) = (rows[0], rows[1]);
    println!(
        "peak memory long/short: {:.3}; time per frame long/short: {:.2}",
        l.1 as f64 / s.1 as f64,
        (l.0 / a.frames as f64) / (s.0 / a.short as f64)
    );
    Ok(())
}

/// A temporary folder removed on drop.
struct TempDir(PathBuf);
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
fn tempdir() -> Result<TempDir> {
    let p = std::env::temp_dir().join(format!("grasp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&p)?;
    Ok(TempDir(p))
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

/// Scores `seeds` demonstrations of `scenario`, on `jobs` threads.
pub fn score_scenario(
    scenario: &grasp_sim::ScenarioConfig,
    seeds: std::ops::Range<u64>,
    config: &grasp_learn::LearnConfig,
    jobs: usize,
    verbose: bool,
) -> Result<grasp_sim::Tally> {
    let table = grasp_core::LayerTable::default_table();
    let next = std::sync::atomic::AtomicU64::new(seeds.start);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| -> Result<()> {
        let workers: Vec<_> = (0..jobs.max(1))
            .map(|_| {
                s.spawn(|| -> Result<()> {
                    loop {
                        let seed = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if seed >= seeds.end {
                            return Ok(());
                        }
                        let demo = scenario.generate(seed)?;
                        let truth = demo.truth_keys();
                        let mut vocab = demo.vocab.clone();
                        let learned =
                            crate::pipeline::learn_frames(demo.frames, &mut vocab, config, &table)?;
                        let keys = crate::pipeline::action_keys(&learned, &vocab);
                        let score = grasp_sim::score_demo(&keys, &truth);
                        if verbose && !score.all_right {
                            let mut msg = format!(
                                "seed {seed}: tp {} fp {} fn {}\n",
                                score.tp, score.fp, score.fn_
                            );
                            for (i, t) in truth.iter().enumerate() {
                                msg += &format!("  true    {i}: {t}\n");
                            }
                            for (k, a) in keys.iter().zip(&learned.actions) {
                                msg +=
                                    &format!("  learned {}-{}: {k}\n", a.start_frame, a.end_frame);
                            }
                            eprint!("{msg}");
                        }
                        results.lock().unwrap().push(score);
                    }
                })
            })
            .collect();
        for w in workers {
            w.join().expect("worker panicked")?;
        }
        Ok(())
    })?;
    let mut t = grasp_sim::Tally::default();
    for r in results.into_inner().unwrap() {
        t.add(&r);
    }
    Ok(t)
}

fn sweep(a: SweepArgs) -> Result<()> {
    let base = grasp_sim::ScenarioConfig::from_name(&a.scenario).ok_or_else(|| {
        crate::BadInput(anyhow::anyhow!(
            "--scenario {}: expected one of {:?}",
            a.scenario,
            grasp_sim::ScenarioConfig::NAMES
        ))
    })?;
    let config = match &a.config {
        Some(p) => toml::from_str(&std::fs::read_to_string(p)?)
            .map_err(|e| crate::BadInput(anyhow::anyhow!("{}: {e}", p.display())))?,
        None => grasp_learn::LearnConfig::default(),
    };
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // Table IV of the paper: action accuracy for 2 / 4 / 6 pick-and-places (real robot, 10 runs).
    let paper = |n: usize| match n {
        2 | 4 => "1.0",
        6 => "0.9",
        _ => "-",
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
        let mut s = base.clone();
        s.set_actions(n);
        let t = score_scenario(&s, 0..a.seeds, &config, jobs, a.verbose)?;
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
        noise_sweep(&base, &a, &config, jobs)?;
    }
    Ok(())
}

/// Scales one kind of noise at a time (the rest at default) until precision or
/// recall fall below 0.9, and prints each level's figures.
fn noise_sweep(
    base: &grasp_sim::ScenarioConfig,
    a: &SweepArgs,
    config: &grasp_learn::LearnConfig,
    jobs: usize,
) -> Result<()> {
    type Knob = (&'static str, fn(&mut grasp_sim::NoiseConfig, f64), f64);
    let knobs: [Knob; 5] = [
        ("jitter px (+2% of size)", |n, x| n.jitter_px = x, 1.5),
        ("miss probability", |n, x| n.miss_prob = x, 0.03),
        (
            "occlusion starts / frame",
            |n, x| n.occlusion_prob = x,
            0.003,
        ),
        (
            "false positives / frame",
            |n, x| n.false_positive_rate = x,
            0.05,
        ),
        (
            "fork/spoon confusion",
            |n, x| {
                for c in &mut n.confusions {
                    c.prob = x;
                }
            },
            0.02,
        ),
    ];
    println!(
        "\nnoise sweep at length {}, {} seeds per level (one kind scaled, the rest default)",
        a.noise_length, a.seeds
    );
    println!(
        "{:>26} {:>9} {:>10} {:>8} {:>10}",
        "noise", "level", "precision", "recall", "accuracy"
    );
    for (name, set, default) in knobs {
        let mut broke = None;
        for factor in [1.0, 2.0, 4.0, 8.0, 16.0, 32.0] {
            let level = default * factor;
            let mut s = base.clone();
            s.set_actions(a.noise_length);
            set(s.noise_mut(), level);
            let t = score_scenario(&s, 0..a.seeds, config, jobs, a.verbose)?;
            println!(
                "{name:>26} {level:>9.4} {:>10.3} {:>8.3} {:>10.3}",
                t.precision(),
                t.recall(),
                t.action_accuracy()
            );
            if t.precision() < 0.9 || t.recall() < 0.9 {
                broke = Some(level);
                break;
            }
        }
        match broke {
            Some(l) => println!("{name:>26} -> precision or recall below 0.9 at {l}"),
            None => println!("{name:>26} -> still at least 0.9 at {}", default * 32.0),
        }
    }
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
}

/// Wilson 95% interval of a proportion.
fn wilson(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.96f64, n as f64, k as f64 / n as f64);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

fn table4(a: Table4Args) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(a.jobs.max(1))
        .enable_all()
        .build()?;
    rt.block_on(async {
        let outcomes = if a.perfect_skills { grasp_sim::OutcomeModel::perfect() } else { grasp_sim::OutcomeModel::default() };
        let handle = grasp_sim_robot::episode::serve_sim_bank(outcomes, 11, std::net::SocketAddr::from(([127, 0, 0, 1], 0)))
            .await
            .map_err(|e| anyhow::anyhow!("starting the bank: {e}"))?;
        let url = format!("ws://{}", handle.local_addr());
        let paper = |n: usize| match n {
            2 => ("1.0", "0.6", "0.2"),
            4 => ("1.0", "0.4", "0.1"),
            6 => ("0.9", "0.4", "0.0"),
            _ => ("-", "-", "-"),
        };
        println!("Phase II in simulation: {} episodes per row, skill success pick knife 0.8 / fork 0.6 / spoon 0.7, place 1.0", a.episodes);
        println!("{:>7} {:>8} {:>22} {:>22} {:>11} {:>10} {:>11} {:>8}", "skills", "retries", "action acc. [95% CI]", "task success [95% CI]", "skill calls", "paper acc", "paper succ", "full FT");
        let started = Instant::now();
        for &n in &a.lengths {
            for &retries in &a.retries {
                let next = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
                let mut tasks = Vec::new();
                for _ in 0..a.jobs.max(1) {
                    let (next, url, episodes, verbose) = (next.clone(), url.clone(), a.episodes, a.verbose);
                    tasks.push(tokio::spawn(async move {
                        let mut acc = (0u64, 0u64, 0u64); // actions right, task success, skill calls
                        loop {
                            let seed = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            if seed >= episodes {
                                return Ok::<_, anyhow::Error>(acc);
                            }
                            let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
                            s.set_actions(n);
                            let demo = s.generate(seed)?;
                            let truth = demo.truth_keys();
                            let mut vocab = demo.vocab.clone();
                            let learned = crate::pipeline::learn_frames(demo.frames.iter().cloned(), &mut vocab, &grasp_learn::LearnConfig::default(), &grasp_core::LayerTable::default_table())?;
                            let keys = crate::pipeline::action_keys(&learned, &vocab);
                            acc.0 += grasp_sim::score_demo(&keys, &truth).all_right as u64;
                            let model = grasp_learn::ActionModel::build(&learned, &vocab, "dinner");
                            let actions = grasp_run::TaskAction::from_report(&model.report(&vocab, serde_json::Value::Null));
                            let cfg = grasp_run::RunConfig { retries, ..Default::default() };
                            let e = grasp_sim_robot::episode::reproduce(&actions, grasp_sim_robot::episode::final_places(&demo.truth), grasp_sim::WorldConfig::default(), seed ^ 0xABCD, &url, cfg).await?;
                            acc.1 += e.task_success as u64;
                            if verbose && !e.task_success {
                                let mut msg = format!("seed {seed}, {n} skills, retries {retries}: ends {:?}\n", e.places);
                                for x in &e.run.actions {
                                    let calls: Vec<String> = x.calls.iter().map(|c| format!("{}{}", c.skill, if c.effects_seen { "+" } else { "-" })).collect();
                                    msg += &format!("  {} -> {:?} after {} attempts [{}]\n", x.action, x.outcome, x.attempts, calls.join(" "));
                                }
                                eprint!("{msg}");
                            }
                            acc.2 += e.run.actions.iter().map(|x| x.calls.len() as u64).sum::<u64>();
                        }
                    }));
                }
                let mut tot = (0u64, 0u64, 0u64);
                for t in tasks {
                    let r = t.await??;
                    tot = (tot.0 + r.0, tot.1 + r.1, tot.2 + r.2);
                }
                let (alo, ahi) = wilson(tot.0, a.episodes);
                let (slo, shi) = wilson(tot.1, a.episodes);
                let (pa, ps, pf) = paper(n);
                println!(
                    "{n:>7} {retries:>8} {:>8.3} [{alo:.2}, {ahi:.2}] {:>8.3} [{slo:.2}, {shi:.2}] {:>11.1} {pa:>10} {ps:>11} {pf:>8}",
                    tot.0 as f64 / a.episodes as f64,
                    tot.1 as f64 / a.episodes as f64,
                    tot.2 as f64 / a.episodes as f64
                );
            }
        }
        eprintln!("({:.1} s)", started.elapsed().as_secs_f64());
        handle.shutdown().await.map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    })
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
}

fn learn_domain(seeds: &[u64], n: usize) -> Result<(grasp_plan::Domain, grasp_sim::GroundTruth)> {
    let mut vocab = grasp_core::Vocab::default();
    let mut demos = Vec::new();
    let mut first_truth = None;
    for &seed in seeds {
        let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
        s.set_actions(n);
        let demo = s.generate(seed)?;
        // one vocabulary for all: re-intern the demo's names
        let mut v = std::mem::take(&mut vocab);
        if v.classes.is_empty() {
            v = demo.vocab.clone();
        }
        let frames: Vec<grasp_core::Frame> = demo
            .frames
            .iter()
            .map(|f| {
                let mut f = f.clone();
                for o in &mut f.objects {
                    o.class = v.classes.intern(demo.vocab.class_name(o.class));
                }
                f
            })
            .collect();
        demos.push(crate::pipeline::learn_frames(
            frames,
            &mut v,
            &grasp_learn::LearnConfig::default(),
            &grasp_core::LayerTable::default_table(),
        )?);
        vocab = v;
        first_truth.get_or_insert(demo.truth);
    }
    let model = grasp_learn::ActionModel::build_many(
        &demos,
        &vocab,
        "dinner",
        grasp_learn::model::Merge::Sam,
    );
    Ok((model.domain, first_truth.expect("a demo")))
}

fn goal_bench(a: GoalArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(a.jobs.max(1))
        .enable_all()
        .build()?;
    rt.block_on(async {
        let handle = grasp_sim_robot::episode::serve_sim_bank(grasp_sim::OutcomeModel::default(), 13, std::net::SocketAddr::from(([127, 0, 0, 1], 0)))
            .await
            .map_err(|e| anyhow::anyhow!("starting the bank: {e}"))?;
        let url = format!("ws://{}", handle.local_addr());
        println!(
            "Goal-based imitation in simulation: domain learned from {} demonstration(s), goal = the end of another demonstration, start shuffled; {} episodes per row, paper's skill rates, {} retries per action",
            a.demos, a.episodes, a.retries
        );
        println!("{:>7} {:>8} {:>22} {:>12} {:>14} {:>10}", "length", "replans", "success [95% CI]", "unsolvable", "step failed", "plans");
        for &n in &a.lengths {
            for &replans in &a.replans {
                let next = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
                let mut tasks = Vec::new();
                for _ in 0..a.jobs.max(1) {
                    let (next, url, episodes, demos, retries) = (next.clone(), url.clone(), a.episodes, a.demos, a.retries);
                    tasks.push(tokio::spawn(async move {
                        let mut acc = (0u64, 0u64, 0u64, 0u64); // success, unsolvable, step failed, plans
                        loop {
                            let e = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            if e >= episodes {
                                return Ok::<_, anyhow::Error>(acc);
                            }
                            let seeds: Vec<u64> = (0..demos).map(|d| e * 1000 + d).collect();
                            let (domain, _) = learn_domain(&seeds, n)?;
                            let mut s = grasp_sim::ScenarioConfig::from_name("dinner").expect("dinner");
                            s.set_actions(n);
                            let other = s.generate(e * 1000 + 999)?;
                            let goal = grasp_sim_robot::episode::final_places(&other.truth);
                            // shuffled start: each object at a random place
                            let mut x = e.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                            let mut start = [grasp_sim::Place::Loading; 3];
                            for p in &mut start {
                                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                                *p = [grasp_sim::Place::Loading, grasp_sim::Place::Left, grasp_sim::Place::Right, grasp_sim::Place::Inside][((x >> 33) % 4) as usize];
                            }
                            let (r, ok) = grasp_sim_robot::episode::reach_goal(&domain, goal, start, grasp_sim::WorldConfig::default(), e ^ 0x600D, &url, grasp_run::RunConfig { retries, ..Default::default() }, replans).await?;
                            acc.0 += ok as u64;
                            acc.1 += matches!(r.outcome, grasp_run::goal::GoalOutcome::Unsolvable) as u64;
                            acc.2 += matches!(r.outcome, grasp_run::goal::GoalOutcome::StepFailed { .. }) as u64;
                            acc.3 += r.plans as u64;
                        }
                    }));
                }
                let mut t = (0u64, 0u64, 0u64, 0u64);
                for task in tasks {
                    let r = task.await??;
                    t = (t.0 + r.0, t.1 + r.1, t.2 + r.2, t.3 + r.3);
                }
                let (lo, hi) = wilson(t.0, a.episodes);
                let f = |k: u64| k as f64 / a.episodes as f64;
                println!("{n:>7} {replans:>8} {:>8.3} [{lo:.2}, {hi:.2}] {:>12.3} {:>14.3} {:>10.2}", f(t.0), f(t.1), f(t.2), t.3 as f64 / a.episodes as f64);
            }
        }
        handle.shutdown().await.map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    })
}

/// Action-model scores of domains learned from several demonstrations (SAM merging)
/// against the simulator's true domain.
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
}

fn models_bench(a: ModelsArgs) -> Result<()> {
    let reference = grasp_plan::parse_domain(grasp_sim::model_score::DINNER_REFERENCE)
        .map_err(|e| anyhow::anyhow!("reference: {e}"))?;
    println!("learned dinner-table domains (SAM merging, {} pick-and-places per demonstration, {} runs pooled) against the true domain", a.length, a.runs);
    println!(
        "{:>6} {:>8} {:>6} {:>6} {:>6} {:>10} {:>8} {:>10} {:>8}",
        "demos", "part", "TP", "FP", "FN", "micro P", "micro R", "macro P", "macro R"
    );
    for &n in &a.demos {
        let mut pooled: Vec<grasp_sim::model_score::PartSummary> = Vec::new();
        let mut macro_sum = [[0.0f64; 2]; 4];
        for run in 0..a.runs {
            let seeds: Vec<u64> = (0..n).map(|d| 50_000 + run * 100 + d).collect();
            let (domain, _) = learn_domain(&seeds, a.length)?;
            let s = grasp_sim::model_score::score(&domain, &reference);
            for (i, p) in s.parts.iter().enumerate() {
                macro_sum[i][0] += p.macro_precision;
                macro_sum[i][1] += p.macro_recall;
                match pooled.get_mut(i) {
                    Some(q) => {
                        q.counts.tp += p.counts.tp;
                        q.counts.fp += p.counts.fp;
                        q.counts.fn_ += p.counts.fn_;
                    }
                    None => pooled.push(p.clone()),
                }
            }
        }
        for (i, p) in pooled.iter().enumerate() {
            let r = a.runs as f64;
            println!(
                "{n:>6} {:>8} {:>6} {:>6} {:>6} {:>10.3} {:>8.3} {:>10.3} {:>8.3}",
                p.part,
                p.counts.tp,
                p.counts.fp,
                p.counts.fn_,
                p.counts.precision(),
                p.counts.recall(),
                macro_sum[i][0] / r,
                macro_sum[i][1] / r
            );
        }
    }
    Ok(())
}
