//! grasp-plan against Fast Downward (`--alias lama-first`) on dinner-table-like tasks with 3
//! to 30 movable objects and 3 to 12 locations, in one run.
//!
//! Each generated domain/problem pair is written to a temporary folder; our planner reads,
//! checks, grounds and searches it in process (median of several runs), Fast Downward runs
//! as a subprocess once (wall time: Python start-up, translation, search). Every plan is
//! replayed by our simulator and VAL's `Validate`, and compared with the analytic optimum.
//!
//! `cargo bench -p grasp-plan --bench vs_fast_downward`

use grasp_plan::testkit as common;
use grasp_plan::{plan_files, read_domain, read_plan, read_problem, validate_plan, PlanOptions};
use std::time::{Duration, Instant};

const SIZES: &[(usize, usize)] = &[
    (3, 3),
    (5, 4),
    (8, 5),
    (10, 6),
    (15, 8),
    (20, 9),
    (25, 10),
    (30, 11),
    (30, 12),
];
const SEEDS: u64 = 2;
const RUNS: usize = 7;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let tools = common::tools();
    let dir = common::temp_dir("bench");
    println!(
        "{:>4} {:>4} {:>4} {:>7} {:>6} {:>5} | {:>5} {:>9} {:>6} | {:>5} {:>9} | {:>7} checks",
        "objs",
        "locs",
        "seed",
        "schemas",
        "ground",
        "opt",
        "ours",
        "ours ms",
        "expand",
        "FD",
        "FD ms",
        "speedup",
    );
    let (mut total_ours, mut total_fd) = (Duration::ZERO, Duration::ZERO);
    let (mut shorter_or_equal, mut optimal, mut count) = (0, 0, 0);
    for &(objects, locations) in SIZES {
        for seed in 0..SEEDS {
            let g = common::dinner_like(objects, locations, seed);
            let df = dir.join(format!("d-{objects}-{locations}-{seed}.pddl"));
            let pf = dir.join(format!("p-{objects}-{locations}-{seed}.pddl"));
            std::fs::write(&df, &g.domain).unwrap();
            std::fs::write(&pf, &g.problem).unwrap();

            let mut times = Vec::new();
            let mut solution = None;
            for _ in 0..RUNS {
                let t = Instant::now();
                let s = plan_files(&df, &pf, &PlanOptions::default()).expect("our planner");
                times.push(t.elapsed());
                solution = Some(s);
            }
            times.sort();
            let ours_t = times[RUNS / 2];
            let s = solution.unwrap();
            let (d, p) = (read_domain(&df).unwrap(), read_problem(&pf).unwrap());
            validate_plan(&d, &p, &s.plan).expect("our plan replays");
            let plan_file = dir.join("ours.plan");
            std::fs::write(&plan_file, s.plan.to_string()).unwrap();
            let (val_ok, val_out) = common::val_validate(&tools, &df, &pf, &plan_file);
            assert!(val_ok, "VAL rejects our plan:\n{val_out}");

            let fd = common::fast_downward(&tools, &df, &pf, &dir);
            assert_eq!(fd.code, 0, "Fast Downward failed:\n{}", fd.output);
            let fd_file = dir.join("fd.plan");
            let fd_plan = read_plan(&fd_file).unwrap();
            validate_plan(&d, &p, &fd_plan).expect("Fast Downward's plan replays");

            total_ours += ours_t;
            total_fd += fd.wall;
            count += 1;
            shorter_or_equal += usize::from(s.plan.len() <= fd_plan.len());
            optimal += usize::from(s.plan.len() == g.optimal);
            println!(
                "{:>4} {:>4} {:>4} {:>7} {:>6} {:>5} | {:>5} {:>9.3} {:>6} | {:>5} {:>9.1} | {:>6.0}x sim+VAL ok",
                objects,
                locations,
                seed,
                g.schemas,
                s.stats.actions,
                g.optimal,
                s.plan.len(),
                ms(ours_t),
                s.stats.expanded,
                fd_plan.len(),
                ms(fd.wall),
                fd.wall.as_secs_f64() / ours_t.as_secs_f64(),
            );
        }
    }
    let ratio = total_fd.as_secs_f64() / total_ours.as_secs_f64();
    println!(
        "\n{count} problems: ours {:.1} ms in total, Fast Downward {:.0} ms ({ratio:.0}x); \
         ours no longer than Fast Downward on {shorter_or_equal}/{count}, optimal on {optimal}/{count}",
        ms(total_ours),
        ms(total_fd)
    );
    println!(
        "target (same or shorter plans, >= 10x faster): {}",
        if shorter_or_equal == count && ratio >= 10.0 {
            "met"
        } else {
            "NOT met"
        }
    );
    let _ = std::fs::remove_dir_all(dir);
}
