//! The toy robot reproducing its demonstrated task through a policy bank:
//!
//! ```text
//! grasp bank serve --skills examples/robot/skills.toml &
//! cargo run -p example-robot -- ws://127.0.0.1:8000 [report.json]
//! ```
//!
//! Without a report it reproduces [`example_robot::demonstrated_task`]; with one
//! (`grasp learn`'s `report.json`, or a line of its action stream), its actions.
//! Exits 0 when every action is done, 1 when one is not or the bank fails, 2 on a
//! bad command line.

use example_robot::{demonstrated_task, ToyTable};
use grasp_orchestrator::{Client, ClientConfig, Orchestrator, RunConfig, TaskAction};
use std::process::ExitCode;

const USAGE: &str = "usage: example-robot <bank-url> [report.json]";

#[tokio::main(flavor = "current_thread")]
async fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (url, report) = match args.as_slice() {
        [url] => (url, None),
        [url, report] => (url, Some(report)),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    let actions = match report {
        None => demonstrated_task(),
        Some(path) => {
            let read = std::fs::read_to_string(path).map_err(|e| e.to_string());
            match read.and_then(|t| TaskAction::from_json(&t).map_err(|e| e.to_string())) {
                Ok(a) => a,
                Err(e) => {
                    eprintln!("example-robot: {path}: {e}");
                    return ExitCode::from(2);
                }
            }
        }
    };
    let client = match Client::connect(url, ClientConfig::default()).await {
        Ok(c) => c,
        Err(e) => {
            eprintln!("example-robot: connecting to the policy bank at {url}: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut o = match Orchestrator::new(ToyTable::new(), client, RunConfig::default()).await {
        Ok(o) => o,
        Err(e) => {
            eprintln!("example-robot: {e}");
            return ExitCode::FAILURE;
        }
    };
    let run = o.run(&actions).await;
    for r in &run.actions {
        let calls: Vec<String> = r
            .calls
            .iter()
            .map(|c| {
                format!(
                    "{} {}",
                    c.skill,
                    if c.effects_seen { "ok" } else { "failed" }
                )
            })
            .collect();
        println!(
            "{}. {}\n   {} [{}]",
            r.index + 1,
            r.action,
            r.outcome,
            calls.join(", ")
        );
    }
    for line in &o.env().log {
        println!("robot: {line}");
    }
    let done = run
        .actions
        .iter()
        .filter(|r| r.outcome == grasp_orchestrator::ActionOutcome::Done)
        .count();
    println!(
        "{done}/{} actions done in {} control steps; the knife is at {:.2}",
        run.actions.len(),
        run.steps,
        o.env().knife()
    );
    if done == run.actions.len() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
