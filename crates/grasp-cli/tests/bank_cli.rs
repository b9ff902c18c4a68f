//! `grasp bank serve` and `grasp run` through the real binaries: the orchestrator,
//! openpi's Python client, and the open-ended pipe from `grasp learn`.

mod common;
use common::*;
use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A `grasp bank serve --sim` child on a free loopback port, killed on drop.
type Bank = ServerChild;

fn bank(extra: &[&str]) -> Bank {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let skills = workspace().join("crates/grasp-bank/data/dinner_skills.toml");
    let child = grasp()
        .args([
            "bank",
            "serve",
            "--skills",
            skills.to_str().unwrap(),
            "--sim",
            "--listen",
            &format!("127.0.0.1:{port}"),
        ])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let b = Bank { child, port };
    let t = Instant::now();
    while !healthz(port) {
        assert!(t.elapsed() < Duration::from_secs(20), "bank did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    b
}

fn sim_and_learn(dir: &std::path::Path, seed: &str) {
    let d = dir.to_str().unwrap();
    let o = run(&["sim", "--out", d, "--seed", seed, "--actions", "3"]);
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
fn grasp_run_reproduces_a_learned_task_through_the_bank() {
    let b = bank(&["--perfect-skills"]);
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4");
    let d = dir.path();
    let results = d.join("results.json");
    let o = run(&[
        "run",
        "--actions",
        d.join("out/report.json").to_str().unwrap(),
        "--bank",
        &format!("ws://127.0.0.1:{}", b.port),
        "--truth",
        d.join("truth.json").to_str().unwrap(),
        "--out",
        results.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("3/3 actions done"), "{stdout}");
    assert!(stdout.contains("task succeeded"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
    assert_eq!(v["task_success"], true);
    assert_eq!(v["actions"].as_array().unwrap().len(), 3);
    assert!(v["actions"][0]["calls"][0]["skill"]
        .as_str()
        .unwrap()
        .starts_with("pick_"));
}

#[test]
fn grasp_run_acts_while_grasp_learn_still_reads() {
    let b = bank(&["--perfect-skills"]);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let o = run(&["sim", "--out", d, "--seed", "9", "--actions", "2"]);
    assert!(o.status.success());
    let mut learn = grasp()
        .args([
            "learn",
            &format!("{d}/frames.jsonl"),
            "--out",
            &format!("{d}/out"),
            "--quiet",
            "--actions-jsonl",
            "-",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let o = grasp()
        .args([
            "run",
            "--actions",
            "-",
            "--bank",
            &format!("ws://127.0.0.1:{}", b.port),
            "--truth",
            &format!("{d}/truth.json"),
        ])
        .stdin(learn.stdout.take().unwrap())
        .output()
        .unwrap();
    assert!(learn.wait().unwrap().success());
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("2/2 actions done") && stdout.contains("task succeeded"),
        "{stdout}"
    );
}

#[test]
fn openpi_client_calls_grasp_bank_serve() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let b = bank(&[]);
    let script = r#"
import sys, numpy as np
from openpi_client import websocket_client_policy as wcp
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=int(sys.argv[1]))
meta = p.get_server_metadata()
names = [s["name"] for s in meta["skills"]]
assert "pick_knife" in names, names
obs = {"skill": "pick_knife", "state": np.zeros(6, dtype=np.float32),
       "image": np.zeros((224, 224, 3), dtype=np.uint8),
       "sim": {"hand": [606.0, 280.0], "grip": False, "held": None,
               "objects": {"fork": [260.0, 370.0], "knife": [320.0, 370.0], "spoon": [380.0, 370.0]}}}
r = p.infer(obs)
a = r["actions"]
assert a.dtype == np.float32 and a.ndim == 2 and a.shape[1] == 6 and 0 < a.shape[0] <= 50, (a.dtype, a.shape)
print("ok", a.shape, r["skill"], r["done"])
"#;
    let o = Command::new(python())
        .args(["-c", script, &b.port.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).starts_with("ok (50, 6) pick_knife"),
        "{}",
        text(&o)
    );
}

/// Issue 25 row 1: a `sim` entry off the table planned ~1e14 rows and aborted the
/// bank (allocation failure, exit 134); now that request is refused, naming the field
/// and the bound, and the bank serves the next one.
#[test]
fn a_sim_hand_off_the_table_is_refused_and_the_bank_serves_on() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let b = bank(&[]);
    let script = r#"
import sys, numpy as np
from openpi_client import websocket_client_policy as wcp
connect = lambda: wcp.WebsocketClientPolicy(host="127.0.0.1", port=int(sys.argv[1]))
objects = {"fork": [260.0, 370.0], "knife": [320.0, 370.0], "spoon": [380.0, 370.0]}
# The bank answers an error with its text and closes the connection (openpi's way).
for hand in ([1e15, 440.0], [float("inf"), 440.0], [300.0, -1e300]):
    p = connect()
    obs = {"skill": "pick_knife", "restart": True, "state": np.zeros(6, dtype=np.float32),
           "sim": {"hand": hand, "grip": False, "held": None, "objects": objects}}
    try:
        p.infer(obs)
        raise SystemExit(f"hand {hand} was accepted")
    except Exception as e:
        assert "sim.hand: " in str(e) and "is off the table (" in str(e), e
        print(str(e).splitlines()[-1])
obs["sim"]["hand"] = [606.0, 280.0]
r = connect().infer(obs)
print("served on", r["actions"].shape)
"#;
    let o = Command::new(python())
        .args(["-c", script, &b.port.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("bad observation: sim.hand: x = 1e15 is off the table (x from -32 to 672 px: the 640x480 image and a 32 px margin)"),
        "{out}"
    );
    assert!(out.contains("sim.hand: x = inf is off the table"), "{out}");
    assert!(
        out.contains("sim.hand: y = -1e300 is off the table (y from -32 to 512 px"),
        "{out}"
    );
    assert!(out.contains("served on (50, 6)"), "{out}");
}

#[test]
fn a_dead_bank_is_a_clear_error() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "2");
    let o = run(&[
        "run",
        "--actions",
        dir.path().join("out/report.json").to_str().unwrap(),
        "--bank",
        &format!("ws://127.0.0.1:{port}"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o).contains("connecting to the policy bank"),
        "{}",
        text(&o)
    );
}

#[test]
fn goal_mode_plans_and_reaches_the_demonstrated_end() {
    let b = bank(&["--perfect-skills"]);
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "6");
    let out = dir.path().join("out");
    let o = run(&[
        "run",
        "--goal",
        out.join("problem.pddl").to_str().unwrap(),
        "--domain",
        out.join("domain.pddl").to_str().unwrap(),
        "--bank",
        &format!("ws://127.0.0.1:{}", b.port),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("Reached after 1 plan(s)"),
        "{}",
        text(&o)
    );
    // A goal no learned action can reach: exit 1, outcome unsolvable.
    let problem = std::fs::read_to_string(out.join("problem.pddl")).unwrap();
    let plate = problem
        .lines()
        .find_map(|l| l.trim().strip_suffix(" - plate"))
        .unwrap()
        .to_owned();
    let goal_at = problem.find("(:goal (and").unwrap() + "(:goal (and".len();
    std::fs::write(
        out.join("bad.pddl"),
        format!(
            "{}\n    (above {plate} {plate}){}",
            &problem[..goal_at],
            &problem[goal_at..]
        ),
    )
    .unwrap();
    let o = run(&[
        "run",
        "--goal",
        out.join("bad.pddl").to_str().unwrap(),
        "--domain",
        out.join("domain.pddl").to_str().unwrap(),
        "--bank",
        &format!("ws://127.0.0.1:{}", b.port),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("Unsolvable"), "{}", text(&o));
}

#[test]
fn a_failed_task_exits_non_zero_and_keeps_its_results() {
    // Every action is done (perfect skills), but the truth is another demonstration's:
    // the task ends otherwise than demonstrated.
    let b = bank(&["--perfect-skills"]);
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4");
    let other = dir.path().join("other");
    let o = run(&[
        "sim",
        "--out",
        other.to_str().unwrap(),
        "--seed",
        "5",
        "--actions",
        "3",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let results = dir.path().join("results.json");
    let o = run(&[
        "run",
        "--actions",
        dir.path().join("out/report.json").to_str().unwrap(),
        "--bank",
        &format!("ws://127.0.0.1:{}", b.port),
        "--truth",
        other.join("truth.json").to_str().unwrap(),
        "--out",
        results.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("task failed"), "{}", text(&o));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
    assert_eq!(v["task_success"], false);
}

#[test]
fn a_bank_that_dies_during_the_run_exits_non_zero() {
    let mut b = bank(&["--perfect-skills"]);
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "2");
    let report = std::fs::read_to_string(dir.path().join("out/report.json")).unwrap();
    let mut child = grasp()
        .args([
            "run",
            "--actions",
            "-",
            "--bank",
            &format!("ws://127.0.0.1:{}", b.port),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until it is connected (it says so), then kill the bank and send the actions.
    let mut stdout = child.stdout.take().unwrap();
    let mut seen = Vec::new();
    let mut byte = [0u8; 1];
    let t = Instant::now();
    while !String::from_utf8_lossy(&seen).contains("skills in the bank") {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "grasp run did not connect"
        );
        if stdout.read(&mut byte).unwrap() == 0 {
            break;
        }
        seen.push(byte[0]);
    }
    b.child.kill().unwrap();
    b.child.wait().unwrap();
    let v: serde_json::Value = serde_json::from_str(&report).unwrap();
    {
        let mut stdin = child.stdin.take().unwrap();
        writeln!(stdin, "{v}").unwrap();
    }
    let mut rest = String::new();
    stdout.read_to_string(&mut rest).unwrap();
    let status = child.wait().unwrap();
    assert!(rest.contains("bank error"), "{rest}");
    assert_eq!(status.code(), Some(1), "{rest}");
}

#[test]
fn grasp_run_refuses_an_unwritable_out_before_connecting() {
    // No bank at all: the --out check comes first.
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "2");
    let o = run(&[
        "run",
        "--actions",
        dir.path().join("out/report.json").to_str().unwrap(),
        "--bank",
        "ws://127.0.0.1:9",
        "--out",
        dir.path()
            .join("no/such/folder/results.json")
            .to_str()
            .unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("does not exist"), "{}", text(&o));
}

#[test]
fn grasp_run_refuses_a_report_of_another_version_before_connecting() {
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "2");
    let path = dir.path().join("out/report.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["version"] = 999.into();
    std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    // No bank listens on port 9: the report is refused first.
    let o = run(&[
        "run",
        "--actions",
        path.to_str().unwrap(),
        "--bank",
        "ws://127.0.0.1:9",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("version 999"), "{}", text(&o));
}

#[test]
fn serving_unreachable_policies_suggests_sim_and_sim_takes_no_options() {
    // The shipped registry forwards to openpi servers that are not running here.
    let skills = workspace().join("crates/grasp-bank/data/dinner_skills.toml");
    let o = run(&[
        "bank",
        "serve",
        "--skills",
        skills.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("add --sim"), "{}", text(&o));
    let dir = tempfile::tempdir().unwrap();
    let reg = dir.path().join("skills.toml");
    std::fs::write(
        &reg,
        "[[skill]]\nname = \"pick_knife\"\ninstruction = \"Pick up the knife\"\n\
         parameters = [\"?h - hand\", \"?o - knife\"]\neffects = [\"holding(?h, ?o)\"]\n\
         backend = { kind = \"sim\", sucess = 0.5 }\n",
    )
    .unwrap();
    let o = run(&[
        "bank",
        "serve",
        "--skills",
        reg.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("backend.sucess: unknown option"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_pretty_report_on_stdin_runs_as_the_file_does() {
    // `grasp run --actions -` reads a pretty-printed report whole, as one JSON value
    // turned into its actions (no second parse of its text): the same run as the file,
    // and a malformed action named as before.
    let b = bank(&["--perfect-skills"]);
    let dir = tempfile::tempdir().unwrap();
    sim_and_learn(dir.path(), "4");
    let report = dir.path().join("out/report.json");
    let url = format!("ws://127.0.0.1:{}", b.port);
    let piped = |path: &std::path::Path| {
        grasp()
            .args(["run", "--actions", "-", "--bank", &url])
            .stdin(std::fs::File::open(path).unwrap())
            .output()
            .unwrap()
    };
    let file = run(&["run", "--actions", report.to_str().unwrap(), "--bank", &url]);
    let stdin = piped(&report);
    assert!(file.status.success(), "{}", text(&file));
    assert_eq!(stdin.status.code(), file.status.code(), "{}", text(&stdin));
    assert_eq!(
        String::from_utf8_lossy(&stdin.stdout),
        String::from_utf8_lossy(&file.stdout)
    );
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    v["actions"][0]["trigger"] = serde_json::json!(5);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let o = piped(&bad);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr)
            .contains("error: -: action 1: action 0: expected a relation"),
        "{}",
        text(&o)
    );
}
