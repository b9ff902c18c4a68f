//! `grasp serve --perception`: the real binary runs a tiny REACT-signature ONNX model
//! (crates/grasp-perceive/tests/make_models.py: red hand, blue cup, green tray, white
//! shelf) on the camera images that openpi's unmodified Python client sends, and the
//! orchestrator's preconditions are checked on what the model saw. The task is learned
//! from a rendered demonstration by `grasp learn --model` with the same model; the
//! skills are the bank's scripted backend (the simulator's `--sim` skills know only the
//! dinner table's objects). ONNX Runtime comes from the onnxruntime wheel and openpi-client
//! from .venv (`scripts/setup-python`); missing ones fail the test.

mod common;

use common::scene::{models, ort_lib, render, scene, N};
use common::{grasp, healthz, python, text, ServerChild};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Skills for the learned move, served by the bank's scripted backend: each call
/// answers 5 rows of a value of its own, done on the second call.
const SKILLS: &str = r#"
[defaults]
action_dim = 6

[[skill]]
name = "pick_cup"
instruction = "Pick up the cup"
parameters = ["?h - hand", "?o - cup"]
preconditions = ["not holding(?h, ?o)"]
effects = ["holding(?h, ?o)"]
backend = { kind = "scripted", horizon = 5, fill = 0.25, done_after = 2 }

[[skill]]
name = "place_on_shelf"
instruction = "Put the cup on the shelf"
parameters = ["?h - hand", "?o - cup", "?s - shelf"]
preconditions = ["holding(?h, ?o)"]
effects = ["on(?o, ?s)", "not holding(?h, ?o)"]
backend = { kind = "scripted", horizon = 5, fill = 0.75, done_after = 2 }
"#;

/// A `grasp serve` child, killed on drop.
type Served = ServerChild;

/// The robot: openpi's client sends the camera image of the scene (hand and cup as
/// given) and no frame, until the task answers `until`; prints what it saw as JSON.
const ROBOT: &str = r#"
import json, sys, numpy as np
from openpi_client import websocket_client_policy as wcp
port, scenes = int(sys.argv[1]), json.loads(sys.argv[2])
W, H = 640, 480
TRAY, SHELF = [40, 300, 240, 440], [400, 300, 600, 440]

def image(hand, cup):
    img = np.full((H, W, 3), 30, dtype=np.uint8)
    for r, c in ((TRAY, (0, 255, 0)), (SHELF, (255, 255, 255)), (cup, (0, 0, 255)), (hand, (255, 0, 0))):
        img[r[1]:r[3], r[0]:r[2]] = c
    return img

def expect_error(p, obs, words):
    try:
        p.infer(obs)
    except Exception as e:
        assert all(w in str(e) for w in words), (words, str(e))
        return str(e)
    raise SystemExit(f"accepted: {list(obs)}")

report = {}
for name, (hand, cup, until) in scenes.items():
    p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
    meta = p.get_server_metadata()
    assert "observation/image" in meta["observation_keys"], meta
    img = image(hand, cup)
    seen = []
    for i in range(150):
        r = p.infer({"state": np.zeros(6, dtype=np.float32), "observation/image": img})
        g = r["grasp"]
        a = r["actions"]
        seen.append({"phase": g["phase"], "skill": g.get("skill"), "rows": int(a.shape[0]),
                     "values": sorted(set(a.ravel().tolist())), "hold": g.get("hold"),
                     "last": g.get("last"), "done": bool(r.get("done")),
                     "outcomes": g.get("outcomes")})
        if (until == "acting" and g["phase"] == "acting") or (until == "done" and r.get("done")):
            break
    report[name] = seen

# Errors are statuses to the robot; the server keeps serving.
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
report["wrong_dtype"] = expect_error(p, {"observation/image": np.zeros((48, 64, 3), np.float32)}, ["dtype <f4", "uint8"])
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
report["wrong_shape"] = expect_error(p, {"observation/image": np.zeros((48, 64), np.uint8)}, ["shape [48, 64]"])
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
report["missing"] = expect_error(p, {"state": np.zeros(6, np.float32)}, ["no camera image `observation/image`"])
p = wcp.WebsocketClientPolicy(host="127.0.0.1", port=port)
r = p.infer({"observation/image": image(*scenes["on_tray"][:2])})
report["after_errors"] = r["grasp"]["phase"]
print(json.dumps(report))
"#;

#[test]
fn served_perception_sees_the_camera_images_of_an_openpi_client() {
    if !grasp_test_support::tools_wanted(
        "onnx, onnxruntime and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let model = models(dir.path()).join("react.onnx");
    let lib = ort_lib();
    // Phase I: the demonstration as PNGs, learned with the same model.
    let pngs = dir.path().join("pngs");
    std::fs::create_dir_all(&pngs).unwrap();
    for f in 0..N {
        let (hand, cup) = scene(f);
        render(hand, cup)
            .save(pngs.join(format!("frame_{f:03}.png")))
            .unwrap();
    }
    let out = dir.path().join("out");
    let o = grasp()
        .arg("learn")
        .arg(&pngs)
        .arg("--model")
        .arg(&model)
        .arg("--ort-lib")
        .arg(&lib)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let skills = dir.path().join("skills.toml");
    std::fs::write(&skills, SKILLS).unwrap();

    // Phase II: grasp serve with the model on the server.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let log = dir.path().join("serve.log");
    let child = grasp()
        .arg("serve")
        .arg("--actions")
        .arg(out.join("report.json"))
        .arg("--skills")
        .arg(&skills)
        .arg("--perception")
        .arg(&model)
        .arg("--ort-lib")
        .arg(&lib)
        .args(["--listen", &format!("127.0.0.1:{port}")])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let served = Served { child, port };
    let t = Instant::now();
    while !healthz(port) {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "grasp serve did not start: {}",
            std::fs::read_to_string(&log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // The start of the demonstration (cup on the tray, hand above): the pick's
    // preconditions hold in what the model sees, so its chunks come. The end (cup on
    // the shelf, hand gone): `on(cup, tray)` is not seen, the action is skipped.
    let (hand0, cup0) = scene(0);
    let (hand1, cup1) = scene(N - 1);
    let scenes = serde_json::json!({
        "on_tray": [hand0, cup0, "acting"],
        "on_shelf": [hand1, cup1, "done"],
    });
    let o = Command::new(python())
        .args(["-c", ROBOT, &served.port.to_string(), &scenes.to_string()])
        .output()
        .unwrap();
    let log_text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(o.status.success(), "{}\nserver: {log_text}", text(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();

    let tray = r["on_tray"].as_array().unwrap();
    let acting = tray.last().unwrap();
    assert_eq!(acting["phase"], "acting", "{tray:?}");
    assert_eq!(acting["skill"], "pick_cup", "{acting}");
    assert_eq!(acting["rows"], 5, "{acting}");
    assert_eq!(acting["values"], serde_json::json!([0.25]), "{acting}");
    // Before it: empty chunks asking the robot to hold while perception settles.
    assert!(tray.len() > 1, "{tray:?}");
    for s in &tray[..tray.len() - 1] {
        assert!(s["rows"] == 0 && s["hold"].as_u64() > Some(0), "{s}");
    }

    let shelf = r["on_shelf"].as_array().unwrap();
    let end = shelf.last().unwrap();
    assert_eq!(end["done"], true, "{shelf:?}");
    assert_eq!(end["outcomes"], serde_json::json!(["skipped"]), "{end}");
    let msg = end["last"]["message"].as_str().unwrap();
    assert!(
        msg.contains("preconditions not seen") && msg.contains("on(cup") && msg.contains("tray"),
        "{msg}"
    );
    assert!(
        shelf.iter().all(|s| s["skill"].is_null()),
        "no skill may run: {shelf:?}"
    );
    assert_eq!(r["after_errors"], "starting", "{r}");
    assert!(
        log_text.contains("perception: ") && log_text.contains("hand, cup, tray, shelf"),
        "{log_text}"
    );
}

/// Issue 25 rows 3 and 4 under `grasp serve --perception`: a model with a second
/// background name in `rel_classes` loaded and then failed every request (a panic per
/// frame with a relation); a declared input of 200,000 pixels a side allocated 480 GB.
/// Both are refused before the server listens, exit 2, naming what is wrong.
#[test]
fn hostile_models_are_refused_before_serving() {
    if !grasp_test_support::tools_wanted(
        "onnx, onnxruntime and openpi-client in .venv (GRASP_PYTHON)",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let demo = dir.path().join("demo");
    let out = dir.path().join("out");
    let o = grasp()
        .args(["sim", "--seed", "4", "--actions", "1", "--out"])
        .arg(&demo)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let o = grasp()
        .arg("learn")
        .arg(demo.join("frames.jsonl"))
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let skills = common::workspace().join("crates/grasp-bank/data/dinner_skills.toml");
    for (model, words) in [
        (
            "bad_rel_classes.onnx",
            "metadata \"rel_classes\": \"bg\" at index 2",
        ),
        ("huge_input.onnx", "above the bound of 4096"),
    ] {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let log = dir.path().join("serve.log");
        let child = grasp()
            .arg("serve")
            .arg("--actions")
            .arg(out.join("report.json"))
            .arg("--skills")
            .arg(&skills)
            .arg("--sim")
            .arg("--perception")
            .arg(m.join(model))
            .arg("--ort-lib")
            .arg(ort_lib())
            .args(["--listen", &format!("127.0.0.1:{port}")])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let mut served = Served { child, port };
        let t = Instant::now();
        let status = loop {
            if let Some(s) = served.child.try_wait().unwrap() {
                break s;
            }
            assert!(
                t.elapsed() < Duration::from_secs(60),
                "{model}: grasp serve started (healthz {}): {}",
                healthz(port),
                std::fs::read_to_string(&log).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        let log_text = std::fs::read_to_string(&log).unwrap_or_default();
        assert_eq!(status.code(), Some(2), "{model}: {log_text}");
        assert!(log_text.contains(words), "{model}: {log_text}");
    }
}
