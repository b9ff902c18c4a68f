//! A robot scene seen as boxes only (issue 26, part 4): a `gripper` whose box is about
//! four times the held object's, five containers of class `bin` (one source, four
//! compartments), four objects moved one by one into distinct compartments
//! (`grasp_sim::bins`). The real `grasp learn`, with no `--config` and only the
//! stream's header naming the agent class, must learn the true moves with the true
//! source and destination container instances, and a non-empty init and goal.

mod common;
use common::*;
use grasp_sim::bins::{self, BinsConfig, BinsDemo};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// `pred(subject, object)` of an atom of the report.
fn atom(v: &Value) -> (String, String, String) {
    (
        v["predicate"].as_str().unwrap().to_owned(),
        v["subject"].as_str().unwrap().to_owned(),
        v["object"].as_str().unwrap().to_owned(),
    )
}

/// The id in a problem object name `bin_3`.
fn id_of(name: &str) -> u64 {
    name.rsplit('_').next().unwrap().parse().unwrap()
}

/// Learns `demo` with `grasp learn` and `extra` flags; returns the output folder, the
/// report and stderr.
fn learn(demo: &BinsDemo, dir: &Path, extra: &[&str]) -> (std::path::PathBuf, Value, String) {
    let frames = dir.join("frames.jsonl");
    demo.write_frames(std::fs::File::create(&frames).unwrap())
        .unwrap();
    let out = dir.join("out");
    let mut args = vec![
        "learn",
        frames.to_str().unwrap(),
        "--quiet",
        "--timeline",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    let report = json(&out.join("report.json"));
    (out, report, err)
}

/// Each learned node's true id: the input's ids when the frames carry them, else the
/// true object or container whose box is nearest the track's boxes on the timeline.
fn true_ids(demo: &BinsDemo, out: &Path) -> BTreeMap<u64, u64> {
    // Where each track was: its boxes on the timeline, by frame.
    let mut tracks: BTreeMap<u64, Vec<(u64, [f64; 4])>> = BTreeMap::new();
    for line in std::fs::read_to_string(out.join("timeline.jsonl"))
        .unwrap()
        .lines()
    {
        let v: Value = serde_json::from_str(line).unwrap();
        if let Some(b) = v.get("b") {
            let f = b[0].as_u64().unwrap();
            for r in b[1].as_array().unwrap() {
                let r = r.as_array().unwrap();
                let n = r[0].as_u64().unwrap();
                let c = |i: usize| r[i].as_f64().unwrap();
                tracks
                    .entry(n)
                    .or_default()
                    .push((f, [c(1), c(2), c(3), c(4)]));
            }
        }
    }
    assert!(!tracks.is_empty(), "the timeline has the tracks' boxes");
    let mut map = BTreeMap::new();
    for (n, boxes) in tracks {
        // The truth's object nearest the track's box, at the track's first frame.
        let (f, b) = boxes[0];
        let frame = &demo.frames[f as usize];
        let centre = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
        let best = frame
            .objects
            .iter()
            .min_by(|x, y| {
                let d = |o: &grasp_core::Object| {
                    let (cx, cy) = o.bbox.center();
                    (cx - centre.0).powi(2) + (cy - centre.1).powi(2)
                };
                d(x).total_cmp(&d(y))
            })
            .unwrap();
        if let Some(id) = best.id {
            map.insert(n, id);
        }
    }
    map
}

/// The checks of the target on one run.
fn check_true_moves(demo: &BinsDemo, out: &Path, report: &Value, ids: &BTreeMap<u64, u64>) {
    let truth = |name: &str| -> u64 {
        let n = id_of(name);
        *ids.get(&n).unwrap_or(&n)
    };
    let acts = report["actions"].as_array().unwrap();
    let learned: Vec<(String, u64, u64, u64)> = acts
        .iter()
        .map(|a| {
            let (p, agent, obj) = atom(&a["trigger"]);
            assert_eq!(p, "holding");
            assert!(agent.starts_with("gripper_"), "{agent}");
            let place = |k: &str| -> Vec<u64> {
                a[k].as_array()
                    .unwrap()
                    .iter()
                    .map(atom)
                    .filter(|(p, s, _)| p == "inside" && *s == obj)
                    .map(|(_, _, o)| truth(&o))
                    .collect()
            };
            let (from, to) = (place("pre"), place("add"));
            assert_eq!(from.len(), 1, "one source container: {a}");
            assert_eq!(to.len(), 1, "one destination container: {a}");
            let class = obj.rsplit_once('_').unwrap().0.to_owned();
            (class, truth(&obj), from[0], to[0])
        })
        .collect();
    let expected: Vec<(String, u64, u64, u64)> = demo
        .moves
        .iter()
        .map(|m| (m.object.clone(), m.object_id, m.from, m.to))
        .collect();
    assert_eq!(learned, expected, "the learned moves are the true ones");
    // Four distinct compartments, none the source.
    let mut dests: Vec<u64> = learned.iter().map(|m| m.3).collect();
    dests.sort();
    dests.dedup();
    assert_eq!(dests.len(), 4);
    assert!(!dests.contains(&demo.containers[0].id));

    // The problem: init places every object in the source bin, the goal in its
    // compartment.
    let problem = std::fs::read_to_string(out.join("problem.pddl")).unwrap();
    let section = |from: &str, to: &str| {
        let a = problem.find(from).unwrap();
        let b = problem[a..].find(to).map_or(problem.len(), |i| a + i);
        problem[a..b].to_owned()
    };
    let (init, goal) = (section("(:init", "(:goal"), section("(:goal", "\n\n"));
    let places = |s: &str| -> Vec<(u64, u64)> {
        s.lines()
            .filter_map(|l| {
                let l = l.trim().trim_start_matches("(and").trim();
                let l = l.strip_prefix("(inside ")?;
                let mut w = l.trim_end_matches(')').split_whitespace();
                Some((truth(w.next()?), truth(w.next()?)))
            })
            .collect()
    };
    let mut init_places = places(&init);
    init_places.sort();
    let mut goal_places = places(&goal);
    goal_places.sort();
    let mut want_init: Vec<(u64, u64)> = demo.moves.iter().map(|m| (m.object_id, m.from)).collect();
    want_init.sort();
    let mut want_goal: Vec<(u64, u64)> = demo.moves.iter().map(|m| (m.object_id, m.to)).collect();
    want_goal.sort();
    assert_eq!(init_places, want_init, "init: {init}");
    assert_eq!(goal_places, want_goal, "goal: {goal}");
}

#[test]
fn box_only_robot_scene_learns_the_true_moves_and_containers() {
    // The last: a gripper box sixteen times the can's (IoU about 0.06, robosuite's).
    for (ids, seed, gripper_scale) in [
        (true, 1, 1.0),
        (false, 2, 1.0),
        (true, 3, 1.0),
        (false, 4, 2.0),
    ] {
        let cfg = BinsConfig {
            ids,
            gripper_scale,
            ..BinsConfig::default()
        };
        let demo = bins::generate(&cfg, seed).unwrap();
        assert_eq!(
            demo.header.agent_classes.as_deref(),
            Some(&["gripper".to_owned()][..])
        );
        let tmp = tempfile::tempdir().unwrap();
        let (out, report, err) = learn(&demo, tmp.path(), &[]);
        assert!(!err.contains("hint:"), "ids {ids}, seed {seed}: {err}");
        let map = if ids {
            BTreeMap::new()
        } else {
            true_ids(&demo, &out)
        };
        check_true_moves(&demo, &out, &report, &map);
        // The report records the rules used.
        let qsr = &report["extra"]["config"]["qsr"];
        assert_eq!(qsr["rules"], "containers", "{qsr}");
        assert_eq!(qsr["holding_cover"], 0.5, "{qsr}");
        assert_eq!(report["extra"]["config"]["agent_classes"][0], "gripper");
    }
}

/// The paper's rules stay one flag away, and on this scene they say why they learn
/// nothing: the reference class is not in the stream, naming the classes seen.
#[test]
fn the_paper_rules_on_a_robot_scene_say_why_nothing_was_learned() {
    let demo = bins::generate(&BinsConfig::default(), 1).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (_out, report, err) = learn(&demo, tmp.path(), &["--qsr-rules", "paper"]);
    assert!(report["actions"].as_array().unwrap().is_empty());
    assert!(err.contains("hint: "), "{err}");
    assert!(
        err.contains("reference class `plate` not in the stream")
            && err.contains("classes seen: bin, bread, can, cereal, gripper, milk"),
        "{err}"
    );
    assert!(
        report["extra"]["config"]["qsr"].get("rules").is_none()
            || report["extra"]["config"]["qsr"]["rules"] == "paper"
    );
    // With the bins as the paper's reference, holding by IoU: the reference flips
    // between the five bins, so no move is learned right.
    let tmp = tempfile::tempdir().unwrap();
    let (_out, report, _err) = learn(
        &demo,
        tmp.path(),
        &["--qsr-rules", "paper", "--reference-class", "bin"],
    );
    let right = report["actions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| {
            let inside = |k: &str| {
                a[k].as_array()
                    .unwrap()
                    .iter()
                    .map(atom)
                    .filter(|(p, _, _)| p == "inside")
                    .map(|(_, _, o)| id_of(&o))
                    .collect::<Vec<_>>()
            };
            let (_, _, obj) = atom(&a["trigger"]);
            demo.moves.iter().any(|m| {
                m.object_id == id_of(&obj) && inside("pre") == [m.from] && inside("add") == [m.to]
            })
        })
        .count();
    assert!(right < demo.moves.len(), "{right} right");
}

/// A gripper that never covers an object: the hint says nothing was held and by which
/// rule QSR holds.
#[test]
fn a_gripper_that_holds_nothing_is_told_the_holding_rule() {
    let mut demo = bins::generate(&BinsConfig::default(), 4).unwrap();
    let gripper = demo.vocab.classes.get(bins::GRIPPER).unwrap();
    for f in &mut demo.frames {
        for o in &mut f.objects {
            if o.class == gripper {
                o.bbox = grasp_core::BBox::from([0.0, 0.0, 20.0, 20.0]);
            }
        }
    }
    let tmp = tempfile::tempdir().unwrap();
    let (_out, report, err) = learn(&demo, tmp.path(), &[]);
    assert!(report["actions"].as_array().unwrap().is_empty());
    assert!(
        err.contains("never held anything")
            && err.contains("QSR holds by the share of the object's own area the agent's box covers, at least 0.5"),
        "{err}"
    );
}
