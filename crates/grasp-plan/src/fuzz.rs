//! Thousands of mutated inputs must give errors or plans, never panics (a deterministic
//! mutator over the fixtures, so failures reproduce).

use super::*;

const FIXTURES: &[(&str, &str)] = &[
    (
        include_str!("../tests/data/dinner-seed3/domain.pddl"),
        include_str!("../tests/data/dinner-seed3/problem.pddl"),
    ),
    (
        include_str!("../tests/data/dinner-seed8/domain.pddl"),
        include_str!("../tests/data/dinner-seed8/problem.pddl"),
    ),
    (
        include_str!("../tests/data/multistep/domain.pddl"),
        include_str!("../tests/data/multistep/problem.pddl"),
    ),
    (
        include_str!("../tests/data/negative/domain.pddl"),
        include_str!("../tests/data/negative/problem.pddl"),
    ),
    (
        include_str!("../tests/data/hierarchy/domain.pddl"),
        include_str!("../tests/data/hierarchy/problem.pddl"),
    ),
    (
        include_str!("../tests/data/unsolvable/domain.pddl"),
        include_str!("../tests/data/unsolvable/problem.pddl"),
    ),
];

/// Fragments that stress the grammar: structure, keywords, unsupported features.
const SNIPPETS: &[&str] = &[
    "(",
    ")",
    "()",
    " - ",
    "-",
    "?x",
    "?",
    ":action",
    ":parameters",
    ":precondition",
    ":effect",
    "and",
    "not",
    "(not ",
    "(and ",
    " object",
    "either",
    "(either a b)",
    "forall",
    "when",
    "(= ?x ?y)",
    "0",
    "3.5",
    ";",
    "\n",
    ":types",
    "- object",
    "(below ?o ?plate)",
    "(inside fork_3 plate_2)",
    "é",
    "\t",
    "(:requirements :adl)",
    "?o",
    "knife",
    "plate",
    "hand_4",
    "(:constants c - object)",
    "\n; trigger: (below ?o ?plate)\n",
    "; trigger: (",
    "; trigger: (inside ?a ?x)",
];

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut s: Vec<char> = text.chars().collect();
    for _ in 0..1 + rng.below(2) {
        let len = s.len();
        let at = rng.below(len + 1);
        match rng.below(8) {
            6 | 7 => {
                // Word-level: replace a word by another word of the text, which keeps
                // the syntax and tends to break the semantics (types, arities, names).
                let text: String = s.iter().collect();
                let words: Vec<&str> = text.split_whitespace().collect();
                if words.len() >= 2 {
                    let a = rng.below(words.len());
                    let b = rng.below(words.len());
                    let strip = |w: &str| w.trim_matches(|c| c == '(' || c == ')').to_string();
                    let (from, to) = (strip(words[a]), strip(words[b]));
                    if !from.is_empty() && !to.is_empty() {
                        let replaced = text.replacen(&from, &to, 1 + rng.below(2));
                        s = replaced.chars().collect();
                    }
                }
            }
            0 => {
                let end = (at + 1 + rng.below(12)).min(len);
                s.drain(at.min(end)..end);
            }
            1 => {
                let snip = SNIPPETS[rng.below(SNIPPETS.len())];
                s.splice(at..at, snip.chars());
            }
            2 => {
                let end = (at + 1 + rng.below(40)).min(len);
                let copy: Vec<char> = s[at.min(end)..end].to_vec();
                let to = rng.below(s.len() + 1);
                s.splice(to..to, copy);
            }
            3 if at < len => {
                let c = b"()-?:; \nabz019_"[rng.below(15)] as char;
                s[at] = c;
            }
            4 => s.truncate(at),
            _ => {
                // Swap two characters (often a parenthesis with a name).
                if len >= 2 {
                    let b = rng.below(len);
                    s.swap(at.min(len - 1), b);
                }
            }
        }
    }
    s.into_iter().collect()
}

/// Every diagnostic of input read from text points into it.
fn assert_located(diags: &Diagnostics, domain: &str, problem: &str) {
    for x in &diags.0 {
        assert!(
            x.pos.is_some(),
            "unlocated diagnostic {x}\nfor\n{domain}\n{problem}"
        );
    }
}

/// Reads, checks, prints and plans; returns the number of plans found (one per strategy) and
/// whether the domain was read with a schema trigger.
fn exercise(domain: &str, problem: &str) -> (usize, bool) {
    let (Ok(d), Ok(p)) = (parse_domain_spanned(domain), parse_problem_spanned(problem)) else {
        return (0, false);
    };
    let triggered = d.actions.iter().any(|a| a.trigger.is_some());
    assert_located(&check_domain(&d), domain, problem);
    assert_located(&check_problem(&d, &p), domain, problem);
    // What grasp-domain writes, the reader takes back: printing is a fixpoint.
    let (dt, pt) = (d.to_string(), p.to_string());
    let again = parse_domain(&dt).unwrap_or_else(|e| panic!("{e}\nreading back\n{dt}"));
    assert_eq!(again.to_string(), dt);
    let again = parse_problem(&pt).unwrap_or_else(|e| panic!("{e}\nreading back\n{pt}"));
    assert_eq!(again.to_string(), pt);
    let opts = PlanOptions {
        max_expansions: Some(500),
        max_ground_actions: 20_000,
        ..PlanOptions::default()
    };
    let mut planned = 0;
    for strategy in [Strategy::Greedy, Strategy::Optimal] {
        let o = PlanOptions {
            strategy,
            ..opts.clone()
        };
        match plan(&d, &p, &o) {
            Ok(s) => {
                assert_located(&s.warnings, domain, problem);
                // A checked, solved task's plan must replay.
                assert!(
                    validate_plan(&d, &p, &s.plan).is_ok(),
                    "invalid plan {}\nfor\n{domain}\n{problem}",
                    s.plan
                );
                planned += 1;
            }
            Err(e) => {
                if let PlanError::Invalid(diags) = &e {
                    assert_located(diags, domain, problem);
                }
                let _ = e.to_string();
            }
        }
    }
    (planned, triggered)
}

#[test]
fn mutated_inputs_never_panic() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let mut planned = 0;
    let mut runs = 0;
    for (d, p) in FIXTURES {
        for i in 0..1500 {
            let (md, mp) = match i % 3 {
                0 => (mutate(d, &mut rng), p.to_string()),
                1 => (d.to_string(), mutate(p, &mut rng)),
                _ => (mutate(d, &mut rng), mutate(p, &mut rng)),
            };
            let r = std::panic::catch_unwind(|| exercise(&md, &mp));
            match r {
                Ok((n, _)) => planned += n,
                Err(_) => panic!("panic on input:\n{md}\n---\n{mp}"),
            }
            let _ = parse_plan(&mutate("(a b c)\n(d e)\n; cost = 2", &mut rng));
            runs += 1;
        }
    }
    assert_eq!(runs, 9000);
    // The mutations must not all be rejected by the parser, or the test says little.
    assert!(
        planned > 500,
        "only {planned} mutated inputs reached a plan"
    );
}

#[test]
fn mutated_trigger_comments_never_panic() {
    // A learned domain as grasp writes it, with a trigger comment in every action.
    let (d, p) = FIXTURES[0];
    let d = d.replace(
        "    :parameters (?a - hand",
        "    ; trigger: (holding ?a ?o)\n    :parameters (?a - hand",
    );
    assert!(parse_domain(&d)
        .unwrap()
        .actions
        .iter()
        .all(|a| a.trigger.is_some()));
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut planned, mut triggers) = (0, 0);
    for _ in 0..1500 {
        let md = mutate(&d, &mut rng);
        match std::panic::catch_unwind(|| exercise(&md, p)) {
            Ok((n, t)) => {
                planned += n;
                triggers += usize::from(t);
            }
            Err(_) => panic!("panic on input:\n{md}\n---\n{p}"),
        }
    }
    assert!(
        triggers > 100,
        "only {triggers} mutated domains kept a trigger"
    );
    assert!(
        planned > 100,
        "only {planned} mutated inputs reached a plan"
    );
}
