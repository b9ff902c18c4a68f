//! `grasp demo`: the built-in default. A simulated demonstration of the paper's
//! dinner-table task is learned end to end and scored against its ground truth.

use crate::cmd::learn::describe;
use crate::{write_json, OutputFile};
use anyhow::{Context, Result};
use grasp_core::files::write_all_atomic;
use grasp_core::LayerTable;
use grasp_eval::score_demo;
use grasp_learn::{ActionModel, LearnConfig, Pipeline, TimelineOptions};
use grasp_orchestrator::TaskAction;
use grasp_sim::ScenarioConfig;
use std::path::PathBuf;
use std::time::Instant;

/// Run the built-in dinner-table demonstration end to end: learn it, then reproduce it.
///
/// Phase I: a simulated hand places fork, knife and spoon left of, right of or inside a
/// plate (the paper's real-world scenario) while a noisy simulated detector watches at
/// 30 fps. grasp tracks the detections (OC-SORT), derives relations (QSR), builds the
/// continuous scene graph, extracts the actions (Algorithm 1), writes the PDDL domain and
/// problem, and scores the actions against the simulator's ground truth.
///
/// Phase II: a policy bank of simulated skills starts on a loopback port, and the
/// orchestrator reproduces the actions on a fresh table through it, checking
/// preconditions and effects on the robot's own (noisy) perception.
#[derive(clap::Args)]
pub struct Args {
    /// Number of pick-and-places in the demonstration, 1 to 6.
    #[arg(long, default_value_t = 4)]
    pub actions: usize,
    /// Seed of the demonstration (same seed, same demonstration).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Folder for the outputs: frames.jsonl, truth.json, domain.pddl, problem.pddl, ontology.json, report.json.
    #[arg(long, short, default_value = "grasp-demo")]
    pub out: PathBuf,
    /// A perfect simulated detector.
    #[arg(long)]
    pub no_noise: bool,
    /// Phase II: extra attempts of an action whose effects are missing (0 = the paper's orchestrator).
    #[arg(long, default_value_t = 2)]
    pub retries: u32,
    /// Phase II: every skill always works (default: the paper's rates, pick knife 0.8, fork 0.6, spoon 0.7, place 1.0).
    #[arg(long)]
    pub perfect_skills: bool,
    /// Stop after Phase I (learning).
    #[arg(long)]
    pub learn_only: bool,
    /// Also write the page of the run (`grasp view`): timeline.jsonl while learning, results.json after Phase II, then view.html.
    #[arg(long, conflicts_with = "served")]
    pub view: bool,
    /// Phase II through the robot's path, in this process: the learned task served by `grasp serve` on a loopback port, driven by the simulated table as its robot (what `grasp serve --sim` and `grasp sim-robot` do as two processes).
    #[arg(long)]
    pub served: bool,
    /// The table's movable objects, left to right, comma-separated: 1 to 4 of fork, knife, spoon, a class possibly twice (`fork,knife,knife,spoon`: two knives; Phase II then counts actions on the wrong instance) [default: fork,knife,spoon].
    #[arg(long, value_delimiter = ',')]
    pub objects: Option<Vec<String>>,
}

pub fn run(a: Args) -> Result<()> {
    let started = Instant::now();
    let mut scenario: ScenarioConfig =
        crate::cmd::sim::scenario_of("dinner", a.actions, None, a.no_noise)?;
    crate::cmd::sim::with_objects(&mut scenario, a.objects.as_ref())?;
    let demo = scenario
        .generate(a.seed)
        .map_err(|e| crate::BadInput(anyhow::anyhow!("{e}")))?;
    println!(
        "Phase I: learning from a simulated demonstration ({} frames, {:.1} s at 30 fps, seed {})",
        demo.frames.len(),
        demo.frames.len() as f64 / 30.0,
        a.seed
    );
    println!("  the demonstrator:");
    for (i, t) in demo.truth.actions.iter().enumerate() {
        println!("    {}. {}", i + 1, t.description);
    }
    let truth = demo.truth_keys();
    let mut vocab = demo.vocab.clone();
    let config = LearnConfig::default();
    let mut timeline = match a.view {
        true => Some(crate::stream_file(&a.out.join("timeline.jsonl"))?),
        false => None,
    };
    let learned = {
        let mut p = Pipeline::new(config.clone(), LayerTable::default_table());
        if let Some(t) = timeline.as_mut() {
            p = p.timeline(t, TimelineOptions::default());
        }
        for mut f in demo.frames.iter().cloned() {
            p.push(&mut f, &mut vocab)?;
        }
        p.finish(&vocab)?.learned
    };
    let model = ActionModel::build(&learned, &vocab, "dinner-table");
    println!(
        "  learned {} ({}):",
        crate::count(model.actions.len(), "action"),
        crate::count(model.schemas.len(), "schema")
    );
    let extra = serde_json::json!({"scenario": "dinner", "seed": a.seed, "frames": learned.frames, "config": config});
    let report = model.report(&vocab, extra);
    for r in &report.actions {
        println!("    {}. {}", r.index + 1, describe(r));
    }
    let score = score_demo(
        &grasp_experiments::pipeline::action_keys(&learned, &vocab),
        &truth,
    );
    println!(
        "  score: {} right, {} wrong, {} missed; the whole sequence is {}",
        score.tp,
        score.fp,
        score.fn_,
        if score.all_right { "right" } else { "wrong" }
    );

    let domain = model.domain.to_string();
    let problem = model.problem.to_string();
    let w_frames = |w: &mut dyn std::io::Write| demo.write_frames(w);
    let w_truth =
        |w: &mut dyn std::io::Write| demo.write_truth(&mut *w).map_err(std::io::Error::from);
    let w_domain = |w: &mut dyn std::io::Write| w.write_all(domain.as_bytes());
    let w_problem = |w: &mut dyn std::io::Write| w.write_all(problem.as_bytes());
    let ontology = model.ontology();
    let w_onto = |w: &mut dyn std::io::Write| write_json(w, &ontology);
    let w_report = |w: &mut dyn std::io::Write| write_json(w, &report);
    let files: [OutputFile; 6] = [
        ("frames.jsonl", &w_frames),
        ("truth.json", &w_truth),
        ("domain.pddl", &w_domain),
        ("problem.pddl", &w_problem),
        ("ontology.json", &w_onto),
        ("report.json", &w_report),
    ];
    write_all_atomic(&a.out, &files)
        .with_context(|| format!("writing into {}", a.out.display()))?;
    println!("  wrote {0}/domain.pddl, {0}/problem.pddl, {0}/ontology.json, {0}/report.json (and the demonstration: frames.jsonl, truth.json)", a.out.display());
    if let Some(f) = timeline {
        let path = f.path().to_owned();
        let path = f
            .commit()
            .with_context(|| format!("writing {}", path.display()))?;
        println!("  wrote {}", path.display());
    }
    if !a.learn_only && a.served {
        reproduce_served(&a, TaskAction::from_report(&report), &demo.truth)?;
    } else if !a.learn_only {
        let results = reproduce(&a, &TaskAction::from_report(&report), &demo.truth)?;
        if a.view {
            let text = results.to_json()?;
            let w = |w: &mut dyn std::io::Write| w.write_all(text.as_bytes());
            let path = a.out.join("results.json");
            crate::write_file(&path, &w)?;
            println!("  wrote {}", path.display());
        }
    }
    if a.view {
        let page = a.out.join("view.html");
        let results = a.out.join("results.json");
        let results = (!a.learn_only).then_some(results.as_path());
        crate::cmd::view::write_view(&a.out, &page, None, results)?;
        println!("  wrote {} (open it in a browser)", page.display());
    }
    println!("done in {:.2} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// Phase II: a policy bank with the simulated skills starts in this process (a real
/// websocket server on a loopback port), and the orchestrator reproduces the learned
/// actions on a fresh simulated table through it.
/// Returns the results as `grasp run --out` writes them.
fn reproduce(
    a: &Args,
    actions: &[TaskAction],
    truth: &grasp_sim::GroundTruth,
) -> Result<grasp_domain::RunResults<grasp_orchestrator::ActionResult, String>> {
    let outcomes = super::sim_outcomes(a.perfect_skills);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        let handle = grasp_sim_robot::episode::serve_sim_bank(
            outcomes,
            a.seed,
            false,
            std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
        )
        .await
        .map_err(|e| anyhow::anyhow!("starting the policy bank: {e}"))?;
        let url = format!("ws://{}", handle.local_addr());
        println!(
            "Phase II: reproducing with the policy bank at {url} (simulated skills, {})",
            if a.perfect_skills {
                "always successful"
            } else {
                "the paper's success rates"
            }
        );
        let cfg = grasp_orchestrator::RunConfig {
            retries: a.retries,
            ..Default::default()
        };
        let goal = grasp_sim_robot::episode::final_places_of(truth);
        let e = grasp_sim_robot::episode::reproduce_on(
            actions,
            &goal,
            grasp_sim::WorldConfig::default(),
            a.seed ^ 0x5EED,
            &url,
            cfg,
        )
        .await?;
        for r in &e.run.actions {
            crate::cmd::run::print_result(r);
        }
        println!(
            "  task {} ({} skill calls, {:.1} s of robot time); objects end: {}",
            if e.task_success {
                "succeeded: every object where the demonstration left it"
            } else {
                "failed: the end differs from the demonstration"
            },
            e.run.actions.iter().map(|r| r.calls.len()).sum::<usize>(),
            e.run.steps as f64 / 30.0,
            grasp_sim::dinner::describe_places(&e.places)
        );
        if a.objects.is_some() {
            println!(
                "  actions executed on the wrong instance: {} of {}",
                e.wrong_instance, e.targeted
            );
        }
        handle
            .shutdown()
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(grasp_domain::RunResults::<_, String>::new(
            e.run.actions,
            None,
            e.run.steps,
            Some(e.task_success),
        ))
    })
}

/// Phase II as a robot runs it: the simulated skills' bank and `grasp serve` start in this
/// process on loopback ports, and the simulated table drives the served task to its end,
/// sending its perception with each observation and executing the chunks it gets back.
fn reproduce_served(
    a: &Args,
    actions: Vec<TaskAction>,
    truth: &grasp_sim::GroundTruth,
) -> Result<()> {
    let outcomes = super::sim_outcomes(a.perfect_skills);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let e = rt.block_on(async {
        let skills = grasp_sim_robot::episode::serve_sim_bank(
            outcomes,
            a.seed,
            false,
            std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
        )
        .await
        .map_err(|e| anyhow::anyhow!("starting the policy bank: {e}"))?;
        println!(
            "Phase II, served: grasp serve on a loopback port, the simulated table as its robot (skills at ws://{}, {})",
            skills.local_addr(),
            if a.perfect_skills {
                "always successful"
            } else {
                "the paper's success rates"
            }
        );
        let goal = grasp_sim_robot::episode::final_places_of(truth);
        let objects: Vec<String> = goal.iter().map(|(c, _)| c.clone()).collect();
        let run = grasp_orchestrator::RunConfig {
            retries: a.retries,
            ..Default::default()
        };
        let e = grasp_experiments::table4_served::serve_and_drive(
            actions,
            &format!("ws://{}", skills.local_addr()),
            run,
            a.seed ^ 0x5EED,
            &objects,
            Some(&goal),
        )
        .await;
        skills
            .shutdown()
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        anyhow::Ok(e?)
    })?;
    println!(
        "  {} requests, {} control steps ({:.1} s of robot time)",
        e.requests,
        e.steps,
        e.steps as f64 / 30.0
    );
    crate::cmd::sim_robot::print_results(&e);
    Ok(())
}
