//! `grasp plan` through the binary: bounds and mismatched inputs.

mod common;
use common::*;

fn data(name: &str) -> String {
    workspace()
        .join("crates/grasp-plan/tests/data")
        .join(name)
        .to_str()
        .unwrap()
        .to_owned()
}

#[test]
fn a_problem_for_another_domain_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let problem = std::fs::read_to_string(data("multistep/problem.pddl")).unwrap();
    let domain_line = problem
        .lines()
        .find(|l| l.contains("(:domain"))
        .unwrap()
        .to_owned();
    let other = problem.replace(&domain_line, "  (:domain someone-else)");
    let p = dir.path().join("problem.pddl");
    std::fs::write(&p, other).unwrap();
    let o = run(&[
        "plan",
        "--domain",
        &data("multistep/domain.pddl"),
        "--problem",
        p.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("someone-else"), "{stderr}");
}

#[test]
fn the_search_stops_at_its_expansion_bound() {
    // multistep needs 9 expansions.
    let o = run(&[
        "plan",
        "--domain",
        &data("multistep/domain.pddl"),
        "--problem",
        &data("multistep/problem.pddl"),
        "--max-expansions",
        "3",
    ]);
    assert_eq!(
        o.status.code(),
        Some(12),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&[
        "plan",
        "--domain",
        &data("multistep/domain.pddl"),
        "--problem",
        &data("multistep/problem.pddl"),
    ]);
    assert!(o.status.success());
}

#[test]
fn help_names_the_default_bounds() {
    let o = run(&["plan", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("2000000") && help.contains("120"), "{help}");
}
