//! End-to-end tests on the fixtures in tests/data: three domains learned by `grasp learn`
//! from simulated dinner-table demonstrations, and hand-written ones (several steps with a
//! shared hand, unsolvable beyond the relaxation, negative preconditions and goals, a deep
//! type hierarchy with a domain constant). Plans are checked by the built-in simulator and by
//! VAL, lengths against the optimal modes and Fast Downward.

use grasp_plan::testkit::{
    data, dinner_like, fast_downward, temp_dir, tools, val_parse, val_validate,
};
use grasp_plan::{
    parse_domain, parse_problem, plan, read_domain, read_plan, read_problem, validate_plan, Limit,
    LoadedDomain, LoadedProblem, PlanError, PlanOptions, Severity, Strategy,
};
use std::path::PathBuf;
use std::time::Duration;

/// Solvable fixtures and their shortest plan lengths (worked out by hand, confirmed by the
/// optimal modes below).
const SOLVABLE: &[(&str, usize)] = &[
    ("dinner-seed3", 3),
    ("dinner-seed5", 1),
    ("dinner-seed8", 5),
    ("multistep", 6),
    ("negative", 5),
    ("hierarchy", 6),
];

fn files(name: &str) -> (PathBuf, PathBuf) {
    (
        data(name).join("domain.pddl"),
        data(name).join("problem.pddl"),
    )
}

fn load(name: &str) -> (LoadedDomain, LoadedProblem) {
    let (d, p) = files(name);
    (read_domain(&d).unwrap(), read_problem(&p).unwrap())
}

fn with(strategy: Strategy) -> PlanOptions {
    PlanOptions {
        strategy,
        ..PlanOptions::default()
    }
}

#[test]
fn fixtures_parse_without_diagnostics() {
    for name in SOLVABLE.iter().map(|s| s.0).chain(["unsolvable"]) {
        let (d, p) = load(name);
        let diags = grasp_plan::check_problem(&d, &p);
        assert!(diags.is_empty(), "{name}:\n{diags}");
    }
}

#[test]
fn plans_are_valid_and_as_short_as_the_optimal_modes() {
    for &(name, shortest) in SOLVABLE {
        let (d, p) = load(name);
        let greedy = plan(&d, &p, &PlanOptions::default()).unwrap();
        let astar = plan(&d, &p, &PlanOptions::optimal()).unwrap();
        let bfs = plan(&d, &p, &with(Strategy::BreadthFirst)).unwrap();
        for (mode, s) in [("greedy", &greedy), ("astar", &astar), ("bfs", &bfs)] {
            validate_plan(&d, &p, &s.plan)
                .unwrap_or_else(|e| panic!("{name} {mode}: {e}\n{}", s.plan));
        }
        assert_eq!(astar.plan.len(), shortest, "{name}: A* length");
        assert_eq!(bfs.plan.len(), shortest, "{name}: BFS length");
        assert_eq!(
            greedy.plan.len(),
            shortest,
            "{name}: greedy length\n{}",
            greedy.plan
        );
        // Same input, same plan.
        assert_eq!(
            plan(&d, &p, &PlanOptions::default()).unwrap().plan,
            greedy.plan
        );
    }
}

#[test]
fn greedy_without_preferred_operators_also_works() {
    for &(name, shortest) in SOLVABLE {
        let (d, p) = load(name);
        let opts = PlanOptions {
            preferred_operators: false,
            ..PlanOptions::default()
        };
        let s = plan(&d, &p, &opts).unwrap();
        validate_plan(&d, &p, &s.plan).unwrap();
        assert!(s.plan.len() >= shortest);
    }
}

#[test]
fn unsolvable_is_proved_by_every_strategy() {
    let (d, p) = load("unsolvable");
    for strategy in [Strategy::Greedy, Strategy::Optimal, Strategy::BreadthFirst] {
        match plan(&d, &p, &with(strategy)) {
            Err(PlanError::Unsolvable { stats }) => {
                // The relaxation thinks it is solvable: the search had to exhaust the space.
                assert!(stats.expanded >= 1, "{strategy:?}: {stats:?}");
            }
            other => panic!("{strategy:?}: expected Unsolvable, got {other:?}"),
        }
    }
}

#[test]
fn unreachable_goal_is_unsolvable_without_search() {
    let (d, p) = load("dinner-seed3");
    let mut p = p.into_inner();
    // No schema of this domain makes anything `below` the plate again once moved, and
    // nothing ever ends `inside` for a spoon.
    p.goal = parse_problem(
        "(define (problem x) (:domain grasp) (:init) (:goal (inside spoon_1 plate_2)))",
    )
    .unwrap()
    .goal;
    match plan(&d, &p, &PlanOptions::default()) {
        Err(PlanError::Unsolvable { stats }) => assert_eq!(stats.expanded, 0),
        other => panic!("expected Unsolvable, got {other:?}"),
    }
}

#[test]
fn limits_are_reported() {
    let (d, p) = load("multistep");
    let opts = PlanOptions {
        max_expansions: Some(2),
        ..PlanOptions::optimal()
    };
    match plan(&d, &p, &opts) {
        Err(PlanError::LimitReached {
            limit: Limit::Expansions(2),
            ..
        }) => {}
        other => panic!("expected the expansion limit, got {other:?}"),
    }
    let opts = PlanOptions {
        time_limit: Some(Duration::ZERO),
        ..with(Strategy::BreadthFirst)
    };
    let g = dinner_like(12, 8, 1);
    let (d, p) = (
        parse_domain(&g.domain).unwrap(),
        parse_problem(&g.problem).unwrap(),
    );
    match plan(&d, &p, &opts) {
        Err(PlanError::LimitReached {
            limit: Limit::Time(_),
            ..
        }) => {}
        other => panic!("expected the time limit, got {other:?}"),
    }
    let opts = PlanOptions {
        max_ground_actions: 10,
        ..PlanOptions::default()
    };
    assert!(matches!(
        plan(&d, &p, &opts),
        Err(PlanError::LimitReached {
            limit: Limit::GroundActions(10),
            ..
        })
    ));
}

/// `n` switches, each `on` or `off`, and a goal that one switch be both: the relaxation
/// reaches it, so the search covers all 2^n states before proving it unsolvable.
fn switches(n: usize) -> (grasp_plan::Domain, grasp_plan::Problem) {
    let d = parse_domain(
        "(define (domain switches) (:requirements :strips :typing) (:types switch)
           (:predicates (on ?s - switch) (off ?s - switch))
           (:action turn_on :parameters (?s - switch) :precondition (off ?s)
             :effect (and (on ?s) (not (off ?s))))
           (:action turn_off :parameters (?s - switch) :precondition (on ?s)
             :effect (and (off ?s) (not (on ?s)))))",
    )
    .unwrap();
    let names: Vec<String> = (0..n).map(|i| format!("s{i}")).collect();
    let p = parse_problem(&format!(
        "(define (problem p) (:domain switches) (:objects {} - switch)
           (:init {}) (:goal (and (on s0) (off s0))))",
        names.join(" "),
        names
            .iter()
            .map(|s| format!("(off {s})"))
            .collect::<String>()
    ))
    .unwrap();
    (d, p)
}

#[test]
fn a_raised_cancel_flag_stops_the_search() {
    let (d, p) = switches(22);
    for strategy in [Strategy::Greedy, Strategy::Optimal, Strategy::BreadthFirst] {
        // Raised before: the first expansion stops.
        let cancel = grasp_plan::Cancel::new();
        cancel.cancel();
        let opts = PlanOptions {
            cancel: Some(cancel),
            ..with(strategy)
        };
        match plan(&d, &p, &opts) {
            Err(e @ PlanError::Cancelled { .. }) => {
                assert_eq!(
                    e.to_string(),
                    "the search was cancelled after 1 expanded states"
                )
            }
            other => panic!("{strategy:?}: expected a cancelled search, got {other:?}"),
        }
        // Raised by another thread while it runs (4 million states: many seconds).
        let cancel = grasp_plan::Cancel::new();
        let opts = PlanOptions {
            cancel: Some(cancel.clone()),
            max_expansions: None,
            time_limit: Some(Duration::from_secs(600)),
            ..with(strategy)
        };
        let t = std::time::Instant::now();
        let raised = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            cancel.cancel();
        });
        let r = plan(&d, &p, &opts);
        raised.join().unwrap();
        match r {
            Err(PlanError::Cancelled { stats }) => assert!(stats.expanded > 1, "{stats:?}"),
            other => panic!("{strategy:?}: expected a cancelled search, got {other:?}"),
        }
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    }
}

#[test]
fn missing_requirement_warns_but_plans() {
    let (d, p) = files("negative");
    let text = std::fs::read_to_string(d)
        .unwrap()
        .replace(" :negative-preconditions", "");
    let domain = parse_domain(&text).unwrap();
    let problem = read_problem(&p).unwrap();
    let s = plan(&domain, &problem, &PlanOptions::default()).unwrap();
    let w: Vec<_> = s.warnings.0.iter().collect();
    assert!(w.iter().all(|d| d.severity == Severity::Warning));
    assert!(
        w.iter()
            .any(|d| d.message.contains(":negative-preconditions")),
        "{}",
        s.warnings
    );
    assert_eq!(s.plan.len(), 5);
}

#[test]
fn errors_name_the_file() {
    let dir = temp_dir("errors");
    let f = dir.join("broken.pddl");
    std::fs::write(&f, "(define (domain d)\n  (:predicates (p ?x - ))\n)").unwrap();
    let e = read_domain(&f).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!("{}:2:22: expected a type name", f.display())),
        "{e}"
    );
    std::fs::write(&f, "(define (domain d) (:predicates (p ?x)) (:action a :parameters (?y) :precondition (q ?y)))").unwrap();
    let d = read_domain(&f).unwrap();
    let (_, p) = load("dinner-seed3");
    match plan(&d, &p, &PlanOptions::default()) {
        Err(PlanError::Invalid(diags)) => {
            let text = diags.to_string();
            assert!(
                text.contains(&format!(
                    "{}:1:84: error: undeclared predicate `q`",
                    f.display()
                )),
                "{text}"
            );
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn plan_text_format() {
    let (d, p) = load("dinner-seed8");
    let s = plan(&d, &p, &PlanOptions::default()).unwrap();
    let text = s.plan.to_string();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 6);
    assert_eq!(lines[5], "; cost = 5 (unit cost)");
    for l in &lines[..5] {
        assert!(l.starts_with("(holding_") && l.ends_with(')'), "{l}");
        assert_eq!(l.to_lowercase(), *l);
    }
    // Reading it back gives the same plan.
    assert_eq!(grasp_plan::parse_plan(&text).unwrap(), s.plan);
}

#[test]
fn generated_thirty_objects_twelve_locations() {
    for seed in 0..3 {
        let g = dinner_like(30, 12, seed);
        let d = parse_domain(&g.domain).unwrap();
        let p = parse_problem(&g.problem).unwrap();
        let s = plan(&d, &p, &PlanOptions::default()).unwrap();
        validate_plan(&d, &p, &s.plan).unwrap();
        assert_eq!(s.plan.len(), g.optimal, "seed {seed}: {:?}", s.stats);
        assert!(s.stats.actions < 3000, "{:?}", s.stats);
    }
}

#[test]
fn optimal_modes_agree_on_small_generated_problems() {
    for seed in 0..6 {
        let g = dinner_like(3 + seed as usize % 3, 3 + seed as usize % 4, seed);
        let d = parse_domain(&g.domain).unwrap();
        let p = parse_problem(&g.problem).unwrap();
        let a = plan(&d, &p, &PlanOptions::optimal()).unwrap();
        let b = plan(&d, &p, &with(Strategy::BreadthFirst)).unwrap();
        let c = plan(&d, &p, &PlanOptions::default()).unwrap();
        assert_eq!(a.plan.len(), g.optimal);
        assert_eq!(b.plan.len(), g.optimal);
        assert_eq!(c.plan.len(), g.optimal);
    }
}

// ---- Against the reference tools (they must be installed: these fail, never skip). ----

#[test]
fn val_parser_accepts_the_fixtures() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    let t = tools();
    for name in SOLVABLE.iter().map(|s| s.0).chain(["unsolvable"]) {
        let (d, p) = files(name);
        let (errors, warnings, out) = val_parse(&t, &d, &p);
        assert_eq!((errors, warnings), (0, 0), "{name}:\n{out}");
    }
}

#[test]
fn val_validates_our_plans() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    let t = tools();
    let dir = temp_dir("val");
    for &(name, _) in SOLVABLE {
        let (df, pf) = files(name);
        let (d, p) = load(name);
        for opts in [PlanOptions::default(), PlanOptions::optimal()] {
            let s = plan(&d, &p, &opts).unwrap();
            let pl = dir.join(format!("{name}.plan"));
            std::fs::write(&pl, s.plan.to_string()).unwrap();
            let (ok, out) = val_validate(&t, &df, &pf, &pl);
            assert!(ok, "{name}: VAL rejected\n{}\n{out}", s.plan);
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn simulator_and_val_reject_the_same_broken_plans() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    let t = tools();
    let dir = temp_dir("broken");
    for &(name, _) in SOLVABLE {
        let (df, pf) = files(name);
        let (d, p) = load(name);
        let good = plan(&d, &p, &PlanOptions::default()).unwrap().plan;
        // Drop each step in turn, and swap the first two.
        let mut variants = Vec::new();
        for i in 0..good.len() {
            let mut b = good.clone();
            b.steps.remove(i);
            variants.push(b);
        }
        if good.len() >= 2 {
            let mut b = good.clone();
            b.steps.swap(0, 1);
            variants.push(b);
        }
        for b in variants {
            let ours = validate_plan(&d, &p, &b).is_ok();
            let pl = dir.join("b.plan");
            std::fs::write(&pl, b.to_string()).unwrap();
            let (val, out) = val_validate(&t, &df, &pf, &pl);
            assert_eq!(
                ours, val,
                "{name}: simulator and VAL disagree on\n{b}\n{out}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn fast_downward_agrees() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    let t = tools();
    let dir = temp_dir("fd");
    for &(name, _) in SOLVABLE {
        let (df, pf) = files(name);
        let (d, p) = load(name);
        let fd = fast_downward(&t, &df, &pf, &dir);
        assert_eq!(fd.code, 0, "{name}: Fast Downward failed\n{}", fd.output);
        let fd_plan = read_plan_text(&fd.plan.unwrap());
        // Our simulator accepts Fast Downward's plan, and ours is no longer.
        validate_plan(&d, &p, &fd_plan).unwrap_or_else(|e| panic!("{name}: {e}"));
        let ours = plan(&d, &p, &PlanOptions::default()).unwrap();
        assert!(
            ours.plan.len() <= fd_plan.len(),
            "{name}: ours {} > Fast Downward {}",
            ours.plan.len(),
            fd_plan.len()
        );
    }
    let (df, pf) = files("unsolvable");
    let fd = fast_downward(&t, &df, &pf, &dir);
    assert_eq!(
        fd.code, 11,
        "Fast Downward should prove it unsolvable\n{}",
        fd.output
    );
    let _ = std::fs::remove_dir_all(dir);
}

fn read_plan_text(text: &str) -> grasp_plan::Plan {
    let dir = temp_dir("plan");
    let f = dir.join("p");
    std::fs::write(&f, text).unwrap();
    let p = read_plan(&f).unwrap();
    let _ = std::fs::remove_dir_all(dir);
    p
}
