//! A run's output files are replaced as a set or not at all.

mod common;
use common::*;

#[test]
fn outputs_are_all_new_or_all_old_when_one_cannot_be_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for seed in ["2", "3"] {
        let o = run(&[
            "sim",
            "--out",
            d.join(seed).to_str().unwrap(),
            "--seed",
            seed,
            "--actions",
            "3",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let out = d.join("out");
    let learn = |seed: &str| {
        run(&[
            "learn",
            d.join(seed).join("frames.jsonl").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
    };
    assert!(learn("2").status.success());
    let before: Vec<String> = ["domain.pddl", "problem.pddl", "ontology.json"]
        .iter()
        .map(|f| std::fs::read_to_string(out.join(f)).unwrap())
        .collect();
    // report.json, the last file written, cannot be replaced: a non-empty folder.
    std::fs::remove_file(out.join("report.json")).unwrap();
    std::fs::create_dir_all(out.join("report.json/keep")).unwrap();
    let o = learn("3");
    assert!(!o.status.success(), "the run must fail");
    let after: Vec<String> = ["domain.pddl", "problem.pddl", "ontology.json"]
        .iter()
        .map(|f| std::fs::read_to_string(out.join(f)).unwrap())
        .collect();
    assert_eq!(before, after, "no file of the second run may stay");
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.iter().all(|n| !n.starts_with('.')),
        "temporaries or backups left: {names:?}"
    );
}

/// `--out /dev/null` or `--out /dev/stdout` must write into the device, not rename a
/// plain file over it (as root that replaces `/dev/null` for every later process). A
/// FIFO stands in for the device so that the test can never damage the real one.
#[test]
fn an_output_that_is_a_fifo_is_written_through_and_stays_a_fifo() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("tracks.fifo");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let det = workspace().join("crates/grasp-track/tests/data/synth20/det.txt");
    let o = run(&[
        "track",
        det.to_str().unwrap(),
        "--out",
        fifo.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // Checked before joining: a reader left on a replaced FIFO would wait for ever.
    let kind = std::fs::symlink_metadata(&fifo).unwrap().file_type();
    assert!(kind.is_fifo(), "the FIFO was replaced by {kind:?}");
    let rows = reader.join().unwrap();
    assert!(rows.lines().count() > 100, "{} rows", rows.lines().count());
    let left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["tracks.fifo"], "no temporary left beside it");
}
