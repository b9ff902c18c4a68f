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
