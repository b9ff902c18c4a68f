//! The checks of the `pddl` fuzz target (`fuzz/` at the top of the repository), shared with the
//! stable-toolchain replay of its corpus (`crates/grasp-test-support/tests/fuzz_corpus.rs`).
//! Not a public API.

use crate::{
    check_domain, check_problem, parse_domain, parse_domain_spanned, parse_plan, parse_problem,
    parse_problem_spanned, plan, validate_plan, Diagnostics, Domain, PlanError, PlanOptions, Pos,
    Problem, Strategy,
};
use grasp_domain::TypedName;
use std::time::Duration;

/// Splits `data` (lossily decoded as UTF-8) at NUL characters into a domain, a problem and
/// a plan, and reads each. Panics when a check fails:
///
/// * a parse error's position is inside its text;
/// * a domain (problem) that parses prints, with `to_string()`, to text that parses back
///   to an equal value (`:types`, `:constants` and `:objects` compared as sets: the
///   printer groups them by parent type, which may reorder them, and their order means
///   nothing in PDDL);
/// * for a domain and problem that parse, every diagnostic of [`check_domain`],
///   [`check_problem`] and [`plan`] has a position inside the text of the file it names;
/// * [`plan`] with at most 1,000 expansions and 10,000 ground actions, greedy and
///   optimal, does not panic, and a plan it finds validates.
pub fn pddl(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let mut parts = text.splitn(3, '\0');
    let (dt, pt, plan_text) = (
        parts.next().unwrap_or(""),
        parts.next().unwrap_or(""),
        parts.next().unwrap_or(""),
    );
    for t in [dt, pt, plan_text] {
        if let Err(e) = parse_plan(t) {
            check_pos(e.pos, t, &e);
        }
    }
    let domain = match parse_domain_spanned(dt) {
        Ok(d) => d,
        Err(e) => return check_pos(e.pos, dt, &e),
    };
    let printed = domain.to_string();
    let back = parse_domain(&printed)
        .unwrap_or_else(|e| panic!("a printed domain does not read back: {e}\n{printed}"));
    assert_eq!(
        unordered_domain(back),
        unordered_domain((*domain).clone()),
        "domain changed in print and read\n{printed}"
    );
    let problem = match parse_problem_spanned(pt) {
        Ok(p) => p,
        Err(e) => return check_pos(e.pos, pt, &e),
    };
    let printed = problem.to_string();
    let back = parse_problem(&printed)
        .unwrap_or_else(|e| panic!("a printed problem does not read back: {e}\n{printed}"));
    assert_eq!(
        unordered_problem(back),
        unordered_problem((*problem).clone()),
        "problem changed in print and read\n{printed}"
    );

    let domain = domain.in_file("domain");
    let problem = problem.in_file("problem");
    let located = |diags: &Diagnostics| {
        for x in &diags.0 {
            let pos = x
                .pos
                .unwrap_or_else(|| panic!("diagnostic without a position: {x}"));
            let text = match x.file.as_deref() {
                Some("domain") => dt,
                Some("problem") => pt,
                other => panic!("diagnostic in file {other:?}: {x}"),
            };
            check_pos(pos, text, x);
        }
    };
    located(&check_domain(&domain));
    located(&check_problem(&domain, &problem));
    for strategy in [Strategy::Greedy, Strategy::Optimal] {
        let options = PlanOptions {
            strategy,
            max_expansions: Some(1_000),
            max_ground_actions: 10_000,
            time_limit: Some(Duration::from_secs(5)),
            ..PlanOptions::default()
        };
        match plan(&domain, &problem, &options) {
            Ok(s) => {
                located(&s.warnings);
                if let Err(e) = validate_plan(&domain, &problem, &s.plan) {
                    panic!("the plan found does not validate: {e}\n{}", s.plan);
                }
            }
            Err(PlanError::Invalid(d)) => located(&d),
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
}

/// `pos` is on a line of `text` and at most one column past its end.
fn check_pos(pos: Pos, text: &str, what: &dyn std::fmt::Display) {
    let line = text.split('\n').nth((pos.line as usize).wrapping_sub(1));
    let Some(line) = line else {
        panic!("position {pos} is past the last line: {what}");
    };
    let cols = line.chars().count() + 1;
    assert!(
        pos.col >= 1 && pos.col as usize <= cols,
        "position {pos} is outside its line of {} characters: {what}",
        cols - 1
    );
}

fn by_name(list: &mut [TypedName]) {
    list.sort_by(|a, b| (&a.name, &a.ty).cmp(&(&b.name, &b.ty)));
}

/// The domain with the lists the printer regroups sorted.
fn unordered_domain(mut d: Domain) -> Domain {
    by_name(&mut d.types);
    by_name(&mut d.constants);
    d
}

/// The problem with its objects sorted.
fn unordered_problem(mut p: Problem) -> Problem {
    by_name(&mut p.objects);
    p
}
