//! The baseline of `grasp bench models`: n-sam's SAM learner (safe action model
//! learning, PyPI `n-sam`) given what grasp has to infer from pixels, the simulator's
//! true states and true action labels of the same demonstrations.
//!
//! The domain skeleton SAM starts from is the reference domain without preconditions
//! and effects ([`Skeleton`]): its types, predicates and action signatures, either as
//! the reference lifts them (one action per destination over `?o - movable`) or
//! specialised per object class (one action per class and destination, as grasp named
//! its schemas before it lifted to kinds). Each true pick-and-place is labelled with the
//! skeleton action whose add effects and trigger it instantiates ([`trajectory`]); the
//! states are the true topological relations: those of the first frame, then each
//! action's true delete and add effects applied in turn.
//!
//! [`learn`] writes the skeleton, one problem and one trajectory per demonstration (in
//! pddl_plus_parser's format) to a temporary folder, runs the committed driver
//! `python/sam_learn.py` with the given Python, and reads the domain SAM learned back
//! with grasp-plan's reader. A Python without n-sam is an error, never a skipped row.

use grasp_domain::{class_type, object_name, pred_name, Atom, Domain, Problem, TypedName};
use grasp_domain::{ObjectKind, OBJECT};
use grasp_sim::GroundTruth;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The driver, written next to the inputs for each run.
const DRIVER: &str = include_str!("../python/sam_learn.py");

/// How the action labels SAM is given are lifted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Labels {
    /// The reference's own actions (one per destination, `?o - movable`).
    Reference,
    /// One action per object class and destination (`?o - knife`).
    Class,
}

impl Labels {
    /// The name `--sam-labels` takes.
    pub fn name(self) -> &'static str {
        match self {
            Labels::Reference => "reference",
            Labels::Class => "class",
        }
    }
}

/// Why SAM could not be run.
#[derive(Debug, thiserror::Error)]
pub enum SamError {
    /// A true action matches no action of the skeleton.
    #[error("demonstration {demo}, action {index} ({description}): no action of the skeleton has its effects")]
    NoLabel {
        /// The demonstration, from 0.
        demo: usize,
        /// The action, from 0.
        index: usize,
        /// The true action, in words.
        description: String,
    },
    /// The inputs could not be written or the output read.
    #[error("SAM's work folder: {0}")]
    Io(#[from] std::io::Error),
    /// The Python could not be started.
    #[error("starting {}: {source} (run scripts/setup-python, or set GRASP_PYTHON)", python.display())]
    Spawn {
        /// The interpreter.
        python: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The driver failed (n-sam missing, or its learner failed).
    #[error("n-sam's SAM failed (status {status}): {stderr}")]
    Failed {
        /// The exit status.
        status: String,
        /// The last lines of its standard error.
        stderr: String,
    },
    /// The domain SAM wrote did not parse.
    #[error("the domain n-sam learned: {0}")]
    Parse(grasp_plan::ParseError),
}

/// The reference's actions, with [`Labels::Class`] every action over a kind (a type with
/// subtypes) repeated once per subtype, named `<head>_<class>_<rest>`; preconditions,
/// effects and triggers kept.
fn specialise(reference: &Domain, labels: Labels) -> Domain {
    let mut d = reference.clone();
    let subtypes = |ty: &str| -> Vec<String> {
        reference
            .types
            .iter()
            .filter(|t| t.ty == ty && t.name != ty)
            .map(|t| t.name.clone())
            .collect()
    };
    let mut actions = Vec::new();
    for a in &reference.actions {
        let kind_param = a
            .parameters
            .iter()
            .position(|p| !subtypes(&p.ty).is_empty());
        match (labels, kind_param) {
            (Labels::Class, Some(i)) => {
                for class in subtypes(&a.parameters[i].ty) {
                    let mut s = a.clone();
                    s.parameters[i].ty = class.clone();
                    s.name = match a.name.split_once('_') {
                        Some((head, rest)) => format!("{head}_{class}_{rest}"),
                        None => format!("{}_{class}", a.name),
                    };
                    actions.push(s);
                }
            }
            _ => actions.push(a.clone()),
        }
    }
    d.actions = actions;
    d
}

/// The PDDL type of a true object in `domain`: its class type when declared, else its
/// kind's.
fn type_of(domain: &Domain, class: &str, agent: bool, movable: bool) -> String {
    let t = class_type(class);
    if domain.types.iter().any(|d| d.name == t) {
        return t;
    }
    let kind = if agent {
        ObjectKind::Agent
    } else if movable {
        ObjectKind::Movable
    } else {
        ObjectKind::Static
    };
    if domain.types.iter().any(|d| d.name == kind.type_name()) {
        kind.type_name().to_owned()
    } else {
        OBJECT.to_owned()
    }
}

/// The label of one true action: the first skeleton action whose trigger (if it has one)
/// is `(trigger agent object)` and whose add effects are the true adds, with every
/// parameter bound to an object of a type it accepts. Returns `(name args...)`.
fn label(
    skeleton: &Domain,
    problem: &Problem,
    a: &grasp_sim::TrueAction,
    names: &dyn Fn(u64) -> Option<String>,
) -> Option<String> {
    let agent = names(a.agent)?;
    let object = names(a.object)?;
    let adds: BTreeSet<(String, Vec<String>)> = a
        .add
        .iter()
        .filter_map(|r| {
            Some((
                pred_name(&r.predicate),
                vec![object.clone(), names(r.other)?],
            ))
        })
        .collect();
    'schemas: for s in &skeleton.actions {
        let mut bind: Vec<Option<String>> = vec![None; s.parameters.len()];
        let set = |var: &str, obj: &str, bind: &mut Vec<Option<String>>| -> bool {
            let Some(i) = s.parameters.iter().position(|p| p.name == var) else {
                return false;
            };
            match &bind[i] {
                Some(o) => o == obj,
                None => {
                    bind[i] = Some(obj.to_owned());
                    true
                }
            }
        };
        if let Some(t) = &s.trigger {
            if pred_name(&a.trigger) != t.predicate || t.args.len() != 2 {
                continue;
            }
            if !set(&t.args[0], &agent, &mut bind) || !set(&t.args[1], &object, &mut bind) {
                continue;
            }
        }
        let add: Vec<&Atom> = s.add().collect();
        if add.len() != adds.len() {
            continue;
        }
        for atom in add {
            // the true add with this predicate
            let Some((_, args)) = adds.iter().find(|(p, _)| *p == atom.predicate) else {
                continue 'schemas;
            };
            if atom.args.len() != args.len() {
                continue 'schemas;
            }
            for (v, o) in atom.args.iter().zip(args) {
                if !set(v, o, &mut bind) {
                    continue 'schemas;
                }
            }
        }
        // parameters the effects leave free: the one object of an accepted type
        for (i, p) in s.parameters.iter().enumerate() {
            if bind[i].is_none() {
                let fits: Vec<&TypedName> = problem
                    .objects
                    .iter()
                    .filter(|o| skeleton.is_subtype(&o.ty, &p.ty))
                    .collect();
                match fits.as_slice() {
                    [one] => bind[i] = Some(one.name.clone()),
                    _ => continue 'schemas,
                }
            }
        }
        let args: Vec<String> = bind.into_iter().map(Option::unwrap_or_default).collect();
        let typed = s.parameters.iter().zip(&args).all(|(p, o)| {
            problem
                .object_type(o)
                .is_some_and(|t| skeleton.is_subtype(t, &p.ty))
        });
        if typed {
            return Some(format!("({} {})", s.name, args.join(" ")));
        }
    }
    None
}

/// A skeleton for SAM and the actions it was cut from.
#[derive(Debug, Clone)]
pub struct Skeleton {
    /// The domain SAM is given: types, predicates, action signatures, with empty
    /// preconditions and effects.
    pub domain: Domain,
    /// The same actions with the reference's preconditions, effects and triggers, used
    /// to label the true actions (never shown to SAM).
    pub full: Domain,
}

impl Skeleton {
    /// The skeleton of `reference` with `labels`.
    pub fn new(reference: &Domain, labels: Labels) -> Skeleton {
        let full = specialise(reference, labels);
        let mut domain = full.clone();
        for a in &mut domain.actions {
            a.precondition.clear();
            a.effect.clear();
            a.trigger = None;
        }
        Skeleton { domain, full }
    }
}

/// One demonstration for SAM: its problem (objects, initial state) and its trajectory
/// text (true states and action labels).
///
/// # Errors
///
/// [`SamError::NoLabel`] when a true action matches no action of the skeleton.
pub fn trajectory(
    skel: &Skeleton,
    truth: &GroundTruth,
    demo: usize,
) -> Result<(Problem, String), SamError> {
    let name_of = |id: u64| -> Option<String> {
        truth
            .objects
            .iter()
            .find(|o| o.id == id)
            .map(|o| object_name(Some(&o.class), id))
    };
    let objects: Vec<TypedName> = truth
        .objects
        .iter()
        .map(|o| {
            TypedName::new(
                object_name(Some(&o.class), o.id),
                type_of(&skel.domain, &o.class, o.agent, o.movable),
            )
        })
        .collect();
    let declared = |p: &str| skel.domain.predicates.iter().any(|d| d.name == p);
    let mut state: BTreeSet<Atom> = truth
        .relations_at(0, grasp_core::Layer::Topological)
        .into_iter()
        .filter_map(|r| {
            Some(Atom::binary(
                pred_name(&r.predicate),
                name_of(r.subject)?,
                name_of(r.object)?,
            ))
        })
        .filter(|a| declared(&a.predicate))
        .collect();
    let problem = Problem {
        name: format!("demo-{demo}"),
        domain: skel.domain.name.clone(),
        requirements: Vec::new(),
        objects,
        init: state.iter().cloned().collect(),
        goal: Vec::new(),
    };
    let write_state = |out: &mut String, tag: &str, s: &BTreeSet<Atom>| {
        let _ = write!(out, "({tag}");
        for a in s {
            let _ = write!(out, " {}", a.pddl());
        }
        out.push_str(")\n");
    };
    let mut text = String::from("(");
    write_state(&mut text, ":init", &state);
    for a in &truth.actions {
        let l = label(&skel.full, &problem, a, &name_of).ok_or_else(|| SamError::NoLabel {
            demo,
            index: a.index,
            description: a.description.clone(),
        })?;
        let object = name_of(a.object).unwrap_or_default();
        for r in &a.del {
            if let Some(o) = name_of(r.other) {
                state.remove(&Atom::binary(pred_name(&r.predicate), &object, o));
            }
        }
        for r in &a.add {
            if let Some(o) = name_of(r.other) {
                let atom = Atom::binary(pred_name(&r.predicate), &object, o);
                if declared(&atom.predicate) {
                    state.insert(atom);
                }
            }
        }
        let _ = writeln!(text, "(operator: {l})");
        write_state(&mut text, ":state", &state);
    }
    // the outer list closes on the last state's line
    text.pop();
    text.push_str(")\n");
    Ok((problem, text))
}

/// Runs SAM on the demonstrations whose truths are `truths` with `python` and returns the
/// domain it learned.
///
/// # Errors
///
/// [`SamError`] when a true action matches no action of the skeleton, the inputs cannot
/// be written, the Python cannot start, n-sam fails or the domain it wrote does not parse.
pub fn learn(skel: &Skeleton, truths: &[GroundTruth], python: &Path) -> Result<Domain, SamError> {
    let dir = tempfile::tempdir()?;
    let p = dir.path();
    std::fs::write(p.join("domain.pddl"), skel.domain.to_string())?;
    for (k, t) in truths.iter().enumerate() {
        let (problem, text) = trajectory(skel, t, k)?;
        std::fs::write(p.join(format!("problem_{k}.pddl")), problem.to_string())?;
        std::fs::write(p.join(format!("trajectory_{k}.trajectory")), text)?;
    }
    std::fs::write(p.join("sam_learn.py"), DRIVER)?;
    let out = Command::new(python)
        .arg(p.join("sam_learn.py"))
        .arg(p)
        .output()
        .map_err(|source| SamError::Spawn {
            python: python.to_path_buf(),
            source,
        })?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(5).collect();
        return Err(SamError::Failed {
            status: out.status.to_string(),
            stderr: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
        });
    }
    let text = std::fs::read_to_string(p.join("learned.pddl"))?;
    grasp_plan::parse_domain(&text).map_err(SamError::Parse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_eval::transitions;

    fn reference() -> Domain {
        grasp_plan::parse_domain(grasp_sim::dinner::REFERENCE).unwrap()
    }

    fn truth(seed: u64) -> GroundTruth {
        let mut s = grasp_sim::ScenarioConfig::from_name("dinner").unwrap();
        s.set_actions(4);
        s.generate(seed).unwrap().truth
    }

    /// The Python of the tests: $GRASP_PYTHON, else the workspace's .venv.
    fn python() -> PathBuf {
        std::env::var_os("GRASP_PYTHON").map_or_else(
            || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python"),
            PathBuf::from,
        )
    }

    #[test]
    fn skeletons_keep_signatures_only() {
        let r = reference();
        let k = Skeleton::new(&r, Labels::Reference);
        let names: Vec<&str> = k.domain.actions.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(
            names,
            ["holding_left_of", "holding_right_of", "holding_inside"]
        );
        assert!(k
            .domain
            .actions
            .iter()
            .all(|a| a.precondition.is_empty() && a.effect.is_empty() && a.trigger.is_none()));
        assert_eq!(k.full.actions, r.actions);
        let c = Skeleton::new(&r, Labels::Class);
        assert_eq!(c.domain.actions.len(), 9);
        let a = c.full.schema("holding_knife_inside").unwrap();
        assert_eq!(a.param_type("?o"), Some("knife"));
        assert_eq!(a.effect, r.schema("holding_inside").unwrap().effect);
    }

    #[test]
    fn trajectories_are_the_true_states_and_labels() {
        let t = truth(50_000);
        let k = Skeleton::new(&reference(), Labels::Class);
        let (problem, text) = trajectory(&k, &t, 0).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 1 + 2 * t.actions.len());
        assert!(lines[0].starts_with("((:init"));
        assert!(problem.objects.iter().any(|o| o.ty == "hand"));
        // Replay the truth by hand: every object starts below the plate, each action
        // moves its object from its `pre` place to its `add` place.
        let name = |id: u64| {
            let o = t.object(id).unwrap();
            object_name(Some(&o.class), id)
        };
        let plate = t.objects.iter().find(|o| o.class == "plate").unwrap().id;
        let hand = t.objects.iter().find(|o| o.class == "hand").unwrap().id;
        let mut place: std::collections::BTreeMap<u64, String> = t
            .objects
            .iter()
            .filter(|o| o.movable)
            .map(|o| (o.id, "below".to_owned()))
            .collect();
        for (i, a) in t.actions.iter().enumerate() {
            assert_eq!(a.pre[0].predicate, place[&a.object]);
            let to = &a.add[0].predicate;
            let op = format!(
                "(operator: (holding_{}_{to} {} {} {}))",
                a.object_class,
                name(hand),
                name(a.object),
                name(plate)
            );
            assert_eq!(lines[1 + 2 * i], op);
            place.insert(a.object, to.clone());
            let state: Vec<String> = place
                .iter()
                .map(|(o, p)| format!("({p} {} {})", name(*o), name(plate)))
                .collect();
            let mut got: Vec<&str> = lines[2 + 2 * i]
                .trim_start_matches("(:state ")
                .trim_end_matches(')')
                .trim_end_matches(')')
                .split(") (")
                .collect();
            got.sort();
            let got: Vec<String> = got
                .iter()
                .map(|s| format!("({})", s.trim_matches(|c| c == '(' || c == ')')))
                .collect();
            let mut want = state.clone();
            want.sort();
            assert_eq!(got, want, "after action {i}");
        }
        // The reference's own labels name the destination only.
        let k = Skeleton::new(&reference(), Labels::Reference);
        let (_, text) = trajectory(&k, &t, 0).unwrap();
        for (line, a) in text.lines().skip(1).step_by(2).zip(&t.actions) {
            let want = format!("(operator: (holding_{} ", a.add[0].predicate);
            assert!(line.starts_with(&want), "{line}");
        }
    }

    #[test]
    fn sam_learns_from_the_true_trajectories() {
        if !grasp_test_support::tools_wanted("n-sam in .venv (GRASP_PYTHON)") {
            return;
        }
        // Needs n-sam in the Python (scripts/setup-python): fails, not skips, without it.
        let t = truth(50_000);
        let k = Skeleton::new(&reference(), Labels::Class);
        let d = learn(&k, std::slice::from_ref(&t), &python()).unwrap_or_else(|e| panic!("{e}"));
        // SAM is safe: every action it saw has the true from-place as a positive
        // precondition and the true add and delete; one demonstration of 4 moves gives
        // at most 4 transitions, all true.
        let s = transitions::score(&d, &grasp_sim::dinner::table_dynamics()).unwrap();
        assert_eq!(s.fp, 0, "{:?}", s.wrong);
        let distinct: BTreeSet<(String, String, String)> = t
            .actions
            .iter()
            .map(|a| {
                (
                    a.object_class.clone(),
                    a.pre[0].predicate.clone(),
                    a.add[0].predicate.clone(),
                )
            })
            .collect();
        // an action label seen twice from two places allows neither (its precondition
        // keeps only what both had), so at most the distinct moves
        assert!(
            s.tp >= 1 && s.tp <= distinct.len(),
            "{} of {distinct:?}",
            s.tp
        );
        for a in &s.allowed {
            assert!(distinct.contains(&(a.class.clone(), a.from.clone(), a.to.clone())));
        }
        // A Python without n-sam is an error.
        let e = learn(&k, &[t], Path::new("/nonexistent/python")).unwrap_err();
        assert!(e.to_string().contains("setup-python"), "{e}");
    }
}
