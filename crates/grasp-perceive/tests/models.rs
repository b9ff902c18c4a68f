//! The tiny models of make_models.py through the real ONNX Runtime (the PyPI wheel in
//! the tests' Python: $GRASP_PYTHON, else the workspace's .venv; run
//! scripts/setup-python). A missing runtime fails, it does not skip.

use grasp_perceive::{Image, Model, ModelKind, PerceiveOptions, Runtime, RuntimeError};
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> PathBuf {
    let p = std::env::var_os("GRASP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python"));
    assert!(
        p.exists(),
        "{} not found: run scripts/setup-python",
        p.display()
    );
    p
}

fn setup() -> (tempfile::TempDir, &'static Runtime) {
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/make_models.py");
    let o = Command::new(python())
        .arg(script)
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(python())
        .args(["-c", "import glob, os, onnxruntime as o; print(sorted(glob.glob(os.path.join(os.path.dirname(o.__file__), 'capi', 'libonnxruntime.so*')))[0])"])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "onnxruntime missing: run scripts/setup-python"
    );
    let lib = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
    (dir, Runtime::load(Some(&lib)).unwrap())
}

/// A 1280x720 image, dark, with a red square (the hand) at x 100..200, y 50..150 and a
/// blue one (the cup) right below it, touching.
fn image() -> Image {
    let (w, h) = (1280u32, 720u32);
    let mut rgb = vec![30u8; (w * h * 3) as usize];
    let mut fill = |x0: u32, y0: u32, x1: u32, y1: u32, c: [u8; 3]| {
        for y in y0..y1 {
            for x in x0..x1 {
                let i = ((y * w + x) * 3) as usize;
                rgb[i..i + 3].copy_from_slice(&c);
            }
        }
    };
    fill(100, 50, 200, 150, [255, 0, 0]);
    fill(120, 150, 180, 230, [0, 0, 255]);
    Image {
        index: 0,
        t: 0.0,
        width: w,
        height: h,
        rgb,
        name: None,
    }
}

#[test]
fn models_are_recognised_and_follow_the_squares() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let (dir, rt) = setup();
    let mut m = Model::load(
        rt,
        &dir.path().join("react_dist.onnx"),
        PerceiveOptions::default(),
    )
    .unwrap();
    assert!(matches!(m.kind(), ModelKind::React { dist: Some(d), .. } if d == "rel_dists"));
    assert_eq!(m.class_names(), ["hand", "cup", "tray", "shelf"]);
    assert_eq!(m.predicate_names(), ["on", "holding", "near"]);
    assert_eq!(m.input_size(), 640);
    let d = m.infer(&image()).unwrap();
    // Scale 0.5 into the 640 square: the squares land on even pixels, so the boxes come
    // back exact.
    assert_eq!(d.objects.len(), 2);
    assert_eq!(d.objects[0].bbox.to_array(), [100.0, 50.0, 200.0, 150.0]);
    assert_eq!(d.objects[1].bbox.to_array(), [120.0, 150.0, 180.0, 230.0]);
    assert_eq!(d.relations.len(), 1);
    assert_eq!(m.timings.frames, 1);

    let mut y = Model::load(
        rt,
        &dir.path().join("yolo.onnx"),
        PerceiveOptions::default(),
    )
    .unwrap();
    assert!(matches!(y.kind(), ModelKind::Yolo { .. }));
    let d = y.infer(&image()).unwrap();
    assert_eq!(d.objects.len(), 2, "{d:?}");
    assert_eq!(d.objects[1].bbox.to_array(), [120.0, 150.0, 180.0, 230.0]);
}

#[test]
fn wrong_outputs_and_metadata_are_refused() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let (dir, rt) = setup();
    match Model::load(
        rt,
        &dir.path().join("bad_outputs.onnx"),
        PerceiveOptions::default(),
    ) {
        Err(RuntimeError::Signature { what, .. }) => {
            assert!(what.contains("[\"boxes\", \"scores\"]"), "{what}")
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("accepted"),
    }
    match Model::load(
        rt,
        &dir.path().join("bad_meta.onnx"),
        PerceiveOptions::default(),
    ) {
        Err(RuntimeError::Meta { error, .. }) => assert_eq!(error.key, "obj_classes"),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("accepted"),
    }
    assert!(matches!(
        Model::load(
            rt,
            &dir.path().join("none.onnx"),
            PerceiveOptions::default()
        ),
        Err(RuntimeError::Model { .. })
    ));
    // Another library than the loaded one.
    assert!(matches!(
        Runtime::load(Some(Path::new("/elsewhere.so"))),
        Err(RuntimeError::OtherLibrary { .. })
    ));
}

/// Issue 25 row 3: a second background-like name in `rel_classes` made label 2 a
/// predicate of no name; the decoder indexed past the predicate list (a panic, exit
/// 101, every request of `grasp serve --perception` failing). Now the load refuses it.
#[test]
fn a_second_background_name_in_rel_classes_is_refused_at_load() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let (dir, rt) = setup();
    match Model::load(
        rt,
        &dir.path().join("bad_rel_classes.onnx"),
        PerceiveOptions::default(),
    ) {
        Err(RuntimeError::Meta { error, .. }) => {
            assert_eq!(error.key, "rel_classes");
            assert!(error.what.contains("\"bg\" at index 2"), "{}", error.what);
        }
        Err(e) => panic!("{e}"),
        Ok(mut m) => {
            // Today's code loads it; running it on the touching squares panics.
            let d = m.infer(&image());
            panic!("accepted: {d:?}");
        }
    }
}

/// Issue 25 row 4: a model declaring a (1, 3, 200000, 200000) input made the load
/// allocate its input buffer, 480 GB (an abort). Now the load refuses it, naming the
/// bound.
#[test]
fn a_huge_declared_input_is_refused_against_the_bound() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let (dir, rt) = setup();
    match Model::load(
        rt,
        &dir.path().join("huge_input.onnx"),
        PerceiveOptions::default(),
    ) {
        Err(RuntimeError::Signature { what, .. }) => {
            assert!(what.contains("[1, 3, 200000, 200000]"), "{what}");
            assert!(what.contains("above the bound of 4096"), "{what}");
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("accepted"),
    }
}

/// Issue 25 row 5: a model giving 20,000 boxes a frame fed the tracker (quadratic)
/// without a cap, where the same frames from a file are refused at 4,096. Now the
/// model's frames have that cap: an error, or for a lenient model the best scores.
#[test]
fn a_frame_over_the_object_cap_is_an_error_or_keeps_the_best() {
    if !grasp_test_support::tools_wanted("onnx and the onnxruntime wheel in .venv (GRASP_PYTHON)") {
        return;
    }
    let (dir, rt) = setup();
    let path = dir.path().join("many_boxes.onnx");
    let mut m = Model::load(rt, &path, PerceiveOptions::default()).unwrap();
    match m.infer(&image()) {
        Err(RuntimeError::Decode(e)) => {
            assert_eq!(e.output, "boxes");
            assert_eq!(e.what, "20000 objects, more than the cap of 4096 per frame");
        }
        Err(e) => panic!("{e}"),
        Ok(d) => panic!("accepted {} objects", d.objects.len()),
    }
    let lenient = PerceiveOptions {
        lenient: true,
        ..PerceiveOptions::default()
    };
    let mut m = Model::load(rt, &path, lenient).unwrap();
    let d = m.infer(&image()).unwrap();
    assert_eq!(d.objects.len(), 4096);
    // Scores 0.5 + (i % 7) / 20: the best are the 0.8s, then the 0.75s.
    assert!(
        d.objects.iter().all(|o| o.score >= 0.75),
        "{:?}",
        d.objects[0]
    );
    assert_eq!(
        (m.capped.frames, m.capped.objects, m.capped.most),
        (1, 20000 - 4096, 20000)
    );
}
