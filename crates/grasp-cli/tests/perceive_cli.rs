//! End-to-end tests of `grasp perceive`, `grasp learn --model` and `grasp eval sgg` with
//! tiny ONNX models (built by crates/grasp-perceive/tests/make_models.py with the `onnx`
//! package) whose outputs follow coloured squares: red hand, blue cup, green tray, white
//! shelf. ONNX Runtime comes from the PyPI `onnxruntime` wheel in .venv, ffmpeg from the
//! system (`scripts/setup-python` installs both); a missing one fails the test.

mod common;

use common::scene::{models, ort_lib, render_frame, scene, Rect, N, SHELF, TRAY};
use common::{grasp, text};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Renders frames `0..n` as PNGs into `dir`.
fn render_pngs(dir: &Path, n: usize) {
    std::fs::create_dir_all(dir).unwrap();
    for f in 0..n {
        render_frame(f)
            .save(dir.join(format!("frame_{f:03}.png")))
            .unwrap();
    }
}

fn ffmpeg() -> Command {
    Command::new("ffmpeg")
}

/// The demonstration as an H.264 mp4 at 30 fps.
fn render_mp4(dir: &Path) -> PathBuf {
    let pngs = dir.join("pngs");
    render_pngs(&pngs, N);
    let out = dir.join("demo.mp4");
    let st = ffmpeg()
        .args(["-v", "error", "-y", "-framerate", "30", "-i"])
        .arg(pngs.join("frame_%03d.png"))
        .args(["-c:v", "libx264", "-crf", "12", "-pix_fmt", "yuv420p"])
        .arg(&out)
        .status()
        .expect("ffmpeg is installed (scripts/setup-python installs it)");
    assert!(st.success());
    out
}

fn perceive(args: &[&str]) -> std::process::Output {
    grasp()
        .arg("perceive")
        .args(args)
        .arg("--ort-lib")
        .arg(ort_lib())
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn lines(p: &Path) -> Vec<Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn object<'a>(frame: &'a Value, label: &str) -> Option<&'a Value> {
    frame["objects"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["label"] == label)
}

fn assert_box(o: &Value, r: Rect, tol: f64, what: &str) {
    let b: Vec<f64> = o["box"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (got, want) in b.iter().zip(r) {
        assert!(
            (got - f64::from(want)).abs() <= tol,
            "{what}: box {b:?}, drawn {r:?}"
        );
    }
}

fn relation(frame: &Value, subject: &str, predicate: &str, object_: &str) -> Option<f64> {
    let objs = frame["objects"].as_array().unwrap();
    frame["relations"].as_array()?.iter().find_map(|r| {
        let s = &objs[r["subject"].as_u64().unwrap() as usize]["label"];
        let o = &objs[r["object"].as_u64().unwrap() as usize]["label"];
        (s == subject && o == object_ && r["predicate"] == predicate)
            .then(|| r["score"].as_f64().unwrap())
    })
}

#[test]
fn react_model_on_pngs_gives_boxes_in_image_pixels_and_relations() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = dir.path().join("pngs");
    render_pngs(&pngs, N);
    let out = dir.path().join("frames.jsonl");
    let o = perceive(&[
        pngs.to_str().unwrap(),
        "--model",
        m.join("react.onnx").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("per frame: decode"), "{}", text(&o));
    let l = lines(&out);
    assert_eq!(
        l[0]["header"]["classes"],
        serde_json::json!(["hand", "cup", "tray", "shelf"])
    );
    assert_eq!(
        l[0]["header"]["predicates"],
        serde_json::json!(["on", "holding", "near"])
    );
    assert_eq!(l.len(), N + 1);
    // 640x480 is letterboxed to 640x640 (80 rows of border): the boxes come back in
    // the image's pixels. Bilinear scaling is the identity here, so boxes are exact.
    for f in [0, 25, 50, 75, 99] {
        let fr = &l[f + 1];
        assert_eq!(fr["frame"], f as u64);
        assert!(fr["image"]
            .as_str()
            .unwrap()
            .ends_with(&format!("frame_{f:03}.png")));
        let (hand, cup) = scene(f);
        assert_box(
            object(fr, "hand").unwrap(),
            hand,
            0.01,
            &format!("hand at {f}"),
        );
        assert_box(
            object(fr, "cup").unwrap(),
            cup,
            0.01,
            &format!("cup at {f}"),
        );
        assert_box(object(fr, "tray").unwrap(), TRAY, 0.01, "tray");
        assert_box(object(fr, "shelf").unwrap(), SHELF, 0.01, "shelf");
    }
    // Holding while the hand touches the cup (frames 19-79), not at the start.
    assert_eq!(relation(&l[1], "hand", "holding", "cup"), None);
    assert_eq!(relation(&l[26], "hand", "holding", "cup"), Some(1.0));
    assert_eq!(relation(&l[51], "hand", "holding", "cup"), Some(1.0));
    assert!(relation(&l[1], "cup", "on", "tray").is_some());
    assert_eq!(relation(&l[1], "cup", "on", "shelf"), None);
    assert!(relation(&l[76], "cup", "on", "shelf").is_some());
    // Frame times from --fps.
    assert_eq!(l[11]["t"].as_f64().unwrap(), 10.0 / 30.0);
}

#[test]
fn learn_from_an_mp4_learns_the_move() {
    if !grasp_test_support::tools_wanted(
        "onnx and the onnxruntime wheel in .venv (GRASP_PYTHON), and ffmpeg",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let video = render_mp4(dir.path());
    let out = dir.path().join("out");
    let o = grasp()
        .arg("learn")
        .arg(&video)
        .arg("--model")
        .arg(m.join("react.onnx"))
        .arg("--ort-lib")
        .arg(ort_lib())
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let acts = r["actions"].as_array().unwrap();
    assert_eq!(acts.len(), 1, "{}", text(&o));
    let a = &acts[0];
    let atom = |v: &Value| {
        format!(
            "{}({}, {})",
            v["predicate"].as_str().unwrap(),
            v["subject"].as_str().unwrap(),
            v["object"].as_str().unwrap()
        )
    };
    let set = |k: &str| {
        a[k].as_array()
            .unwrap()
            .iter()
            .map(atom)
            .collect::<Vec<_>>()
    };
    assert!(
        atom(&a["trigger"]).starts_with("holding(hand_"),
        "{}",
        atom(&a["trigger"])
    );
    assert!(
        set("pre")
            .iter()
            .any(|s| s.starts_with("on(cup_") && s.contains("tray_")),
        "{:?}",
        set("pre")
    );
    assert!(
        set("add")
            .iter()
            .any(|s| s.starts_with("on(cup_") && s.contains("shelf_")),
        "{:?}",
        set("add")
    );
    assert!(
        set("del")
            .iter()
            .any(|s| s.starts_with("on(cup_") && s.contains("tray_")),
        "{:?}",
        set("del")
    );
    assert_eq!(r["extra"]["inputs"][0]["frames"], N as u64);
    let domain = std::fs::read_to_string(out.join("domain.pddl")).unwrap();
    assert!(domain.contains("(:action"), "{domain}");
}

#[test]
fn perceive_reads_video_timestamps_and_streams_stdout() {
    if !grasp_test_support::tools_wanted(
        "onnx and the onnxruntime wheel in .venv (GRASP_PYTHON), and ffmpeg",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let video = render_mp4(dir.path());
    let o = perceive(&[
        video.to_str().unwrap(),
        "--model",
        m.join("react.onnx").to_str().unwrap(),
        "--out",
        "-",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let l: Vec<Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|x| serde_json::from_str(x).unwrap())
        .collect();
    assert_eq!(l.len(), N + 1);
    assert_eq!(l[0]["header"]["fps"], 30.0);
    for f in [0usize, 1, 57, 99] {
        let t = l[f + 1]["t"].as_f64().unwrap();
        assert!((t - f as f64 / 30.0).abs() < 1e-3, "frame {f}: t {t}");
    }
    // Lossy video: boxes within a few pixels of the drawing.
    let (hand, cup) = scene(50);
    assert_box(
        object(&l[51], "hand").unwrap(),
        hand,
        3.0,
        "hand in the video",
    );
    assert_box(object(&l[51], "cup").unwrap(), cup, 3.0, "cup in the video");
}

#[test]
fn stdin_stream_of_pngs() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = dir.path().join("pngs");
    render_pngs(&pngs, 3);
    let mut bytes = Vec::new();
    for f in 0..3 {
        bytes.extend(std::fs::read(pngs.join(format!("frame_{f:03}.png"))).unwrap());
    }
    let mut child = grasp()
        .args(["perceive", "-", "--fps", "10", "--out", "-", "--model"])
        .arg(m.join("react_dist.onnx"))
        .arg("--ort-lib")
        .arg(ort_lib())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(&bytes).unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let l: Vec<Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|x| serde_json::from_str(x).unwrap())
        .collect();
    assert_eq!(l.len(), 4);
    assert_eq!(l[3]["t"].as_f64().unwrap(), 0.2);
    // The distribution output: relations carry a score per predicate.
    let r = &l[1]["relations"].as_array().unwrap()[0];
    assert!(r["scores"].is_object(), "{r}");
    assert!(r["scores"]["on"].as_f64().unwrap() > 0.9, "{r}");
}

#[test]
fn yolo_model_detections_go_through_nms() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = dir.path().join("pngs");
    render_pngs(&pngs, 60);
    let out = dir.path().join("det.jsonl");
    let glob = format!("{}/frame_05*.png", pngs.display());
    let o = perceive(&[
        &glob,
        "--model",
        m.join("yolo.onnx").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let l = lines(&out);
    assert_eq!(l.len(), 11, "frames 50-59 and the header");
    assert_eq!(
        l[0]["header"]["classes"],
        serde_json::json!(["hand", "cup", "tray", "shelf"])
    );
    let fr = &l[1];
    // Each class has two anchors (the box, and the box grown by 2 px with a lower
    // score); NMS keeps one.
    assert_eq!(fr["objects"].as_array().unwrap().len(), 4, "{fr}");
    let (hand, cup) = scene(50);
    assert_box(object(fr, "hand").unwrap(), hand, 0.01, "hand");
    assert_box(object(fr, "cup").unwrap(), cup, 0.01, "cup");
    assert_eq!(
        object(fr, "cup").unwrap()["score"].as_f64().unwrap() as f32,
        0.9
    );
    assert!(fr.get("relations").is_none());
}

#[test]
fn bad_models_and_missing_runtime_are_clear_errors() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = dir.path().join("pngs");
    render_pngs(&pngs, 2);
    let out = dir.path().join("frames.jsonl");
    let run = |model: &str| {
        perceive(&[
            pngs.to_str().unwrap(),
            "--model",
            m.join(model).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = run("bad_outputs.onnx");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("expected a REACT export"), "{}", text(&o));
    assert!(text(&o).contains("\"scores\""), "{}", text(&o));
    let o = run("bad_meta.onnx");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("metadata \"obj_classes\""),
        "{}",
        text(&o)
    );
    let o = grasp()
        .arg("perceive")
        .arg(&pngs)
        .arg("--model")
        .arg(m.join("react.onnx"))
        .args(["--ort-lib", "/nonexistent/libonnxruntime.so", "--out"])
        .arg(&out)
        .env_remove("ORT_DYLIB_PATH")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("loading the ONNX Runtime library /nonexistent"),
        "{}",
        text(&o)
    );
    let o = grasp()
        .arg("perceive")
        .arg(&pngs)
        .arg("--model")
        .arg(m.join("react.onnx"))
        .arg("--out")
        .arg(&out)
        .env_remove("ORT_DYLIB_PATH")
        .output()
        .unwrap();
    assert!(
        text(&o).contains("pass --ort-lib PATH or set ORT_DYLIB_PATH"),
        "{}",
        text(&o)
    );
    // The CPU runtime has no CUDA provider: a clear error, not a silent CPU run.
    let o = perceive(&[
        pngs.to_str().unwrap(),
        "--model",
        m.join("react.onnx").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--device",
        "cuda",
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("CUDA"), "{}", text(&o));
    // A broken image in the input: its name, and no output.
    std::fs::write(pngs.join("frame_001.png"), b"\x89PNG broken").unwrap();
    let o = run("react.onnx");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("frame_001.png"), "{}", text(&o));
    assert!(!out.exists());
}

/// `grasp eval sgg` on perceived frames against a hand-written ground truth.
///
/// Frames 25 and 50 of the demonstration: the model sees `hand holding cup` in both,
/// `cup on tray` in frame 25 (the cup stands on it) and nothing under the cup in frame
/// 50 (it is in the air between tray and shelf).
/// Ground truth, image A (frame 25): hand holding cup, cup on tray, tray near shelf
/// (which the model never predicts): R = 2/3.
/// Image B (frame 50): hand holding cup, and the cup's box deliberately wrong (shifted
/// 30 px, IoU < 0.5) for `cup near hand`: R = 1/2.
/// R@K = (2/3 + 1/2) / 2 = 7/12 for every K (at most 3 predictions per image).
/// mR@K over on, holding, near: on = 1 (image A), holding = 1 (both), near = 0 (both
/// images' near triplets are missed): 2/3.
#[test]
fn eval_sgg_scores_perceived_frames() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = dir.path().join("pngs");
    std::fs::create_dir_all(&pngs).unwrap();
    render_frame(25).save(pngs.join("a.png")).unwrap();
    render_frame(50).save(pngs.join("b.png")).unwrap();
    let frames = dir.path().join("frames.jsonl");
    let o = perceive(&[
        pngs.to_str().unwrap(),
        "--model",
        m.join("react.onnx").to_str().unwrap(),
        "--out",
        frames.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let xywh = |r: Rect| [r[0], r[1], r[2] - r[0], r[3] - r[1]];
    let (ha, ca) = scene(25);
    let (hb, cb) = scene(50);
    let cb_off = [cb[0] + 30, cb[1], cb[2] + 30, cb[3]];
    let gt = serde_json::json!({
        // Listed in the other order than the frames: matched by file name.
        "images": [{"id": 2, "file_name": "b.png"}, {"id": 1, "file_name": "a.png"}],
        "categories": [{"id": 1, "name": "hand"}, {"id": 2, "name": "cup"}, {"id": 3, "name": "tray"}, {"id": 4, "name": "shelf"}],
        "rel_categories": [{"id": 0, "name": "__background__"}, {"id": 1, "name": "on"}, {"id": 2, "name": "holding"}, {"id": 3, "name": "near"}],
        "annotations": [
            {"id": 1, "image_id": 1, "category_id": 1, "bbox": xywh(ha)},
            {"id": 2, "image_id": 1, "category_id": 2, "bbox": xywh(ca)},
            {"id": 3, "image_id": 1, "category_id": 3, "bbox": xywh(TRAY)},
            {"id": 4, "image_id": 1, "category_id": 4, "bbox": xywh(SHELF)},
            {"id": 5, "image_id": 2, "category_id": 1, "bbox": xywh(hb)},
            {"id": 6, "image_id": 2, "category_id": 2, "bbox": xywh(cb)},
            {"id": 7, "image_id": 2, "category_id": 2, "bbox": xywh(cb_off)}
        ],
        "rel_annotations": [
            {"image_id": 1, "subject_id": 1, "object_id": 2, "predicate_id": 2},
            {"image_id": 1, "subject_id": 2, "object_id": 3, "predicate_id": 1},
            {"image_id": 1, "subject_id": 3, "object_id": 4, "predicate_id": 3},
            {"image_id": 2, "subject_id": 5, "object_id": 6, "predicate_id": 2},
            {"image_id": 2, "subject_id": 7, "object_id": 5, "predicate_id": 3}
        ]
    });
    let gt_path = dir.path().join("gt.json");
    std::fs::write(&gt_path, gt.to_string()).unwrap();
    let o = grasp()
        .args(["eval", "sgg", "--json", "--truth"])
        .arg(&gt_path)
        .arg("--frames")
        .arg(&frames)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let s: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["ks"], serde_json::json!([20, 50, 100]));
    for k in 0..3 {
        assert!(
            (s["recall"][k].as_f64().unwrap() - 7.0 / 12.0).abs() < 1e-9,
            "{s}"
        );
        assert!(
            (s["mean_recall"][k].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-9,
            "{s}"
        );
    }
    assert_eq!(s["images"], 2);
    // A ground truth naming an unknown annotation: exit 2 with the field.
    let bad = gt
        .to_string()
        .replace("\"subject_id\":7", "\"subject_id\":70");
    std::fs::write(&gt_path, bad).unwrap();
    let o = grasp()
        .args(["eval", "sgg", "--truth"])
        .arg(&gt_path)
        .arg("--frames")
        .arg(&frames)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("rel_annotations[4].subject_id: no annotation 70"),
        "{}",
        text(&o)
    );
}

/// One rendered frame in which the hand holds the cup (a relation of label `holding`),
/// in a folder of its own: the input of the hostile models' tests.
fn holding_pngs(dir: &Path) -> PathBuf {
    let pngs = dir.join("holding");
    std::fs::create_dir_all(&pngs).unwrap();
    render_frame(25).save(pngs.join("frame_025.png")).unwrap();
    pngs
}

/// `grasp perceive` of the holding frame with `model` into `out`.
fn perceive_model(model: &Path, input: &Path, out: &Path) -> std::process::Output {
    perceive(&[
        input.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// Issue 25 row 3: a second background-like name in `rel_classes` panicked (index
/// out of range, exit 101) on the first frame with a relation.
#[test]
fn a_second_background_name_in_rel_classes_is_exit_2_naming_it() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let out = dir.path().join("frames.jsonl");
    let o = perceive_model(
        &m.join("bad_rel_classes.onnx"),
        &holding_pngs(dir.path()),
        &out,
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("metadata \"rel_classes\": \"bg\" at index 2 is a background name"),
        "{}",
        text(&o)
    );
    assert!(!text(&o).contains("panicked"), "{}", text(&o));
    assert!(!out.exists());
}

/// Issue 25 row 4: a declared input of (1, 3, 200000, 200000) allocated 480 GB at
/// load (an abort, exit 134).
#[test]
fn a_huge_declared_input_is_exit_2_naming_the_bound() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let out = dir.path().join("frames.jsonl");
    let o = perceive_model(&m.join("huge_input.onnx"), &holding_pngs(dir.path()), &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o)
            .contains("[1, 3, 200000, 200000]: a side of 200000 pixels is above the bound of 4096"),
        "{}",
        text(&o)
    );
}

/// Issue 25 row 17: a NaN in a model's output and a model file that is not ONNX are
/// bad input (exit 2, as docs/limits.md says), not failures (exit 1).
#[test]
fn a_nan_output_and_a_file_that_is_not_onnx_are_exit_2() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = holding_pngs(dir.path());
    let out = dir.path().join("frames.jsonl");
    let o = perceive_model(&m.join("nan_boxes.onnx"), &pngs, &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("frame_025.png): output \"boxes\": [0][1] = NaN: not a finite number"),
        "{}",
        text(&o)
    );
    let not_onnx = dir.path().join("not.onnx");
    std::fs::write(&not_onnx, "not a model\n").unwrap();
    let o = perceive_model(&not_onnx, &pngs, &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("loading model"), "{}", text(&o));
    assert!(!out.exists());
}

/// Issue 25 row 14: the clause of a bad output was printed twice (`model output:
/// output "boxes": ...: output "boxes": ...`), the wrapper's message carrying its
/// source's text and the chain printing the source again.
#[test]
fn a_bad_output_is_named_once() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let out = dir.path().join("frames.jsonl");
    let o = perceive_model(&m.join("boxes_3d.onnx"), &holding_pngs(dir.path()), &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        e.contains(
            "output \"boxes\": expected a 2-D tensor (rows, columns), found shape [2, 1, 6]"
        ),
        "{e}"
    );
    assert_eq!(e.matches("found shape").count(), 1, "{e}");
}

/// Issue 25 row 15: `ORT_DYLIB_PATH=` (set, empty) was clap's "a value is required for
/// `--ort-lib`"; it is the runtime's message saying how to get the library.
#[test]
fn an_empty_ort_dylib_path_gets_the_runtime_message() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let o = grasp()
        .arg("perceive")
        .arg(holding_pngs(dir.path()))
        .arg("--model")
        .arg(m.join("react.onnx"))
        .arg("--out")
        .arg(dir.path().join("frames.jsonl"))
        .env("ORT_DYLIB_PATH", "")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("a value is required"), "{}", text(&o));
    assert!(
        text(&o).contains("pass --ort-lib PATH or set ORT_DYLIB_PATH")
            && text(&o).contains("pip install onnxruntime"),
        "{}",
        text(&o)
    );
    // The variable, when set, is the library (no --ort-lib).
    let o = grasp()
        .arg("perceive")
        .arg(holding_pngs(dir.path()))
        .arg("--model")
        .arg(m.join("react.onnx"))
        .arg("--out")
        .arg(dir.path().join("frames.jsonl"))
        .env("ORT_DYLIB_PATH", ort_lib())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
}

/// Issue 25 row 5: a model giving 20,000 boxes a frame went to the tracker uncapped
/// (minutes per frame: it is quadratic), where the same frames from a file are refused
/// at 4,096. Now the same cap: an error, or with --lenient the best scores kept.
#[test]
fn learn_with_a_model_caps_the_objects_per_frame() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let pngs = holding_pngs(dir.path());
    let learn = |lenient: bool| {
        let mut c = grasp();
        c.arg("learn")
            .arg(&pngs)
            .arg("--model")
            .arg(m.join("many_boxes.onnx"))
            .arg("--ort-lib")
            .arg(ort_lib())
            .arg("--out")
            .arg(dir.path().join("out"))
            .arg("--quiet")
            .stdin(Stdio::null());
        if lenient {
            c.arg("--lenient");
        }
        c.output().unwrap()
    };
    let o = learn(false);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains(
            "frame_025.png): output \"boxes\": 20000 objects, more than the cap of 4096 per frame"
        ),
        "{}",
        text(&o)
    );
    let o = learn(true);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("dropped 15904 objects over the per-frame cap of 4096"),
        "{}",
        text(&o)
    );
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/report.json")).unwrap())
            .unwrap();
    assert_eq!(
        r["extra"]["inputs"][0]["dropped"]["objects over the per-frame cap"],
        15904
    );
    // grasp perceive has the cap too.
    let o = perceive_model(
        &m.join("many_boxes.onnx"),
        &pngs,
        &dir.path().join("frames.jsonl"),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("cap of 4096 per frame"), "{}", text(&o));
}

/// The demonstration as an mp4 whose index is at the front (`+faststart`), cut after
/// half its bytes: its container still announces 100 frames.
fn cut_mp4(dir: &Path) -> PathBuf {
    let pngs = dir.join("pngs");
    render_pngs(&pngs, N);
    let whole = dir.join("whole.mp4");
    let st = ffmpeg()
        .args(["-v", "error", "-y", "-framerate", "30", "-i"])
        .arg(pngs.join("frame_%03d.png"))
        .args(["-c:v", "libx264", "-crf", "12", "-pix_fmt", "yuv420p"])
        .args(["-movflags", "+faststart"])
        .arg(&whole)
        .status()
        .expect("ffmpeg is installed (scripts/setup-python installs it)");
    assert!(st.success());
    let bytes = std::fs::read(&whole).unwrap();
    let cut = dir.join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    cut
}

/// Issue 25 row 6: an mp4 cut in half gave exit 0 with half the frames and no word.
/// Now the end before the frames the container announces is an error, or with
/// --lenient a warning that counts the missing frames.
#[test]
fn a_video_cut_short_is_an_error_or_a_counted_warning() {
    if !grasp_test_support::tools_wanted(
        "onnx and the onnxruntime wheel in .venv (GRASP_PYTHON), and ffmpeg",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let video = cut_mp4(dir.path());
    let out = dir.path().join("frames.jsonl");
    let model = m.join("react.onnx");
    let run = |extra: &[&str]| {
        let mut args = vec![
            video.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        perceive(&args)
    };
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = text(&o);
    let at = e
        .find("cut.mp4: the video ended after ")
        .unwrap_or_else(|| panic!("{e}"));
    let decoded: usize = e[at + "cut.mp4: the video ended after ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        e.contains(&format!(
            "the video ended after {decoded} frames, but its container announces {N} (is the file cut?)"
        )),
        "{e}"
    );
    assert!(decoded > 0 && decoded < N, "{e}");
    assert!(!out.exists());
    let o = run(&["--lenient"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(&format!(
            "kept the {decoded} frames, {} missing",
            N - decoded
        )),
        "{}",
        text(&o)
    );
    assert_eq!(lines(&out).len(), decoded + 1);
    // grasp learn VIDEO --model the same.
    let learn = |lenient: bool| {
        let mut c = grasp();
        c.arg("learn")
            .arg(&video)
            .arg("--model")
            .arg(m.join("react.onnx"))
            .arg("--ort-lib")
            .arg(ort_lib())
            .arg("--out")
            .arg(dir.path().join("out"))
            .arg("--quiet")
            .stdin(Stdio::null());
        if lenient {
            c.arg("--lenient");
        }
        c.output().unwrap()
    };
    let o = learn(false);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("the video ended after {decoded} frames")),
        "{}",
        text(&o)
    );
    assert_eq!(text(&o).matches("cut.mp4").count(), 1, "{}", text(&o));
    let o = learn(true);
    assert!(o.status.success(), "{}", text(&o));
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/report.json")).unwrap())
            .unwrap();
    assert_eq!(r["extra"]["inputs"][0]["frames"], decoded as u64);
    assert_eq!(
        r["extra"]["inputs"][0]["dropped"]["frames the container announces but the video lacks"],
        (N - decoded) as u64
    );
}

/// Issue 25 row 7: `.ppm`, `.bmp` and `.webp` files are image types of `grasp
/// perceive` (a folder of them is read as images), yet each was "The image format ...
/// is not supported". The same frame in each type gives the PNG's objects.
#[test]
fn every_listed_image_type_is_perceived_as_the_png() {
    if !grasp_test_support::tools_wanted(
        "onnx and the onnxruntime wheel in .venv (GRASP_PYTHON), and ffmpeg",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let png = holding_pngs(dir.path()).join("frame_025.png");
    let model = m.join("react.onnx");
    let objects = |input: &Path| {
        let out = dir.path().join("frames.jsonl");
        let o = perceive_model(&model, input, &out);
        assert!(o.status.success(), "{}: {}", input.display(), text(&o));
        lines(&out)[1..]
            .iter()
            .map(|f| f["objects"].clone())
            .collect::<Vec<_>>()
    };
    let want = objects(&png);
    assert_eq!(want.len(), 1);
    assert!(!want[0].as_array().unwrap().is_empty());
    let types = dir.path().join("types");
    std::fs::create_dir_all(&types).unwrap();
    for (ext, args) in [
        ("ppm", &[][..]),
        ("bmp", &[][..]),
        ("webp", &["-lossless", "1"][..]),
    ] {
        let file = types.join(format!("frame.{ext}"));
        let st = ffmpeg()
            .args(["-v", "error", "-y", "-i"])
            .arg(&png)
            .args(args)
            .arg(&file)
            .status()
            .unwrap();
        assert!(st.success(), "ffmpeg writing {ext}");
        assert_eq!(objects(&file), want, "{ext}");
    }
    // The folder: its three files, each the PNG's objects.
    assert_eq!(objects(&types), vec![want[0].clone(); 3]);
}

/// Every option of `grasp learn` works the same whatever the input: `--timeline` and
/// `--actions-jsonl` with `--model` write what they write for the model's frames
/// perceived first (issue 25: `--model --timeline` wrote no timeline).
#[test]
fn learn_with_a_model_writes_the_timeline_and_the_action_stream_of_its_frames() {
    if !grasp_test_support::tools_wanted(
        "onnx and the onnxruntime wheel in .venv (GRASP_PYTHON), and ffmpeg",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let m = models(dir.path());
    let video = render_mp4(dir.path());
    let model = m.join("react.onnx");
    let learn = |input: &Path, out: &Path, with_model: bool| {
        let mut c = grasp();
        c.arg("learn").arg(input);
        if with_model {
            c.arg("--model").arg(&model).arg("--ort-lib").arg(ort_lib());
        }
        let o = c
            .arg("--timeline")
            .arg("--actions-jsonl")
            .arg(out.with_extension("actions.jsonl"))
            .arg("--out")
            .arg(out)
            .arg("--quiet")
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
    };
    let direct = dir.path().join("direct");
    learn(&video, &direct, true);
    let frames = dir.path().join("frames.jsonl");
    let o = perceive(&[
        video.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--out",
        frames.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let read = dir.path().join("read");
    learn(&frames, &read, false);
    let timeline = std::fs::read_to_string(direct.join("timeline.jsonl"))
        .unwrap_or_else(|e| panic!("--model --timeline: {e}"));
    assert!(timeline.lines().count() > 2, "{timeline}");
    assert_eq!(
        timeline,
        std::fs::read_to_string(read.join("timeline.jsonl")).unwrap()
    );
    let actions = std::fs::read_to_string(direct.with_extension("actions.jsonl")).unwrap();
    assert_eq!(actions.lines().count(), 1, "{actions}");
    assert_eq!(
        actions,
        std::fs::read_to_string(read.with_extension("actions.jsonl")).unwrap()
    );
}
