//! `grasp serve` through the real binaries: `grasp sim-robot` completes episodes,
//! openpi's unmodified Python client drives a served task with native frames, and
//! the LeRobot worker serves a tiny ACT policy through `grasp bank serve`.

mod common;
use common::*;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A `grasp serve --sim` child on a free loopback port, killed on drop.
struct Served {
    child: Child,
    port: u16,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn healthz(port: u16) -> bool {
    let Ok(mut s) = TcpStream::connect(("127.0.0.1", port)) else {
        return false;
    };
    let _ = s.set_read_timeout(Some(Duration::from_secs(2)));
    if s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        .is_err()
    {
        return false;
    }
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    out.starts_with("HTTP/1.1 200")
}

fn serve(report: &Path, extra: &[&str]) -> Served {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let skills = workspace().join("crates/grasp-bank/data/dinner_skills.toml");
    let child = grasp()
        .args([
            "serve",
            "--actions",
            report.to_str().unwrap(),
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
}

#[test]
fn openpi_client_drives_grasp_serve_with_native_frames() {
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
    let test = workspace().join("python/grasp-lerobot/tests/test_bank_roundtrip.py");
    let o = Command::new(lerobot_python())
        .arg(&test)
        .env("GRASP_BIN", env!("CARGO_BIN_EXE_grasp"))
        .env("OPENPI_PYTHON", python())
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
