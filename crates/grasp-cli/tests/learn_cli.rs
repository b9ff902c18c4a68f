//! `grasp learn` end to end, through the real binary.

mod common;
use common::*;
use serde_json::Value;
use std::io::Write;
use std::process::Stdio;

fn report(dir: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// `(trigger, pre, add, del)` of an action, as `pred(subject, object)` strings.
type ActionText = (String, Vec<String>, Vec<String>, Vec<String>);

fn actions(r: &Value) -> Vec<ActionText> {
    let t = |v: &Value| {
        format!(
            "{}({}, {})",
            v["predicate"].as_str().unwrap(),
            v["subject"].as_str().unwrap(),
            v["object"].as_str().unwrap()
        )
    };
    let ts = |v: &Value| v.as_array().unwrap().iter().map(t).collect::<Vec<_>>();
    r["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            (
                t(&a["trigger"]),
                ts(&a["pre"]),
                ts(&a["add"]),
                ts(&a["del"]),
            )
        })
        .collect()
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

#[test]
fn learns_the_kitchen_fixture() {
    // 400 noisy frames: three moves (see tests/fixtures/make_kitchen.py), a one-frame
    // relation flicker, a one-frame false "holding" and missed detections.
    let dir = tempfile::tempdir().unwrap();
    let out = run(&[
        "learn",
        fixture("kitchen.jsonl").to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let got = actions(&report(dir.path()));
    let want = vec![
        (
            "holding(person_1, glass_2)".to_string(),
            s(&["on(glass_2, table_3)"]),
            s(&["on(glass_2, shelf_4)"]),
            s(&["on(glass_2, table_3)"]),
        ),
        (
            "holding(person_1, cup_5)".to_string(),
            s(&["on(cup_5, table_3)"]),
            s(&["in(cup_5, sink_6)"]),
            s(&["on(cup_5, table_3)"]),
        ),
        (
            "holding(person_1, glass_2)".to_string(),
            s(&["on(glass_2, shelf_4)"]),
            s(&["on(glass_2, table_3)"]),
            s(&["on(glass_2, shelf_4)"]),
        ),
    ];
    assert_eq!(got, want);
    let r = report(dir.path());
    // The true holding spans are 60-110, 170-220 and 280-330; refinement confirms
    // them theta - 1 = 2 frames late.
    let spans: Vec<(u64, u64)> = r["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            (
                a["start_frame"].as_u64().unwrap(),
                a["end_frame"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(spans, [(62, 112), (172, 222), (282, 332)]);
    let onto: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("ontology.json")).unwrap())
            .unwrap();
    assert_eq!(onto["classes"]["glass"], "movable");
    assert_eq!(onto["classes"]["cup"], "movable");
    assert_eq!(onto["classes"]["table"], "static");
    assert_eq!(onto["classes"]["person"], "agent");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("3 actions"), "{stdout}");
}

#[test]
fn reads_standard_input() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = grasp()
        .args([
            "learn",
            "-",
            "--out",
            dir.path().to_str().unwrap(),
            "--quiet",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&std::fs::read(fixture("kitchen.jsonl")).unwrap())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    assert_eq!(actions(&report(dir.path())).len(), 3);
    assert!(out.stdout.is_empty(), "--quiet prints nothing");
}

#[test]
fn literal_mode_is_available() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(&[
        "learn",
        fixture("kitchen.jsonl").to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
        "--mode",
        "literal",
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    // Each object is held for 50 frames > 2 zeta: the literal per-frame algorithm
    // never sees "before" and "after" in one window (see extract.rs).
    assert_eq!(actions(&report(dir.path())).len(), 0);
    let out = run(&[
        "learn",
        fixture("kitchen.jsonl").to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
        "--mode",
        "literal",
        "--zeta",
        "30",
        "--quiet",
    ]);
    assert!(out.status.success());
    assert_eq!(actions(&report(dir.path())).len(), 3);
}

#[test]
fn bad_input_names_the_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut text_in = std::fs::read_to_string(fixture("kitchen.jsonl")).unwrap();
    // Line 13 is frame 11: invert a box there.
    let mut lines: Vec<String> = text_in.lines().map(str::to_owned).collect();
    let mut f: Value = serde_json::from_str(&lines[12]).unwrap();
    f["objects"][2]["box"] = serde_json::json!([10, 10, 5, 20]);
    lines[12] = f.to_string();
    text_in = lines.join("\n");
    let input = dir.path().join("bad.jsonl");
    std::fs::write(&input, text_in).unwrap();
    let out_dir = dir.path().join("out");
    let out = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("line 13 (frame 11), objects[2].box: x2 < x1"),
        "{err}"
    );
    assert!(!out_dir.exists(), "no output on error");
}

#[test]
fn lenient_mode_drops_and_warns() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("bad.jsonl");
    let mut lines: Vec<String> = std::fs::read_to_string(fixture("kitchen.jsonl"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    let mut f: Value = serde_json::from_str(&lines[12]).unwrap();
    f["objects"][2]["box"] = serde_json::json!([10, 10, 5, 20]);
    lines[12] = f.to_string();
    std::fs::write(&input, lines.join("\n")).unwrap();
    let out = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
        "--lenient",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("dropped 1 objects"),
        "{}",
        text(&out)
    );
}

#[test]
fn help_explains_every_flag() {
    let out = run(&["learn", "--help"]);
    assert!(out.status.success());
    let h = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--out",
        "--format",
        "--theta",
        "--sigma",
        "--zeta",
        "--alpha",
        "--rel-threshold",
        "--decay",
        "--remove-below",
        "--node-ttl",
        "--layers",
        "--mode",
        "--agent-classes",
        "--lenient",
        "--config",
    ] {
        assert!(h.contains(flag), "{flag} missing from --help");
    }
}

#[test]
fn config_file_round_trips_and_flags_override_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(&["learn", "-", "--out", "x", "--print-config", "--theta", "5"]);
    assert!(out.status.success(), "{}", text(&out));
    let cfg = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(cfg.contains("theta = 5"), "{cfg}");
    let p = dir.path().join("c.toml");
    std::fs::write(&p, &cfg).unwrap();
    let out = run(&[
        "learn",
        "-",
        "--out",
        "x",
        "--print-config",
        "--config",
        p.to_str().unwrap(),
        "--zeta",
        "4",
    ]);
    let cfg2 = String::from_utf8_lossy(&out.stdout);
    assert!(
        cfg2.contains("theta = 5") && cfg2.contains("zeta = 4"),
        "{cfg2}"
    );
    let out = run(&["learn", "-", "--out", "x", "--alpha", "1.5"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("alpha = 1.5"));
}

#[test]
fn a_stream_without_ids_is_tracked() {
    // The kitchen fixture with ids removed: relations then refer to positions, and
    // OC-SORT gives the ids (in order of first detection, as the originals were).
    let dir = tempfile::tempdir().unwrap();
    let mut lines = Vec::new();
    for line in std::fs::read_to_string(fixture("kitchen.jsonl"))
        .unwrap()
        .lines()
    {
        let mut v: Value = serde_json::from_str(line).unwrap();
        if let Some(objs) = v.get_mut("objects").and_then(Value::as_array_mut) {
            let ids: Vec<u64> = objs.iter().map(|o| o["id"].as_u64().unwrap()).collect();
            for o in objs.iter_mut() {
                o.as_object_mut().unwrap().remove("id");
            }
            for r in v["relations"].as_array_mut().unwrap() {
                for end in ["subject", "object"] {
                    let id = r[end].as_u64().unwrap();
                    r[end] = ids.iter().position(|&x| x == id).unwrap().into();
                }
            }
        }
        lines.push(v.to_string());
    }
    let input = dir.path().join("noids.jsonl");
    std::fs::write(&input, lines.join("\n")).unwrap();
    let out = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let got = actions(&report(&dir.path().join("o")));
    let with_ids = tempfile::tempdir().unwrap();
    let out = run(&[
        "learn",
        fixture("kitchen.jsonl").to_str().unwrap(),
        "--out",
        with_ids.path().to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success());
    assert_eq!(got, actions(&report(with_ids.path())));
}

#[test]
fn actions_stream_out_while_the_demonstration_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let online = dir.path().join("actions.jsonl");
    let out = run(&[
        "learn",
        fixture("kitchen.jsonl").to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
        "--actions-jsonl",
        online.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let lines: Vec<Value> = std::fs::read_to_string(&online)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let r = report(dir.path());
    let want = r["actions"].as_array().unwrap();
    assert_eq!(lines.len(), want.len());
    for (got, want) in lines.iter().zip(want) {
        for key in [
            "trigger",
            "pre",
            "add",
            "del",
            "start_frame",
            "end_frame",
            "emitted_frame",
        ] {
            assert_eq!(got[key], want[key], "{key}");
        }
        // emitted zeta = 10 frames after the trigger ended, long before frame 399
        assert_eq!(
            got["emitted_frame"].as_u64().unwrap(),
            got["end_frame"].as_u64().unwrap() + 10
        );
    }
}

#[test]
fn with_the_action_stream_on_stdout_stdout_carries_only_json_lines() {
    // The README's pipeline `grasp learn … --actions-jsonl - | grasp run --actions -`
    // without --quiet: the summary must not reach the stream.
    let dir = tempfile::tempdir().unwrap();
    let out = run(&[
        "learn",
        fixture("kitchen.jsonl").to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
        "--actions-jsonl",
        "-",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8(out.stdout.clone()).unwrap();
    let n = report(dir.path())["actions"].as_array().unwrap().len();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), n, "{stdout}");
    for l in lines {
        grasp_domain::StreamAction::from_json(l).unwrap_or_else(|e| panic!("{e}: {l}"));
    }
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("actions"),
        "the summary goes to stderr: {stderr}"
    );
}

// Hostile-input regressions (each failed before its fix).

fn kitchen_lines() -> Vec<String> {
    std::fs::read_to_string(fixture("kitchen.jsonl"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

/// Runs `grasp learn FILE --out DIR/o --quiet EXTRA...` on `bytes`.
fn learn_bytes(bytes: &[u8], extra: &[&str]) -> (std::process::Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.jsonl");
    std::fs::write(&input, bytes).unwrap();
    let out_dir = dir.path().join("o");
    let mut args = vec![
        "learn",
        input.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    (o, dir)
}

#[test]
fn a_missing_input_file_exits_2_with_its_path() {
    let out = run(&["learn", "/nonexistent/frames.jsonl", "--out", "/tmp/x"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("/nonexistent/frames.jsonl"),
        "{}",
        text(&out)
    );
    let out = run(&[
        "learn",
        "-",
        "--print-config",
        "--config",
        "/nonexistent/c.toml",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("/nonexistent/c.toml"), "{}", text(&out));
}

#[test]
fn an_fps_that_is_not_a_positive_rate_exits_2() {
    let frames = "{\"frame\": 0, \"objects\": []}\n{\"frame\": 1, \"objects\": []}\n";
    for fps in ["0", "nan", "-1", "inf"] {
        let arg = format!("--fps={fps}");
        let (out, _d) = learn_bytes(frames.as_bytes(), &[&arg]);
        assert_eq!(out.status.code(), Some(2), "--fps {fps}: {}", text(&out));
        assert!(text(&out).contains("--fps"), "{}", text(&out));
    }
}

#[test]
fn size_like_config_values_have_upper_bounds() {
    let dir = tempfile::tempdir().unwrap();
    for (toml, field, bound) in [
        (
            "[tracking.ocsort]\ndelta_t = 4000000000\n",
            "delta_t",
            "1000",
        ),
        (
            "[tracking.ocsort]\nmax_age = 4000000000\n",
            "max_age",
            "10000",
        ),
        (
            "[tracking.ocsort]\nmin_hits = 4000000000\n",
            "min_hits",
            "10000",
        ),
        (
            "[tracking]\nreid_window = 4000000000\n",
            "reid_window",
            "100000",
        ),
        ("[extract]\nzeta = 9223372036854775807\n", "zeta", "10000"),
        ("[extract]\nslack = 4000000000\n", "slack", "10000"),
        ("[graph]\ntheta = 4000000000\n", "theta", "10000"),
        (
            "[graph]\nhistory_frames = 4000000000\n",
            "history_frames",
            "100000",
        ),
    ] {
        let p = dir.path().join("c.toml");
        std::fs::write(&p, toml).unwrap();
        let out = run(&[
            "learn",
            "-",
            "--print-config",
            "--config",
            p.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{toml}: {}", text(&out));
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(field) && e.contains(bound), "{toml}: {e}");
    }
    let out = run(&[
        "learn",
        "-",
        "--print-config",
        "--tracker-max-age",
        "4000000000",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("max_age"), "{}", text(&out));
}

#[test]
fn unknown_config_keys_are_errors_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (toml, key) in [
        ("zetta = 3\n", "zetta"),
        ("[extract]\nzetta = 3\n", "zetta"),
        ("[graph]\nthetaa = 3\n", "thetaa"),
        ("[frame_graph]\nthreshold = 0.2\n", "threshold"),
        ("[tracking]\ngroupin = \"all\"\n", "groupin"),
        ("[tracking.ocsort]\ndeltat = 3\n", "deltat"),
        ("[qsr]\nreference = \"plate\"\n", "reference"),
        ("[qsr.inside]\nmargins = 0.1\n", "margins"),
        (
            "[qsr.direction]\nrule = \"sectors\"\nhalf_angle_deg = 30\nangle = 2\n",
            "angle",
        ),
    ] {
        let p = dir.path().join("c.toml");
        std::fs::write(&p, toml).unwrap();
        let out = run(&[
            "learn",
            "-",
            "--print-config",
            "--config",
            p.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{toml}: {}", text(&out));
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(key), "{toml}: {e}");
    }
    // A partial file still works.
    let p = dir.path().join("c.toml");
    std::fs::write(&p, "[extract]\nzeta = 4\n").unwrap();
    let out = run(&[
        "learn",
        "-",
        "--print-config",
        "--config",
        p.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
}

#[test]
fn print_config_needs_neither_frames_nor_out_and_reads_back() {
    let out = run(&["learn", "--print-config"]);
    assert!(out.status.success(), "{}", text(&out));
    let cfg = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(cfg.contains("zeta = 10"), "{cfg}");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.toml");
    std::fs::write(&p, &cfg).unwrap();
    let out = run(&["learn", "--print-config", "--config", p.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(String::from_utf8_lossy(&out.stdout), cfg);
    // Without --print-config both are still required.
    assert_eq!(run(&["learn", "--out", "x"]).status.code(), Some(2));
    assert_eq!(run(&["learn", "-"]).status.code(), Some(2));
}

#[test]
fn tracker_grouping_help_names_the_real_default() {
    let out = run(&["learn", "--help"]);
    let h = String::from_utf8_lossy(&out.stdout);
    let at = h.find("--tracker-grouping").unwrap();
    let help = &h[at..at + h[at..].find("--tracker-det-thresh").unwrap()];
    assert!(help.contains("[default: per-class"), "{help}");
    assert!(!help.contains("default: agents-apart"), "{help}");
}

#[test]
fn a_react_dump_with_frame_numbers_is_learned_as_react() {
    let mut text_in = String::from(
        "{\"header\": {\"classes\": [\"hand\", \"cup\"], \"predicates\": [\"on\", \"holding\"]}}\n",
    );
    for k in 0..20 {
        text_in += &format!("{{\"frame\": {k}, \"boxes\": [[0, 0, 10, 10], [5, 5, 20, 20]], \"pred_labels\": [1, 2], \"pred_scores\": [0.9, 0.8], \"rel_pair_idxs\": [[0, 1]], \"pred_rel_scores\": [[0.1, 0.1, 0.8]]}}\n");
    }
    let (out, dir) = learn_bytes(text_in.as_bytes(), &[]);
    assert!(out.status.success(), "{}", text(&out));
    let r = report(&dir.path().join("o"));
    let input = &r["extra"]["inputs"][0];
    assert_eq!(input["format"], "react-torch", "{r}");
}

#[test]
fn a_decreasing_time_names_the_line() {
    let mut lines = kitchen_lines();
    // Line 51 is frame 49: a glitch back to t = 0.5.
    let mut f: Value = serde_json::from_str(&lines[50]).unwrap();
    assert_eq!(f["frame"], 49);
    f["t"] = serde_json::json!(0.5);
    lines[50] = f.to_string();
    let (out, _d) = learn_bytes(lines.join("\n").as_bytes(), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("line 51 (frame 49), t:"),
        "{}",
        text(&out)
    );
    let (out, _d) = learn_bytes(lines.join("\n").as_bytes(), &["--lenient"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("dropped 1 frames with decreasing t"),
        "{}",
        text(&out)
    );
}

#[test]
fn non_utf8_names_the_line_and_a_bom_is_skipped() {
    let lines = kitchen_lines();
    let mut bytes = b"\xEF\xBB\xBF".to_vec();
    bytes.extend_from_slice(lines.join("\n").as_bytes());
    let (out, _d) = learn_bytes(&bytes, &[]);
    assert!(out.status.success(), "{}", text(&out));
    let mut bytes = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        bytes.extend_from_slice(l.as_bytes());
        if i == 4 {
            bytes.extend_from_slice(b" \xff");
        }
        bytes.push(b'\n');
    }
    let (out, _d) = learn_bytes(&bytes, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("line 5") && e.contains("UTF-8"), "{e}");
}

#[test]
fn lenient_drops_a_truncated_last_line() {
    let all = kitchen_lines().join("\n");
    let cut = &all.as_bytes()[..all.len() - 40];
    let (out, _d) = learn_bytes(cut, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let (out, dir) = learn_bytes(cut, &["--lenient"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("dropped 1 truncated last line"),
        "{}",
        text(&out)
    );
    assert_eq!(actions(&report(&dir.path().join("o"))).len(), 3);
}

#[test]
fn detections_per_frame_are_capped() {
    let objs: Vec<String> = (0..4097)
        .map(|i| {
            format!(
                "{{\"label\": \"cup\", \"box\": [{i}, 0, {}, 10], \"score\": 0.9}}",
                i + 5
            )
        })
        .collect();
    let line = format!("{{\"frame\": 0, \"objects\": [{}]}}\n", objs.join(", "));
    let (out, _d) = learn_bytes(line.as_bytes(), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("line 1 (frame 0), objects") && e.contains("cap of 4096"),
        "{e}"
    );
    let (out, _d) = learn_bytes(line.as_bytes(), &["--lenient"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("dropped 1 objects over the per-frame cap"),
        "{}",
        text(&out)
    );
}

/// The paper's settings (`--paper`: class-level lifting, observed from-places and
/// deletes, no negative preconditions, the agent parameter, slack 0) reproduce what
/// `grasp learn --slack 0` wrote before schemas generalized (fixtures/paper, made then).
#[test]
fn paper_settings_reproduce_the_class_level_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 3] = [
        ("dinner-s1", &["--actions", "4", "--seed", "1"]),
        ("dinner-s5", &["--actions", "6", "--seed", "5"]),
        ("kitchen-s3", &["--scenario", "kitchen", "--seed", "3"]),
    ];
    for (name, sim_args) in cases {
        let demo = tmp.path().join(format!("{name}-demo"));
        let mut args = vec!["sim", "--out", demo.to_str().unwrap()];
        args.extend_from_slice(sim_args);
        let o = run(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = tmp.path().join(name);
        let frames = demo.join("frames.jsonl");
        let o = run(&[
            "learn",
            frames.to_str().unwrap(),
            "--paper",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let pinned = fixture("paper").join(name);
        for f in ["domain.pddl", "problem.pddl", "ontology.json"] {
            assert_eq!(
                std::fs::read_to_string(out.join(f)).unwrap(),
                std::fs::read_to_string(pinned.join(f)).unwrap(),
                "{name}/{f}"
            );
        }
        let report = |p: &std::path::Path| {
            let mut v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(p.join("report.json")).unwrap())
                    .unwrap();
            let o = v.as_object_mut().unwrap();
            o.remove("evidence");
            o.remove("mutex_groups");
            let extra = o["extra"].as_object_mut().unwrap();
            extra.remove("seconds");
            for i in extra["inputs"].as_array_mut().unwrap() {
                i.as_object_mut().unwrap().remove("input");
            }
            extra["config"].as_object_mut().unwrap().remove("model");
            // where each object was (issue 26): not a paper output
            for obj in v["objects"].as_object_mut().unwrap().values_mut() {
                let obj = obj.as_object_mut().unwrap();
                for k in ["box", "last_box", "id_given"] {
                    obj.remove(k);
                }
            }
            v
        };
        assert_eq!(report(&out), report(&pinned), "{name}/report.json");
    }
}

/// `holding` and `Holding`, `next to` and `next_to` are one PDDL predicate, so they are
/// one relation from the reader on: a stream that spells a predicate two ways on
/// alternate frames learns what the stream with one spelling learns. Before the fold
/// the two spellings flickered against each other and every action was lost.
#[test]
fn predicates_spelled_two_ways_are_one_predicate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(&[
        "sim",
        "--scenario",
        "kitchen",
        "--seed",
        "3",
        "--out",
        d.join("sim").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let frames = std::fs::read_to_string(d.join("sim/frames.jsonl")).unwrap();
    let mixed: Vec<String> = frames
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i % 2 == 1 {
                l.replace("\"holding\":", "\"Holding\":")
                    .replace("\"next to\":", "\"next_to\":")
            } else {
                l.to_owned()
            }
        })
        .collect();
    let respelled = mixed.iter().filter(|l| l.contains("\"Holding\":")).count();
    assert!(respelled > 100, "{respelled} lines respelled");
    std::fs::write(d.join("mixed.jsonl"), mixed.join("\n") + "\n").unwrap();
    for (input, out) in [("sim/frames.jsonl", "one"), ("mixed.jsonl", "two")] {
        let o = run(&[
            "learn",
            d.join(input).to_str().unwrap(),
            "--out",
            d.join(out).to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", text(&o));
    }
    for f in ["domain.pddl", "problem.pddl"] {
        let one = std::fs::read_to_string(d.join("one").join(f)).unwrap();
        let two = std::fs::read_to_string(d.join("two").join(f)).unwrap();
        assert_eq!(one, two, "{f} differs");
    }
    let domain = std::fs::read_to_string(d.join("one/domain.pddl")).unwrap();
    assert!(
        domain.matches("(:action").count() >= 2,
        "the kitchen stream learns its moves:\n{domain}"
    );
}

/// A learn that finds no action says why on stderr (issue 25): no agent in view, or
/// agents that never held anything; one that learns says nothing more.
#[test]
fn a_demonstration_with_no_action_gets_a_hint_why() {
    let text = kitchen_lines().join("\n");
    let (o, _d) = learn_bytes(text.as_bytes(), &[]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("hint:"), "{err}");

    let (o, _d) = learn_bytes(text.as_bytes(), &["--agent-classes", "robot"]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("hint: ") && err.contains("no object of an agent class (robot) was in view"),
        "{err}"
    );

    // No relation from the person: it never holds anything.
    let unheld: Vec<String> = kitchen_lines()
        .iter()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            if let Some(rels) = v.get_mut("relations").and_then(Value::as_array_mut) {
                rels.retain(|r| r["subject"] != 1);
            }
            v.to_string()
        })
        .collect();
    let (o, d) = learn_bytes(unheld.join("\n").as_bytes(), &[]);
    assert!(o.status.success());
    assert_eq!(report(&d.path().join("o"))["actions"], Value::Array(vec![]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no action: agents were in view but never held anything"),
        "{err}"
    );
}
