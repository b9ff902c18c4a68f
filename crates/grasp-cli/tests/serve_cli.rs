//! `grasp serve` through the real binaries: `grasp sim-robot` completes episodes,
//! openpi's unmodified Python client drives a served task with native frames,
//! the LeRobot worker serves a tiny ACT policy through `grasp bank serve` (and six of
//! them from one process), and `grasp-lerobot robot` runs a LeRobot robot (a test double
//! of its API) to done.

mod common;
use common::*;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A `grasp serve --sim` child on a free loopback port, killed on drop.
type Served = ServerChild;

fn serve(report: &Path, extra: &[&str]) -> Served {
    let mut args = vec!["--actions", report.to_str().unwrap()];
    args.extend_from_slice(extra);
    serve_task(&args)
}

/// `grasp serve --sim` of the dinner skills with the task flags `task`.
fn serve_task(task: &[&str]) -> Served {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let skills = workspace().join("crates/grasp-bank/data/dinner_skills.toml");
    let child = grasp()
        .args([
            "serve",
            "--skills",
            skills.to_str().unwrap(),
            "--sim",
            "--listen",
            &format!("127.0.0.1:{port}"),
        ])
        .args(task)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let s = Served { child, port };
    let t = Instant::now();
    while !healthz(port) {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "grasp serve did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    s
}

fn sim_and_learn(dir: &Path, seed: &str, actions: &str) {
    let d = dir.to_str().unwrap();
    let o = run(&["sim", "--out", d, "--seed", seed, "--actions", actions]);
    assert!(o.status.success(), "{}", text(&o));
    let o = run(&[
        "learn",
        &format!("{d}/frames.jsonl"),
        "--out",
        &format!("{d}/out"),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn sim_robot_completes_episodes_through_grasp_serve() {
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "3");
    let s = serve(&dir.path().join("out/report.json"), &["--perfect-skills"]);
    let o = run(&[
        "sim-robot",
        "--server",
        &format!("ws://127.0.0.1:{}", s.port),
        "--episodes",
        "2",
        "--seed",
        "10",
        "--truth",
        dir.path().join("truth.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.matches("3/3 actions done").count(), 2, "{stdout}");
    assert_eq!(stdout.matches("task succeeded").count(), 2, "{stdout}");
    // Issue 25: the run ended without a summary; now its last line counts the
    // successes with their 95% Wilson interval.
    let (lo, hi) = grasp_experiments::stats::wilson(2, 2);
    let summary = format!(
        "2 of 2 episodes completed as demonstrated (100%, 95% Wilson interval {:.0}% to {:.0}%)",
        100.0 * lo,
        100.0 * hi
    );
    assert_eq!(stdout.lines().last(), Some(summary.as_str()), "{stdout}");
}

#[test]
fn served_goal_mode_plans_and_sim_robot_reaches_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "3");
    let out = dir.path().join("out");
    let s = serve_task(&[
        "--goal",
        out.join("problem.pddl").to_str().unwrap(),
        "--domain",
        out.join("domain.pddl").to_str().unwrap(),
        "--perfect-skills",
    ]);
    let o = run(&[
        "sim-robot",
        "--server",
        &format!("ws://127.0.0.1:{}", s.port),
        "--truth",
        dir.path().join("truth.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    // The goal's relations, `(left_of knife_3 plate_2)`: each is the effect of one
    // planned action in the served results, done with its pick and place skills.
    let problem = std::fs::read_to_string(out.join("problem.pddl")).unwrap();
    let goal = &problem[problem.find("(:goal").unwrap()..];
    let relations: Vec<(String, String)> = goal
        .lines()
        .filter_map(|l| {
            let l = l.trim().trim_start_matches('(');
            let mut w = l.split_whitespace();
            let (p, o) = (w.next()?, w.next()?);
            let class = o.rsplit_once('_')?.0;
            (p != ":goal" && p != "and").then(|| (p.to_owned(), class.to_owned()))
        })
        .collect();
    assert!(!relations.is_empty(), "{problem}");
    for (p, class) in &relations {
        let effect = format!("-> {p}({class}_");
        let line = stdout
            .lines()
            .position(|l| l.contains(&effect))
            .unwrap_or_else(|| panic!("no planned action with effect {effect}:\n{stdout}"));
        let next = stdout.lines().nth(line + 1).unwrap_or("");
        assert!(
            next.trim_start().starts_with("done [pick_") && next.contains(" ok"),
            "{stdout}"
        );
    }
    let n = relations.len();
    assert!(
        stdout.contains(&format!("{n}/{n} actions done")),
        "{stdout}"
    );
    assert!(stdout.contains("task succeeded"), "{stdout}");
}

#[test]
fn openpi_client_drives_grasp_serve_with_native_frames() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "2");
    let s = serve(&dir.path().join("out/report.json"), &["--perfect-skills"]);
    // The demonstration's first frames as the robot's perception: the objects lie in
    // their loading slots, so the first action's preconditions hold and its pick runs.
    let script = r#"
import json, sys, numpy as np
from openpi_client import websocket_client_policy as wcp
port, frames_path = int(sys.argv[1]), sys.argv[2]
frames = [json.loads(l) for l in open(frames_path) if '"header"' not in l][:200]
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
meta = p.get_server_metadata()
acts = meta["task"]["actions"]
assert len(acts) == 2 and acts[0]["skills"][0].startswith("pick_"), acts
assert "grasp/frame" in meta["observation_keys"] and meta["action_dim"] == 6, meta
sim = {"hand": [606.0, 280.0], "grip": False, "held": None,
       "objects": {"fork": [260.0, 370.0], "knife": [320.0, 370.0], "spoon": [380.0, 370.0]}}
phases = []
for f in frames:
    r = p.infer({"state": np.zeros(6, dtype=np.float32), "sim": sim, "grasp/frame": f,
                 "prompt": "set the table"})
    g = r["grasp"]
    phases.append(g["phase"])
    a = r["actions"]
    assert a.dtype == np.float32 and a.ndim == 2 and a.shape[1] == 6, a.shape
    if g["phase"] == "acting":
        assert a.shape[0] > 0 and g["skill"] == acts[0]["skills"][0] and g["action"] == 0, (a.shape, g)
        print("ok", g["skill"], a.shape[0], phases[0], "hold" in r["grasp"] or a.shape[0] > 0)
        break
    assert a.shape[0] == 0 and g["hold"] > 0, g
else:
    raise SystemExit(f"no skill ran: phases {phases}")
# A frame out of order ends the task with a clear error; the server keeps serving.
try:
    p.infer({"state": np.zeros(6, dtype=np.float32), "sim": sim, "grasp/frame": frames[0]})
    raise SystemExit("an out-of-order frame was accepted")
except Exception as e:
    assert "frames must increase" in str(e), e
p2 = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
r = p2.infer({"grasp/frame": frames[0]})
assert r["grasp"]["phase"] == "starting", r["grasp"]
print("served on")
"#;
    let o = Command::new(python())
        .args([
            "-c",
            script,
            &s.port.to_string(),
            dir.path().join("frames.jsonl").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("ok pick_"), "{}", text(&o));
    assert!(out.contains("starting"), "{out}");
    assert!(out.contains("served on"), "{out}");
}

/// Issue 25 row 1: a robot whose `sim` entry puts the hand off the table made the sim
/// skill plan ~1e14 rows and took `grasp serve` down (allocation failure, exit 134, every
/// robot lost the server). Now that skill call is refused, naming the field and the
/// bound, the action fails with that message, and the server serves on.
#[test]
fn a_sim_hand_off_the_table_fails_its_action_and_grasp_serve_serves_on() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "2");
    let s = serve(&dir.path().join("out/report.json"), &["--perfect-skills"]);
    let script = r#"
import json, sys, numpy as np
from openpi_client import websocket_client_policy as wcp
port, frames_path = int(sys.argv[1]), sys.argv[2]
frames = [json.loads(l) for l in open(frames_path) if '"header"' not in l][:400]
objects = {"fork": [260.0, 370.0], "knife": [320.0, 370.0], "spoon": [380.0, 370.0]}
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
sim = {"hand": [1e15, 440.0], "grip": False, "held": None, "objects": objects}
for f in frames:
    r = p.infer({"state": np.zeros(6, dtype=np.float32), "sim": sim, "grasp/frame": f})
    if r["done"]:
        print(r["grasp"]["results"][0]["message"])
        break
else:
    raise SystemExit("no done")
p2 = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
r = p2.infer({"grasp/frame": frames[0]})
print("served on", r["grasp"]["phase"])
"#;
    let o = Command::new(python())
        .args([
            "-c",
            script,
            &s.port.to_string(),
            dir.path().join("frames.jsonl").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("bad observation: sim.hand: x = 1e15 is off the table (x from -32 to 672 px: the 640x480 image and a 32 px margin)"),
        "{out}"
    );
    assert!(out.contains("served on starting"), "{out}");
}

/// Issue 25 row 17: `grasp serve --max-task-seconds 0` exited 1 with the bank's text
/// about a skill `grasp_task`; bad numbers of serve, bank serve and sim-robot are bad
/// input (exit 2) naming the flag, before anything is loaded or bound.
#[test]
fn bad_numeric_flags_of_serve_and_sim_robot_exit_2_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "1");
    let report = dir.path().join("out/report.json");
    let skills = workspace().join("crates/grasp-bank/data/dinner_skills.toml");
    let serve = |flag: &str| {
        run(&[
            "serve",
            "--skills",
            skills.to_str().unwrap(),
            "--sim",
            "--listen",
            "127.0.0.1:0",
            "--actions",
            report.to_str().unwrap(),
            flag,
        ])
    };
    for (flag, message) in [
        (
            "--max-task-seconds=0",
            "--max-task-seconds 0: must be a positive number of seconds, at most a day (86400)",
        ),
        ("--max-task-seconds=-1", "--max-task-seconds -1: must be"),
        ("--max-task-seconds=NaN", "--max-task-seconds NaN: must be"),
        ("--max-task-seconds=inf", "--max-task-seconds inf: must be"),
        (
            "--max-task-seconds=86401",
            "--max-task-seconds 86401: must be",
        ),
        (
            "--horizon=0",
            "--horizon 0: expected 1 to 10000 (the wire's bound on the rows of a chunk)",
        ),
        ("--horizon=10001", "--horizon 10001: expected 1 to 10000"),
        (
            "--max-message-bytes=0",
            "--max-message-bytes 0: must be a positive number of bytes",
        ),
        (
            "--idle-timeout=0",
            "--idle-timeout 0: must be a positive number of seconds, at most a day",
        ),
        ("--idle-timeout=NaN", "--idle-timeout NaN: must be"),
        ("--fps=inf", "--fps inf: must be a positive rate"),
        ("--fps=-1", "--fps -1: must be a positive rate"),
    ] {
        let o = serve(flag);
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", text(&o));
        assert!(text(&o).contains(message), "{flag}: {}", text(&o));
    }
    let o = run(&[
        "bank",
        "serve",
        "--skills",
        skills.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
        "--max-message-bytes",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--max-message-bytes 0: must be a positive number of bytes"));
    for (args, message) in [
        (&["--episodes", "0"][..], "--episodes 0: expected at least 1"),
        (
            &["--seed", "18446744073709551615", "--episodes", "2"][..],
            "--seed 18446744073709551615 with --episodes 2: the episodes' seeds (--seed, --seed + 1, ...) would pass 18446744073709551615",
        ),
    ] {
        let mut a = vec!["sim-robot", "--server", "ws://127.0.0.1:9"];
        a.extend_from_slice(args);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(message), "{args:?}: {}", text(&o));
    }
}

/// The LeRobot venv's Python: $GRASP_LEROBOT_PYTHON, else the workspace's
/// .venv-lerobot. Missing is a failure, not a skip: run `scripts/setup-python`.
fn lerobot_python() -> PathBuf {
    let p = std::env::var_os("GRASP_LEROBOT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join(".venv-lerobot/bin/python"));
    assert!(
        p.exists(),
        "{} not found: run scripts/setup-python (or set GRASP_LEROBOT_PYTHON)",
        p.display()
    );
    p
}

#[test]
fn a_lerobot_policy_serves_a_bank_skill_with_the_chunk_of_direct_inference() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let test = workspace().join("python/grasp-lerobot/tests/test_bank_roundtrip.py");
    let o = Command::new(lerobot_python())
        .arg(&test)
        .env("GRASP_BIN", env!("CARGO_BIN_EXE_grasp"))
        .env("OPENPI_PYTHON", python())
        .env("PYTHONPATH", checkout_pythonpath())
        .env("HF_HUB_OFFLINE", "1")
        .env("GRASP_LEROBOT_CALLS", "50")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.trim_end().ends_with("ok"), "{out}");
    // The overhead figures, for `cargo test -- --nocapture`.
    eprintln!("{out}");
}

#[test]
fn the_lerobot_worker_resets_its_policy_when_the_bank_retries_a_skill() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let test = workspace().join("python/grasp-lerobot/tests/test_bank_resets.py");
    let o = Command::new(lerobot_python())
        .arg(&test)
        .env("GRASP_BIN", env!("CARGO_BIN_EXE_grasp"))
        .env("PYTHONPATH", checkout_pythonpath())
        .env("HF_HUB_OFFLINE", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .trim_end()
            .ends_with("ok"),
        "{}",
        text(&o)
    );
}

#[test]
fn one_lerobot_worker_serves_a_six_skill_bank_with_two_policies_loaded() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    // python/grasp-lerobot/tests/test_multi_policy.py: six tiny ACT policies in one
    // `grasp-lerobot serve --max-loaded 2` behind `grasp bank serve`
    // (crates/grasp-bank/data/lerobot_skills.toml); each skill's chunk is its policy's own,
    // policies are unloaded and reloaded, an unknown one is an error the worker survives.
    let test = workspace().join("python/grasp-lerobot/tests/test_multi_policy.py");
    let o = Command::new(lerobot_python())
        .arg(&test)
        .env("GRASP_BIN", env!("CARGO_BIN_EXE_grasp"))
        .env("PYTHONPATH", checkout_pythonpath())
        .env("HF_HUB_OFFLINE", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.trim_end().ends_with("ok"), "{}", text(&o));
    // The memory and time figures, for `cargo test -- --nocapture`.
    eprintln!("{out}");
}

/// PYTHONPATH for this checkout's grasp-lerobot (not wherever the venv's editable
/// install points) and its tests' modules, then the inherited one.
fn checkout_pythonpath() -> std::ffi::OsString {
    let pkg = workspace().join("python/grasp-lerobot");
    let mut path = std::ffi::OsString::from(pkg.join("src"));
    path.push(":");
    path.push(pkg.join("tests"));
    if let Some(p) = std::env::var_os("PYTHONPATH") {
        path.push(":");
        path.push(p);
    }
    path
}

/// `grasp-lerobot robot` from this checkout, with the test double of LeRobot's robot API
/// (`python/grasp-lerobot/tests/grasp_test_table.py`: LeRobot 0.4.4 ships no robot
/// that runs offline) and its detector.
fn lerobot_robot(port: u16, dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(lerobot_python());
    c.args([
        "-m",
        "grasp_lerobot.cli",
        "robot",
        "--robot.type=grasp_test_table",
    ])
    .args(["--robot-module", "grasp_test_table"])
    .args(["--detector", "grasp_test_table:detect"])
    .args(["--server", &format!("ws://127.0.0.1:{port}")])
    .args(extra)
    .env("PYTHONPATH", checkout_pythonpath())
    .env("HF_HUB_OFFLINE", "1")
    .env("HF_LEROBOT_CALIBRATION", dir.join("calibration"))
    .env("GRASP_TEST_TABLE_END", dir.join("end.txt"))
    .stdin(Stdio::null());
    c
}

/// The demonstration's actions (object class of each) and where each object ends
/// (the last place an action put it; `below` the plate, its loading area, if none),
/// from `grasp sim`'s truth.json.
fn demonstrated(dir: &Path) -> (Vec<String>, String) {
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let mut end: Vec<(String, String)> = ["fork", "knife", "spoon"]
        .iter()
        .map(|o| (o.to_string(), "below".to_string()))
        .collect();
    let mut objects = Vec::new();
    for a in truth["actions"].as_array().unwrap() {
        let class = a["object_class"].as_str().unwrap().to_owned();
        let to = a["add"].as_array().unwrap()[0]["predicate"]
            .as_str()
            .unwrap()
            .to_owned();
        end.iter_mut().find(|(o, _)| *o == class).unwrap().1 = to;
        objects.push(class);
    }
    let end = end
        .iter()
        .map(|(o, p)| format!("{o} {p}"))
        .collect::<Vec<_>>()
        .join(", ");
    (objects, end)
}

#[test]
fn a_lerobot_robot_reproduces_the_task_through_grasp_serve() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "3");
    let s = serve(&dir.path().join("out/report.json"), &["--perfect-skills"]);
    let o = lerobot_robot(s.port, dir.path(), &["--fps", "0"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("3/3 actions done"), "{out}");
    // The status as it changed: each demonstrated action's pick ran, in order.
    let (objects, end) = demonstrated(dir.path());
    let mut rest = out.as_ref();
    for (i, class) in objects.iter().enumerate() {
        let line = format!("[grasp] action {}/3 pick_{class} acting", i + 1);
        let at = rest
            .find(&line)
            .unwrap_or_else(|| panic!("no {line:?} in order:\n{out}"));
        rest = &rest[at..];
    }
    assert!(rest.contains("[grasp] done"), "{out}");
    // The robot (the test double) was disconnected with the table as demonstrated.
    let got = std::fs::read_to_string(dir.path().join("end.txt")).unwrap();
    assert_eq!(got.trim(), end, "{out}");
    assert!(out.contains("robot disconnected"), "{out}");
}

#[test]
fn the_lerobot_robot_loop_says_when_grasp_serve_is_not_there() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let o = lerobot_robot(port, dir.path(), &[]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "cannot reach grasp serve at ws://127.0.0.1:{port}"
        )),
        "{}",
        text(&o)
    );
    // The robot was never connected, so there is nothing to disconnect.
    assert!(
        !String::from_utf8_lossy(&o.stdout).contains("connected"),
        "{}",
        text(&o)
    );
    // A detector that cannot be loaded is named before anything starts (the last
    // --detector wins).
    let o = lerobot_robot(
        port,
        dir.path(),
        &["--detector", "grasp_test_table:no_such"],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains(
            "--detector 'grasp_test_table:no_such': grasp_test_table has no function no_such"
        ),
        "{}",
        text(&o)
    );
}

/// Reads the child's stdout until a line contains `what`; returns what was read.
fn read_until(out: &mut impl std::io::BufRead, what: &str) -> String {
    let mut seen = String::new();
    let mut line = String::new();
    loop {
        line.clear();
        if out.read_line(&mut line).unwrap() == 0 {
            panic!("no {what:?} before the end of the output:\n{seen}");
        }
        seen.push_str(&line);
        if line.contains(what) {
            return seen;
        }
    }
}

#[test]
fn the_lerobot_robot_loop_disconnects_on_ctrl_c_and_on_a_dead_server() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "2");
    let report = dir.path().join("out/report.json");
    for case in ["ctrl-c", "server dies"] {
        let s = serve(&report, &["--perfect-skills"]);
        let mut child = lerobot_robot(s.port, dir.path(), &["--fps", "30"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
        let mut seen = read_until(&mut out, "acting");
        if case == "ctrl-c" {
            let k = Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
            assert!(k.success());
        } else {
            drop(s);
        }
        out.read_to_string(&mut seen).unwrap();
        let mut err = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        let code = child.wait().unwrap().code();
        let all = format!("{case}:\n{seen}{err}");
        if case == "ctrl-c" {
            assert_eq!(code, Some(130), "{all}");
            assert!(err.contains("interrupted"), "{all}");
        } else {
            assert_eq!(code, Some(2), "{all}");
            assert!(
                err.contains("grasp serve closed the connection")
                    || err.contains("grasp serve went away"),
                "{all}"
            );
        }
        assert!(seen.contains("grasp_test_table: disconnected"), "{all}");
        assert!(seen.contains("robot disconnected"), "{all}");
    }
}

#[test]
fn the_lerobot_worker_checks_what_it_is_given() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    // python/grasp-lerobot/tests/test_worker_checks.py (also a pytest file): processor
    // steps that are not LeRobot's, NaN / inf observations and chunks, /healthz not
    // logged, and a robot's missing SDK named by its extra (the SO-101 line of docs/serve.md).
    let dir = tempfile::tempdir().unwrap();
    let test = workspace().join("python/grasp-lerobot/tests/test_worker_checks.py");
    let o = Command::new(lerobot_python())
        .arg(&test)
        .env("PYTHONPATH", checkout_pythonpath())
        .env("HF_HUB_OFFLINE", "1")
        .env("HF_LEROBOT_CALIBRATION", dir.path().join("calibration"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.trim_end().ends_with("ok"), "{}", text(&o));
}

#[test]
fn the_readmes_openpi_client_loop_drives_grasp_serve_to_done() {
    if !grasp_test_support::tools_wanted(
        "LeRobot in .venv-lerobot (GRASP_LEROBOT_PYTHON) and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    // examples/openpi_loop.py, the loop docs/serve.md shows, word for word.
    let example = workspace().join("examples/openpi_loop.py");
    let code = std::fs::read_to_string(&example).unwrap();
    let body = &code[code.find("from openpi_client").unwrap()..];
    let readme = std::fs::read_to_string(workspace().join("docs/serve.md")).unwrap();
    assert!(
        readme.contains(body.trim_end()),
        "docs/serve.md's openpi-client loop is not examples/openpi_loop.py's"
    );
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4", "3");
    let s = serve(&dir.path().join("out/report.json"), &["--perfect-skills"]);
    // The robot: the test double of the simulated table, its detector the perception.
    let driver = r#"
import runpy, sys
import grasp_test_table as t
loop = runpy.run_path(sys.argv[1])
robot = t.GraspTestTable(t.GraspTestTableConfig())
robot.connect()
keys = list(robot.action_features)
def act(row):
    if row is not None:
        robot.send_action(dict(zip(keys, map(float, row))))
results = loop["run"](robot.get_observation, act, t.detect, port=int(sys.argv[2]))
robot.disconnect()
print(sum(r["outcome"] == "done" for r in results), "of", len(results), "done")
"#;
    let o = Command::new(lerobot_python())
        .args(["-c", driver, example.to_str().unwrap(), &s.port.to_string()])
        .env("PYTHONPATH", checkout_pythonpath())
        .env("HF_HUB_OFFLINE", "1")
        .env("HF_LEROBOT_CALIBRATION", dir.path().join("calibration"))
        .env("GRASP_TEST_TABLE_END", dir.path().join("end.txt"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("3 of 3 done"),
        "{}",
        text(&o)
    );
    let (_, end) = demonstrated(dir.path());
    let got = std::fs::read_to_string(dir.path().join("end.txt")).unwrap();
    assert_eq!(got.trim(), end, "{}", text(&o));
}

/// Connects a Rust openpi client to a served task and sends it `requests` until a reply
/// carries actions: the server's metadata, and the phase and rows of the last reply (or
/// the error that ended it).
fn drive_until_acting(
    port: u16,
    requests: impl Iterator<Item = grasp_openpi::Value>,
) -> (grasp_openpi::Value, Result<(String, usize), String>) {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let mut c = grasp_openpi::Client::connect(
            &format!("ws://127.0.0.1:{port}"),
            grasp_openpi::ClientConfig::default(),
        )
        .await
        .unwrap();
        let meta = c.metadata().clone();
        let mut last = Err("no request".to_owned());
        for obs in requests {
            match c.infer(&obs).await {
                Err(e) => return (meta, Err(e.to_string())),
                Ok(r) => {
                    let phase = r
                        .rest
                        .get("grasp")
                        .and_then(|g| g.get("phase"))
                        .and_then(grasp_openpi::Value::as_str)
                        .unwrap_or("")
                        .to_owned();
                    let rows = r.actions.shape().first().copied().unwrap_or(0);
                    last = Ok((phase, rows));
                    if rows > 0 {
                        break;
                    }
                }
            }
        }
        (meta, last)
    })
}

/// Issue 26 part 5: `grasp serve` perceives with the parameters `grasp learn` recorded
/// in report.json (it used the defaults), `--config` overrides them, and the in-process
/// skills bank takes messages as large as `--max-message-bytes` (it capped them at
/// 2 MiB, so a 720p image failed every skill call).
#[test]
fn grasp_serve_perceives_as_grasp_learn_did_and_its_bank_takes_large_images() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let o = run(&["sim", "--out", d, "--seed", "4", "--actions", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = run(&[
        "learn",
        &format!("{d}/frames.jsonl"),
        "--out",
        &format!("{d}/out"),
        "--theta",
        "5",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let report = dir.path().join("out/report.json");
    let theta = |meta: &grasp_openpi::Value| {
        meta.get("perception")
            .and_then(|p| p.get("theta"))
            .and_then(grasp_openpi::Value::as_i64)
    };
    // A 1280x720 RGB image (2.7 MB) with each of the demonstration's first frames (the
    // objects in their loading slots: the first action's pick runs), and the simulator's
    // view for the sim skills.
    // Each frame as its JSON text, which the wire takes as well as a map.
    let frames: Vec<String> = std::fs::read_to_string(dir.path().join("frames.jsonl"))
        .unwrap()
        .lines()
        .filter(|l| !l.contains("\"header\""))
        .take(200)
        .map(str::to_owned)
        .collect();
    let requests = || {
        use grasp_openpi::Value as V;
        let point = |x: f64, y: f64| V::Array(vec![V::Float(x), V::Float(y)]);
        let sim = V::map([
            ("hand", point(606.0, 280.0)),
            ("grip", V::Bool(false)),
            ("held", V::Nil),
            (
                "objects",
                V::map([
                    ("fork", point(260.0, 370.0)),
                    ("knife", point(320.0, 370.0)),
                    ("spoon", point(380.0, 370.0)),
                ]),
            ),
        ]);
        frames.iter().map(move |f| {
            let img = grasp_openpi::NdArray::new(
                grasp_openpi::DType::U8,
                vec![720, 1280, 3],
                vec![7u8; 720 * 1280 * 3],
            )
            .unwrap();
            let state = grasp_openpi::NdArray::from_slice(vec![6], &[0f32; 6]).unwrap();
            let mut o = V::map([("observation/image", img.into())]);
            o.insert("state", state.into());
            o.insert("sim", sim.clone());
            o.insert("grasp/frame", V::from(f.as_str()));
            o
        })
    };
    {
        let s = serve(
            &report,
            &["--perfect-skills", "--max-message-bytes", "8000000"],
        );
        let (meta, last) = drive_until_acting(s.port, requests());
        assert_eq!(theta(&meta), Some(5), "{meta:?}");
        let (phase, rows) = last.unwrap();
        assert!(phase == "acting" && rows > 0, "{phase} {rows}");
    }
    let cfg = dir.path().join("perception.toml");
    let o = run(&["learn", "--print-config", "--theta", "4"]);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::write(&cfg, &o.stdout).unwrap();
    let s = serve(
        &report,
        &["--perfect-skills", "--config", cfg.to_str().unwrap()],
    );
    let (meta, _) = drive_until_acting(s.port, std::iter::empty());
    assert_eq!(theta(&meta), Some(4), "{meta:?}");
}
