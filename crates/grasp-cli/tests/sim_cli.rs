//! The simulated dinner table through the real binary: `grasp sim`, `grasp learn`,
//! `grasp eval`, `grasp demo`, and the PDDL they produce checked by Fast Downward
//! and VAL.

mod common;
use common::*;
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "grasp {args:?}:\n{}", text(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn sim_and_learn(dir: &Path, seed: u64, actions: usize) {
    let d = dir.to_str().unwrap();
    ok(&[
        "sim",
        "--out",
        d,
        "--seed",
        &seed.to_string(),
        "--actions",
        &actions.to_string(),
    ]);
    ok(&[
        "learn",
        &format!("{d}/frames.jsonl"),
        "--out",
        &format!("{d}/out"),
        "--quiet",
    ]);
}

#[test]
fn simulated_demonstrations_are_learned_right() {
    // The sweep (`grasp bench sweep`) measures this over hundreds of seeds; here a
    // few through the binary, so that a regression in any stage shows.
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec!["eval".to_string()];
    for seed in 0..4u64 {
        let d = dir.path().join(format!("s{seed}"));
        sim_and_learn(&d, seed, 3);
        args.extend([
            "--truth".into(),
            d.join("truth.json").display().to_string(),
            "--report".into(),
            d.join("out/report.json").display().to_string(),
        ]);
    }
    args.push("--json".into());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let v: Value = serde_json::from_str(&ok(&refs)).unwrap();
    assert_eq!(v["total"]["tp"], 12, "{v:#}");
    assert_eq!(v["total"]["fp"], 0, "{v:#}");
    assert_eq!(v["total"]["fn"], 0, "{v:#}");
    assert_eq!(v["total"]["action_accuracy"], 1.0);
}

#[test]
fn eval_counts_hand_made_cases() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&[
        "sim",
        "--out",
        d.to_str().unwrap(),
        "--seed",
        "3",
        "--actions",
        "2",
        "--no-noise",
    ]);
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("truth.json")).unwrap()).unwrap();
    let t = &truth["actions"];
    let rel = |p: &str, o: &str| json!({"subject": "x_9", "predicate": p, "object": o});
    // Build a report from the truth's own descriptions: the first action right, the
    // second with a wrong destination, and one extra action.
    let parse = |a: &Value| -> (String, String, String) {
        // "hand holding knife: below plate -> inside plate"
        let d = a["description"].as_str().unwrap();
        let (head, rest) = d.split_once(": ").unwrap();
        let obj = head.rsplit(' ').next().unwrap().to_owned();
        let (from, to) = rest.split_once(" -> ").unwrap();
        (
            obj,
            from.split(' ').next().unwrap().to_owned(),
            to.split(' ').next().unwrap().to_owned(),
        )
    };
    let action = |obj: &str, from: &str, to: &str| {
        json!({"index": 0, "schema": "s", "binding": {},
               "start_frame": 0, "end_frame": 1, "emitted_frame": 2, "confidence": 1.0,
               "trigger": {"subject": "hand_1", "predicate": "holding", "object": format!("{obj}_9")},
               "pre": [rel(from, "plate_2")], "add": [rel(to, "plate_2")], "del": [rel(from, "plate_2")]})
    };
    let obj = |class: &str| json!({"id": 9, "class": class, "kind": "movable"});
    let (o0, f0, t0) = parse(&t[0]);
    let (o1, f1, t1) = parse(&t[1]);
    let wrong = if t1 == "inside" { "left_of" } else { "inside" };
    let report = json!({
        "version": 1, "domain": "d", "schemas": ["s"], "schema_support": [3],
        "demonstrations": 1, "conflicts": [],
        "actions": [action(&o0, &f0, &t0), action(&o1, &f1, wrong), action("spoon", "below", "inside")],
        "objects": {"hand_1": {"id": 1, "class": "hand", "kind": "agent"}, "plate_2": {"id": 2, "class": "plate", "kind": "static"},
                    format!("{o0}_9"): obj(&o0), format!("{o1}_9"): obj(&o1), "spoon_9": obj("spoon"), "x_9": obj(&o0)},
    });
    // the subject of the relations is the moved object
    let mut report = report;
    for a in report["actions"].as_array_mut().unwrap() {
        let obj = a["trigger"]["object"].clone();
        for part in ["pre", "add", "del"] {
            for r in a[part].as_array_mut().unwrap() {
                r["subject"] = obj.clone();
            }
        }
    }
    let rp = d.join("report.json");
    std::fs::write(&rp, report.to_string()).unwrap();
    let v: Value = serde_json::from_str(&ok(&[
        "eval",
        "--truth",
        d.join("truth.json").to_str().unwrap(),
        "--report",
        rp.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    assert_eq!(
        (
            v["total"]["tp"].as_u64(),
            v["total"]["fp"].as_u64(),
            v["total"]["fn"].as_u64()
        ),
        (Some(1), Some(2), Some(1)),
        "{v:#}"
    );
    assert_eq!(v["total"]["action_accuracy"], 0.0);
    // mismatched numbers of files are a usage error
    let o = run(&[
        "eval",
        "--truth",
        d.join("truth.json").to_str().unwrap(),
        "--truth",
        "x",
        "--report",
        rp.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn demo_runs_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&[
        "demo",
        "--out",
        dir.path().to_str().unwrap(),
        "--perfect-skills",
    ]);
    assert!(out.contains("learned 4 actions"), "{out}");
    assert!(out.contains("the whole sequence is right"), "{out}");
    // Phase II through an in-process bank: with skills that always work, every action
    // is done on the first attempt and the table ends as demonstrated.
    assert!(
        out.contains("Phase II: reproducing with the policy bank at ws://127.0.0.1:"),
        "{out}"
    );
    assert_eq!(out.matches("(1 attempt,").count(), 4, "{out}");
    assert!(out.contains("task succeeded"), "{out}");
    for f in [
        "frames.jsonl",
        "truth.json",
        "domain.pddl",
        "problem.pddl",
        "ontology.json",
        "report.json",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
}

#[test]
fn demo_served_runs_phase_two_through_grasp_serve() {
    // The same demonstration, with Phase II through the robot's path: `grasp serve` on a
    // loopback port and the simulated table as its robot. With skills that always work,
    // each action takes its pick and its place once, and the table ends as demonstrated;
    // two knives give the served orchestrator two instances of one class.
    for objects in [None, Some("fork,knife,knife,spoon")] {
        let dir = tempfile::tempdir().unwrap();
        let mut args = vec![
            "demo",
            "--out",
            dir.path().to_str().unwrap(),
            "--perfect-skills",
            "--served",
        ];
        if let Some(o) = objects {
            args.extend(["--objects", o]);
        }
        let out = ok(&args);
        assert!(out.contains("Phase II, served: grasp serve"), "{out}");
        let learned: usize = out
            .split("learned ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("the learned count");
        assert!(
            out.contains(&format!("{learned}/{learned} actions done")),
            "{out}"
        );
        assert_eq!(out.matches(" ok, place_").count(), learned, "{out}");
        assert!(!out.contains("failed ["), "{out}");
        assert!(out.contains("task succeeded"), "{out}");
    }
    let o = run(&["demo", "--served", "--view", "--out", "/nonexistent"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn learned_dinner_domains_pass_val_and_fast_downward() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    for seed in [1u64, 7, 12] {
        let dir = tempfile::tempdir().unwrap();
        sim_and_learn(dir.path(), seed, 5);
        let out = dir.path().join("out");
        let p = val("Parser")
            .arg(out.join("domain.pddl"))
            .arg(out.join("problem.pddl"))
            .output()
            .unwrap();
        assert!(
            text(&p).contains("Errors: 0, warnings: 0"),
            "seed {seed}: {}",
            text(&p)
        );
        let plan = out.join("plan.txt");
        let fd = Command::new(python())
            .arg(fast_downward())
            .arg("--plan-file")
            .arg(&plan)
            .args(["--alias", "lama-first"])
            .arg(out.join("domain.pddl"))
            .arg(out.join("problem.pddl"))
            .current_dir(&out)
            .output()
            .unwrap();
        assert_eq!(fd.status.code(), Some(0), "seed {seed}: {}", text(&fd));
        let v = val("Validate")
            .arg(out.join("domain.pddl"))
            .arg(out.join("problem.pddl"))
            .arg(&plan)
            .output()
            .unwrap();
        assert!(
            v.status.success() && text(&v).contains("Plan valid"),
            "seed {seed}: {}",
            text(&v)
        );
    }
}

#[test]
fn several_demonstrations_merge_into_one_domain() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut frames = Vec::new();
    let mut total = 0;
    for seed in [1u64, 2, 3] {
        let d = dir.path().join(format!("d{seed}"));
        let o = ok(&[
            "sim",
            "--out",
            d.to_str().unwrap(),
            "--seed",
            &seed.to_string(),
            "--actions",
            "4",
        ]);
        assert!(o.contains("4 true actions"), "{o}");
        total += 4;
        frames.push(d.join("frames.jsonl").display().to_string());
    }
    let out = dir.path().join("out");
    let mut args = vec!["learn".to_string()];
    args.extend(frames.iter().cloned());
    args.extend(["--out".into(), out.display().to_string(), "--quiet".into()]);
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["demonstrations"], 3);
    assert_eq!(r["extra"]["merge"], "sam");
    let support: u64 = r["schema_support"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(support, total, "every observation behind some schema");
    // SAM: one schema per (object class, destination): at most 3 x 3.
    let schemas = r["schemas"].as_array().unwrap().len();
    assert!((1..=9).contains(&schemas), "{schemas}");
    let p = val("Parser")
        .arg(out.join("domain.pddl"))
        .arg(out.join("problem.pddl"))
        .output()
        .unwrap();
    assert!(text(&p).contains("Errors: 0, warnings: 0"), "{}", text(&p));
    let fd = Command::new(python())
        .arg(fast_downward())
        .args([
            "--plan-file",
            out.join("plan.txt").to_str().unwrap(),
            "--alias",
            "lama-first",
        ])
        .arg(out.join("domain.pddl"))
        .arg(out.join("problem.pddl"))
        .current_dir(&out)
        .output()
        .unwrap();
    assert_eq!(fd.status.code(), Some(0), "{}", text(&fd));
}

#[test]
fn grasp_plan_solves_learned_problems_and_val_accepts_the_plans() {
    if !grasp_test_support::tools_wanted("Fast Downward and VAL in .venv (GRASP_PYTHON)") {
        return;
    }
    for seed in [2u64, 8] {
        let dir = tempfile::tempdir().unwrap();
        sim_and_learn(dir.path(), seed, 5);
        let out = dir.path().join("out");
        let plan = out.join("grasp-plan.txt");
        ok(&[
            "plan",
            "--domain",
            out.join("domain.pddl").to_str().unwrap(),
            "--problem",
            out.join("problem.pddl").to_str().unwrap(),
            "--out",
            plan.to_str().unwrap(),
        ]);
        let v = val("Validate")
            .arg(out.join("domain.pddl"))
            .arg(out.join("problem.pddl"))
            .arg(&plan)
            .output()
            .unwrap();
        assert!(
            v.status.success() && text(&v).contains("Plan valid"),
            "seed {seed}: {}",
            text(&v)
        );
        // Unsolvable: ask for the plate inside itself, which no action brings about.
        let problem = std::fs::read_to_string(out.join("problem.pddl")).unwrap();
        let plate = problem
            .lines()
            .find_map(|l| l.trim().strip_suffix(" - plate"))
            .expect("a plate object")
            .to_owned();
        let goal_at = problem.find("(:goal (and").unwrap() + "(:goal (and".len();
        let bad = format!(
            "{}\n    (inside {plate} {plate}){}",
            &problem[..goal_at],
            &problem[goal_at..]
        );
        let bp = out.join("bad.pddl");
        std::fs::write(&bp, bad).unwrap();
        let o = run(&[
            "plan",
            "--domain",
            out.join("domain.pddl").to_str().unwrap(),
            "--problem",
            bp.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(11), "seed {seed}: {}", text(&o));
        assert!(
            text(&o).to_lowercase().contains("unsolvable"),
            "{}",
            text(&o)
        );
    }
}

#[test]
fn unknown_keys_of_a_scenario_config_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("scenario.json");
    std::fs::write(&cfg, r#"{"scenario": "dinner", "actions": 2, "noize": {}}"#).unwrap();
    let o = grasp()
        .args([
            "sim",
            "--out",
            dir.path().join("o").to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown field `noize`"));
}

#[test]
fn eval_reference_matches_by_effects_and_scores_moves() {
    // Per-class schemas under other names against the shipped kind-level reference: the
    // knife schema has every delete (3 true moves: knife from below, left of, right of
    // to inside); the spoon schema forgets two deletes, so from left of or right of the
    // spoon ends up in two places (2 wrong moves) and only below -> inside is right.
    let dir = tempfile::tempdir().unwrap();
    let learned = dir.path().join("domain.pddl");
    std::fs::write(
        &learned,
        "(define (domain g) (:requirements :strips :typing :negative-preconditions)
  (:types agent movable static - object fork knife spoon - movable hand - agent plate - static)
  (:predicates (below ?x0 - object ?x1 - object) (inside ?x0 - object ?x1 - object)
    (left_of ?x0 - object ?x1 - object) (right_of ?x0 - object ?x1 - object))
  (:action k_in
    ; trigger: (holding ?a ?o)
    :parameters (?a - hand ?o - knife ?p - plate) :precondition (not (inside ?o ?p))
    :effect (and (inside ?o ?p) (not (below ?o ?p)) (not (left_of ?o ?p)) (not (right_of ?o ?p))))
  (:action s_in
    ; trigger: (holding ?a ?o)
    :parameters (?a - hand ?o - spoon ?p - plate) :precondition (not (inside ?o ?p))
    :effect (and (inside ?o ?p) (not (below ?o ?p)))))",
    )
    .unwrap();
    let reference = workspace().join("crates/grasp-sim/data/dinner_reference.pddl");
    let args = [
        "eval",
        "--reference",
        reference.to_str().unwrap(),
        "--domain",
        learned.to_str().unwrap(),
    ];
    let mut json_args = args.to_vec();
    json_args.push("--json");
    let v: Value = serde_json::from_str(&ok(&json_args)).unwrap();
    let s = &v[0];
    let pairs: Vec<(String, String)> = s["score"]["actions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["found_in"] == "both")
        .map(|a| {
            (
                a["action"].as_str().unwrap().to_owned(),
                a["matched"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    assert_eq!(
        pairs,
        [
            ("k_in".to_owned(), "holding_inside".to_owned()),
            ("s_in".to_owned(), "holding_inside".to_owned())
        ]
    );
    let t = &s["transition_summary"];
    assert_eq!(
        (t["tp"].as_u64(), t["fp"].as_u64(), t["fn"].as_u64()),
        (Some(4), Some(2), Some(23)),
        "{t:#}"
    );
    let table = ok(&args);
    assert!(table.contains("moves"), "{table}");
    assert!(
        table.contains("wrong move: spoon left_of the plate -> {left_of, inside}"),
        "{table}"
    );
}

/// Issue 25 rows 8 and 18: `grasp eval --reference` scored a domain whose types form a
/// cycle (exit 0), and kept a score per matched pair of look-alike schemas (memory with
/// the square of their number: 4 GB at 1,000, an abort at 2,000). Now the planner's
/// checks refuse the cycle and the pairs are bounded, both exit 2 naming what is wrong.
#[test]
fn eval_reference_refuses_type_cycles_and_bounds_look_alike_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let reference = workspace().join("crates/grasp-sim/data/dinner_reference.pddl");
    let cyclic = dir.path().join("cyclic.pddl");
    std::fs::write(
        &cyclic,
        "(define (domain g) (:requirements :strips :typing)
  (:types a - b b - a hand plate - object)
  (:predicates (left_of ?x0 - object ?x1 - object))
  (:action to_left
    ; trigger: (holding ?h ?o)
    :parameters (?h - hand ?o - a ?p - plate) :precondition (and)
    :effect (left_of ?o ?p)))",
    )
    .unwrap();
    for (r, d) in [(&reference, &cyclic), (&cyclic, &reference)] {
        let o = run(&[
            "eval",
            "--reference",
            r.to_str().unwrap(),
            "--domain",
            d.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(
            text(&o).contains("cyclic.pddl:2:")
                && text(&o).contains("error: the type hierarchy has a cycle"),
            "{}",
            text(&o)
        );
    }
    // 101 schemas that all move to the left of the plate: 10,201 matched pairs.
    let acts: String = (0..101)
        .map(|i| {
            format!(
                "(:action left_{i} ; trigger: (holding ?a ?o)
                   :parameters (?a - hand ?o - movable ?p - plate)
                   :precondition (p{i} ?o) :effect (left_of ?o ?p))\n"
            )
        })
        .collect();
    let preds: String = (0..101).map(|i| format!("(p{i} ?x - object)")).collect();
    let alike = dir.path().join("alike.pddl");
    std::fs::write(
        &alike,
        format!(
            "(define (domain g) (:requirements :strips :typing)
  (:types agent movable static - object knife - movable hand - agent plate - static)
  (:predicates (left_of ?x0 - object ?x1 - object) {preds})
  {acts})"
        ),
    )
    .unwrap();
    let o = run(&[
        "eval",
        "--reference",
        alike.to_str().unwrap(),
        "--domain",
        alike.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("alike.pddl against ")
            && text(&o).contains("above the bound of 10000 for scoring"),
        "{}",
        text(&o)
    );
}

#[test]
fn bench_models_prints_grasp_beside_sam() {
    if !grasp_test_support::tools_wanted("n-sam in .venv (GRASP_PYTHON)") {
        return;
    }
    // n-sam must be in the Python (scripts/setup-python): without it the bench fails.
    let py = python();
    let out = ok(&[
        "bench",
        "models",
        "--demos",
        "1",
        "--runs",
        "1",
        "--length",
        "2",
        "--python",
        py.to_str().unwrap(),
    ]);
    for learner in ["grasp", "sam"] {
        assert!(
            out.lines()
                .any(|l| l.contains(learner) && l.contains("moves")),
            "{out}"
        );
    }
    let o = run(&[
        "bench",
        "models",
        "--demos",
        "1",
        "--runs",
        "1",
        "--length",
        "2",
        "--python",
        "/nonexistent/python",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("setup-python"), "{}", text(&o));
}
