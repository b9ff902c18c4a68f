//! Plans for a domain and problem file and prints the plan in VAL's format.
//!
//! `cargo run -p grasp-plan --release --example plan -- DOMAIN PROBLEM [--optimal|--bfs]`
//! Exit codes follow Fast Downward: 0 plan, 11 unsolvable, 12 limit, 31 invalid input.

use grasp_plan::{plan_files, Error, PlanError, PlanOptions, Strategy};
use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let files: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    if files.len() != 2 {
        eprintln!("usage: plan DOMAIN PROBLEM [--optimal|--bfs]");
        return ExitCode::from(2);
    }
    let mut options = PlanOptions::default();
    if args.iter().any(|a| a == "--optimal") {
        options.strategy = Strategy::Optimal;
    } else if args.iter().any(|a| a == "--bfs") {
        options.strategy = Strategy::BreadthFirst;
    }
    match plan_files(Path::new(files[0]), Path::new(files[1]), &options) {
        Ok(s) => {
            for w in s.warnings.warnings() {
                eprintln!("{w}");
            }
            print!("{}", s.plan);
            eprintln!("{:?}", s.stats);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(match e {
                Error::Plan(PlanError::Unsolvable { .. }) => 11,
                Error::Plan(PlanError::LimitReached { .. }) => 12,
                _ => 31,
            })
        }
    }
}
