//! Phase II on a scene with four containers of one class (issue 26, part 3): a
//! gripper moves four objects from a source bin into four compartments, all of class
//! `bin`, as robosuite's PickPlace does. The action `inside(cereal, bin_6) ->
//! inside(cereal, bin_10)` has no precondition on `bin_10`, so the destination must
//! be bound by what the demonstration recorded of it (the perception's id, or its
//! box), and the skill must be told which bin (the observation's `targets`, the
//! filled instruction).
//!
//! The environment is a table behind `Environment` whose perception gives boxes,
//! ids and relations (`inside`, `holding`); the skills are a bank backend written
//! here (`bins`): the pick closes on the object its `targets` name, the place opens
//! over the bin its `targets` name. Without `targets` (an orchestrator that sends
//! none) the place knows the demonstrated compartments on its own, as robosuite's
//! scripted policy did. Each check compares the orchestrator's report with the
//! table's truth.

use grasp_bank::{Backend, BackendError, Bank, BoxFuture, Registry, Session, SkillSpec, Step};
use grasp_openpi::{Server, ServerConfig};
use grasp_orchestrator::{
    ActionOutcome, Atom, BBox, BindingWarning, Client, ClientConfig, Environment, Frame, NdArray,
    Object, ObjectKind, ObjectRecord, Observation, Orchestrator, RelScores, Relation, RunConfig,
    RunResult, SkillTarget, TaskAction, Value, Vocab,
};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

/// The objects, their demonstration ids, and the compartment each was put into.
const OBJECTS: [(&str, u64, usize); 4] = [
    ("cereal", 2, 0),
    ("milk", 3, 1),
    ("bread", 4, 2),
    ("can", 5, 3),
];
/// The demonstration's ids of the gripper, the source bin and the compartments.
const GRIPPER: u64 = 1;
const SOURCE: u64 = 6;
const COMPARTMENTS: [u64; 4] = [10, 11, 12, 13];

/// A bin's box: the source at the left, the compartments in a row to its right.
fn bin_box(slot: Option<usize>) -> [f64; 4] {
    match slot {
        None => [20.0, 200.0, 140.0, 300.0],
        Some(k) => {
            let x = 200.0 + 110.0 * k as f64;
            [x, 200.0, x + 100.0, 300.0]
        }
    }
}

/// Where an object lies in a bin: the bin's box shrunk, shifted by the object.
fn object_box(bin: [f64; 4], i: usize) -> [f64; 4] {
    let x = bin[0] + 8.0 + 22.0 * i as f64;
    [x, bin[1] + 30.0, x + 18.0, bin[1] + 70.0]
}

/// How the perception names the table's things.
#[derive(Clone, Copy, PartialEq)]
enum Ids {
    /// The demonstration's ids (a perception with stable ids: markers, a simulator).
    Same,
    /// Ids of its own, in another order than the demonstration's.
    Other,
}

/// The table: where each object is (`None`: held), which bin ids the perception
/// gives, and a fault (an object the gripper drops into another compartment).
#[derive(Clone)]
struct Table {
    vocab: Vocab,
    ids: Ids,
    /// Per object: `Some(None)` in the source bin, `Some(Some(k))` in compartment
    /// k, `None` held.
    at: Vec<Option<Option<usize>>>,
    held: Option<usize>,
    /// (object, compartment): placing that object drops it into that compartment.
    fault: Option<(usize, usize)>,
    frame: u64,
    /// Skill runs on an object already in its demonstrated compartment.
    calls_on_placed: Vec<String>,
    /// Every skill target heard: (skill, object name, node).
    targets: Vec<(String, String, u64)>,
}

impl Table {
    fn new(ids: Ids, fault: Option<(usize, usize)>) -> Table {
        let mut vocab = Vocab::default();
        for c in ["gripper", "bin", "cereal", "milk", "bread", "can"] {
            vocab.classes.intern(c);
        }
        for p in ["inside", "holding"] {
            vocab.predicates.intern(p);
        }
        Table {
            vocab,
            ids,
            at: vec![Some(None); OBJECTS.len()],
            held: None,
            fault,
            frame: 0,
            calls_on_placed: Vec::new(),
            targets: Vec::new(),
        }
    }

    /// The perception's id of a thing with demonstration id `id`: the same, or its
    /// own ids where the compartments come in reverse order.
    fn live_id(&self, id: u64) -> u64 {
        match self.ids {
            Ids::Same => id,
            Ids::Other => match COMPARTMENTS.iter().position(|&c| c == id) {
                Some(k) => 120 - k as u64,
                None => 100 + id,
            },
        }
    }

    fn bin_live_id(&self, slot: Option<usize>) -> u64 {
        self.live_id(slot.map_or(SOURCE, |k| COMPARTMENTS[k]))
    }

    /// Every object in its demonstrated compartment.
    fn success(&self) -> bool {
        OBJECTS
            .iter()
            .enumerate()
            .all(|(i, o)| self.at[i] == Some(Some(o.2)))
    }

    fn perceive(&mut self) -> Frame {
        let class = |v: &Vocab, c: &str| v.classes.get(c).unwrap();
        let mut objects = Vec::new();
        let mut relations = Vec::new();
        let object = |id, class, b: [f64; 4]| Object {
            id: Some(id),
            class,
            bbox: BBox::new(b[0], b[1], b[2], b[3]),
            score: 0.95,
        };
        let gripper_box = match self.held {
            Some(i) => {
                let b = bin_box(Some(i));
                [b[0], 100.0, b[0] + 40.0, 160.0]
            }
            None => [600.0, 20.0, 640.0, 80.0],
        };
        objects.push(object(
            self.live_id(GRIPPER),
            class(&self.vocab, "gripper"),
            gripper_box,
        ));
        for slot in std::iter::once(None).chain((0..4).map(Some)) {
            objects.push(object(
                self.bin_live_id(slot),
                class(&self.vocab, "bin"),
                bin_box(slot),
            ));
        }
        let bin_index = |slot: Option<usize>| 1 + slot.map_or(0, |k| k + 1);
        let rel = |s: usize, p: &str, o: usize, v: &Vocab| Relation {
            subject: s,
            object: o,
            scores: RelScores::Single {
                predicate: v.predicates.get(p).unwrap(),
                score: 0.9,
                layer: None,
            },
        };
        for (i, (c, id, _)) in OBJECTS.iter().enumerate() {
            let b = match self.at[i] {
                Some(slot) => object_box(bin_box(slot), i),
                None => [gripper_box[0], 160.0, gripper_box[0] + 18.0, 200.0],
            };
            objects.push(object(self.live_id(*id), class(&self.vocab, c), b));
            let me = objects.len() - 1;
            match self.at[i] {
                Some(slot) => relations.push(rel(me, "inside", bin_index(slot), &self.vocab)),
                None => relations.push(rel(0, "holding", me, &self.vocab)),
            }
        }
        let f = Frame {
            index: self.frame,
            t: self.frame as f64 / 30.0,
            objects,
            relations,
        };
        self.frame += 1;
        f
    }

    /// The object or bin slot a perception id names.
    fn object_of(&self, live: u64) -> Option<usize> {
        OBJECTS.iter().position(|o| self.live_id(o.1) == live)
    }

    fn slot_of(&self, live: u64) -> Option<Option<usize>> {
        std::iter::once(None)
            .chain((0..4).map(Some))
            .find(|&s| self.bin_live_id(s) == live)
    }

    /// One row: `[1, object]` closes the gripper on that object, `[2, bin]` opens
    /// it over that bin; anything else holds still.
    fn step(&mut self, row: &[f32]) -> Frame {
        let op = row.first().copied().unwrap_or(0.0);
        let arg = row.get(1).copied().unwrap_or(0.0) as u64;
        if op == 1.0 && self.held.is_none() {
            if let Some(i) = self.object_of(arg) {
                self.at[i] = None;
                self.held = Some(i);
            }
        } else if op == 2.0 {
            if let (Some(i), Some(slot)) = (self.held, self.slot_of(arg)) {
                let slot = match self.fault {
                    Some((o, k)) if o == i => Some(k),
                    _ => slot,
                };
                self.at[i] = Some(slot);
                self.held = None;
            }
        }
        self.perceive()
    }
}

impl Environment for Table {
    fn observe(&mut self) -> Observation {
        Observation {
            state: vec![self.held.map_or(-1.0, |i| i as f32)],
            images: Vec::new(),
            extra: Vec::new(),
        }
    }
    fn act(&mut self, rows: &[Vec<f32>]) -> Vec<Frame> {
        rows.iter().map(|r| self.step(r)).collect()
    }
    fn hold(&mut self, frames: usize) -> Vec<Frame> {
        (0..frames).map(|_| self.step(&[])).collect()
    }
    fn vocab(&self) -> &Vocab {
        &self.vocab
    }
    fn fps(&self) -> f64 {
        30.0
    }
    fn skill_target(&mut self, t: &SkillTarget) {
        self.targets.push((t.skill.clone(), t.name.clone(), t.node));
        if let Some(i) = self.object_of(t.node) {
            if self.at[i] == Some(Some(OBJECTS[i].2)) {
                self.calls_on_placed
                    .push(format!("{} on {} (already placed)", t.skill, OBJECTS[i].0));
            }
        }
    }
}

/// What the skills were told: (skill, prompt, the `targets` entry's ids by
/// parameter).
type Told = Arc<Mutex<Vec<(String, String, BTreeMap<String, u64>)>>>;

/// The skills' backend: a pick closes on the object `?o` names, a place opens over
/// the bin `?b` names (or, without `targets`, over the demonstrated compartment of
/// the held object, known to the policy as to robosuite's scripted one).
struct Bins {
    told: Told,
    /// The held object's class -> the perception id of its demonstrated compartment.
    oracle: BTreeMap<String, u64>,
}

struct BinsRun {
    skill: String,
    told: Told,
    oracle: BTreeMap<String, u64>,
}

fn id_of(v: &Value) -> Option<u64> {
    match v {
        Value::Int(i) => u64::try_from(*i).ok(),
        Value::UInt(u) => Some(*u),
        _ => None,
    }
}

fn text_of(v: Option<&Value>) -> String {
    match v {
        Some(Value::Str(s)) => s.clone(),
        _ => String::new(),
    }
}

impl Backend for Bins {
    fn start<'a>(
        &'a self,
        skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        Box::pin(async move {
            Ok(Box::new(BinsRun {
                skill: skill.name.clone(),
                told: self.told.clone(),
                oracle: self.oracle.clone(),
            }) as Box<dyn Session>)
        })
    }
    fn describe(&self) -> String {
        "bins (test)".into()
    }
}

impl Session for BinsRun {
    fn infer<'a>(&'a mut self, obs: &'a Value) -> BoxFuture<'a, Result<Step, BackendError>> {
        Box::pin(async move {
            let mut params = BTreeMap::new();
            if let Some(Value::Array(ts)) = obs.get("targets") {
                for t in ts {
                    if let (Some(Value::Str(p)), Some(id)) =
                        (t.get("param"), t.get("id").and_then(id_of))
                    {
                        params.insert(p.clone(), id);
                    }
                }
            }
            let prompt = text_of(obs.get("prompt"));
            self.told
                .lock()
                .unwrap()
                .push((self.skill.clone(), prompt, params.clone()));
            let moved = obs.get("target");
            let row = if self.skill == "pick" {
                let id = params
                    .get("?o")
                    .copied()
                    .or_else(|| moved.and_then(|t| t.get("id")).and_then(id_of));
                [1.0, id.unwrap_or(0) as f32]
            } else {
                let class = text_of(moved.and_then(|t| t.get("class")));
                let id = params
                    .get("?b")
                    .copied()
                    .or_else(|| self.oracle.get(&class).copied());
                [2.0, id.unwrap_or(0) as f32]
            };
            let actions = NdArray::from_slice(vec![1, 3], &[row[0], row[1], 0.0]).unwrap();
            Ok(Step {
                actions,
                done: Some("completed".into()),
                extra: Vec::new(),
            })
        })
    }
}

const SKILLS: &str = r#"
[defaults]
action_dim = 3
max_steps = 5

[[skill]]
name = "pick"
instruction = "Pick up the {?o}"
parameters = ["?h - agent", "?o - movable"]
preconditions = ["not holding(?h, ?o)"]
effects = ["holding(?h, ?o)"]
backend = { kind = "bins" }

[[skill]]
name = "place_inside"
instruction = "Place the {?o} inside the {?b}"
parameters = ["?h - agent", "?o - movable", "?b - bin"]
preconditions = ["holding(?h, ?o)"]
effects = ["inside(?o, ?b)", "not holding(?h, ?o)"]
backend = { kind = "bins" }
"#;

/// What the demonstration recorded of its objects.
#[derive(Clone, Copy, PartialEq)]
enum Recorded {
    /// The perception's ids (`id_given`) and the boxes.
    IdsAndBoxes,
    /// Boxes, with a tracker's ids.
    Boxes,
    /// Neither (a report of an older grasp).
    Nothing,
}

/// The four actions as `report.json` gives them: `inside(o, bin_6) -> inside(o,
/// bin_k)`, one compartment per object.
fn actions(recorded: Recorded) -> Vec<TaskAction> {
    let rec = |id: u64, class: &str, kind, b: Option<[f64; 4]>| ObjectRecord {
        bbox: b.filter(|_| recorded != Recorded::Nothing),
        id_given: recorded == Recorded::IdsAndBoxes,
        ..ObjectRecord::new(id, class, kind)
    };
    let gripper = (
        "gripper_1".to_owned(),
        rec(GRIPPER, "gripper", ObjectKind::Agent, None),
    );
    let source = (
        "bin_6".to_owned(),
        rec(SOURCE, "bin", ObjectKind::Static, Some(bin_box(None))),
    );
    OBJECTS
        .iter()
        .enumerate()
        .map(|(i, &(class, id, k))| {
            let o = format!("{class}_{id}");
            let dest = format!("bin_{}", COMPARTMENTS[k]);
            let inside = |b: &str| Atom::binary("inside", o.as_str(), b);
            TaskAction {
                trigger: Atom::binary("holding", "gripper_1", o.as_str()),
                pre: vec![inside("bin_6")],
                add: vec![inside(&dest)],
                del: vec![inside("bin_6")],
                objects: [
                    gripper.clone(),
                    source.clone(),
                    (
                        o.clone(),
                        rec(
                            id,
                            class,
                            ObjectKind::Movable,
                            Some(object_box(bin_box(None), i)),
                        ),
                    ),
                    (
                        dest.clone(),
                        rec(
                            COMPARTMENTS[k],
                            "bin",
                            ObjectKind::Static,
                            Some(bin_box(Some(k))),
                        ),
                    ),
                ]
                .into_iter()
                .collect(),
            }
        })
        .collect()
}

/// One episode's outcome.
struct Episode {
    run: RunResult,
    table: Table,
    told: Vec<(String, String, BTreeMap<String, u64>)>,
}

impl Episode {
    fn reported_success(&self) -> bool {
        self.run
            .actions
            .iter()
            .all(|a| a.outcome == ActionOutcome::Done)
    }

    fn describe(&self) -> String {
        let mut s = String::new();
        for a in &self.run.actions {
            let calls: Vec<String> = a
                .calls
                .iter()
                .map(|c| {
                    format!(
                        "{}{}",
                        c.skill,
                        if c.effects_seen { " ok" } else { " failed" }
                    )
                })
                .collect();
            s += &format!("{}: {} [{}]\n", a.action, a.outcome, calls.join(", "));
        }
        for t in &self.told {
            s += &format!("told {}: {:?} {:?}\n", t.0, t.1, t.2);
        }
        s += &format!("targets {:?}\n", self.table.targets);
        s
    }
}

/// Runs the four actions on a fresh table through a bank of the `bins` skills.
fn episode(ids: Ids, recorded: Recorded, fault: Option<(usize, usize)>) -> Episode {
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let told: Told = Arc::default();
        let table = Table::new(ids, fault);
        let oracle = OBJECTS
            .iter()
            .map(|&(c, _, k)| (c.to_owned(), table.live_id(COMPARTMENTS[k])))
            .collect();
        let backend: Arc<dyn Backend> = Arc::new(Bins {
            told: told.clone(),
            oracle,
        });
        let bank = Bank::builder()
            .registry(Registry::from_toml_str(SKILLS).unwrap())
            .factory("bins", move |_| Ok(backend.clone()))
            .build()
            .await
            .unwrap();
        let config = ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            ..ServerConfig::default()
        };
        let server = Server::bind(Arc::new(bank), config).await.unwrap().spawn();
        let url = format!("ws://{}", server.local_addr());
        let client = Client::connect(&url, ClientConfig::default())
            .await
            .unwrap();
        let mut config = RunConfig::default();
        config.perception.agent_classes = vec!["gripper".into()];
        let mut o = Orchestrator::new(table, client, config).await.unwrap();
        let run = o.run(&actions(recorded)).await;
        let table = o.env().clone();
        drop(server);
        let told = told.lock().unwrap().clone();
        Episode { run, table, told }
    })
}

/// Every prompt of a place names the compartment the demonstration put the object
/// in (by the perception's id of it), and its `targets` entry binds `?b` to it.
fn check_places_told(e: &Episode) {
    let places: Vec<_> = e.told.iter().filter(|t| t.0 == "place_inside").collect();
    assert!(!places.is_empty(), "{}", e.describe());
    for (_, prompt, params) in places {
        let (i, &(class, _, k)) = OBJECTS
            .iter()
            .enumerate()
            .find(|(_, o)| prompt.contains(&format!("the {} ", o.0)))
            .unwrap_or_else(|| panic!("{prompt:?} names no object\n{}", e.describe()));
        let bin = e.table.live_id(COMPARTMENTS[k]);
        assert_eq!(
            prompt,
            &format!("Place the {class} inside the bin {bin}"),
            "{}",
            e.describe()
        );
        assert_eq!(params.get("?b"), Some(&bin), "{}", e.describe());
        assert_eq!(params.get("?o"), Some(&e.table.live_id(OBJECTS[i].1)));
    }
}

#[test]
fn destinations_bound_by_the_perceptions_ids_report_the_true_success() {
    let e = episode(Ids::Same, Recorded::IdsAndBoxes, None);
    assert!(e.table.success(), "{}", e.describe());
    assert_eq!(e.reported_success(), e.table.success(), "{}", e.describe());
    assert!(
        e.table.calls_on_placed.is_empty(),
        "{:?}",
        e.table.calls_on_placed
    );
    assert_eq!(
        e.told.len(),
        8,
        "one pick and one place per object\n{}",
        e.describe()
    );
    check_places_told(&e);
    assert!(e.run.warnings.is_empty(), "{:?}", e.run.warnings);
}

#[test]
fn destinations_bound_by_their_demonstrated_boxes_report_the_true_success() {
    // the live ids are not the demonstration's (a tracker's): the boxes tell
    let e = episode(Ids::Other, Recorded::Boxes, None);
    assert!(e.table.success(), "{}", e.describe());
    assert_eq!(e.reported_success(), e.table.success(), "{}", e.describe());
    assert!(
        e.table.calls_on_placed.is_empty(),
        "{:?}",
        e.table.calls_on_placed
    );
    assert_eq!(e.told.len(), 8, "{}", e.describe());
    check_places_told(&e);
    // ids recorded as the perception's but the live ones are others: the boxes
    let e = episode(Ids::Other, Recorded::IdsAndBoxes, None);
    assert!(e.table.success(), "{}", e.describe());
    assert!(e.reported_success(), "{}", e.describe());
}

#[test]
fn an_object_put_into_the_wrong_compartment_is_reported_failed() {
    // the milk falls into the bread's compartment, every time
    let e = episode(Ids::Same, Recorded::IdsAndBoxes, Some((1, 2)));
    assert!(!e.table.success());
    assert_eq!(e.reported_success(), e.table.success(), "{}", e.describe());
    let milk = &e.run.actions[1];
    assert!(
        matches!(&milk.outcome, ActionOutcome::EffectsMissing { missing } if missing.iter().any(|m| m == "inside(milk_3, bin_11)")),
        "{}",
        e.describe()
    );
    for (i, a) in e.run.actions.iter().enumerate() {
        assert_eq!(a.outcome == ActionOutcome::Done, i != 1, "{}", e.describe());
    }
    // the retries pick the misplaced milk again, never an object already placed
    assert!(
        e.table.calls_on_placed.is_empty(),
        "{:?}",
        e.table.calls_on_placed
    );
}

#[test]
fn destinations_left_to_class_alone_are_named_in_a_warning_at_start() {
    let e = episode(Ids::Other, Recorded::Nothing, None);
    let names: Vec<&str> = e
        .run
        .warnings
        .iter()
        .map(|w| match w {
            BindingWarning::AmbiguousByClass {
                name,
                class,
                candidates,
            } => {
                assert_eq!(class, "bin");
                assert_eq!(candidates.len(), 5, "{w}");
                name.as_str()
            }
        })
        .collect();
    // the compartments, not the source bin (its precondition tells it)
    assert_eq!(
        names,
        ["bin_10", "bin_11", "bin_12", "bin_13"],
        "{:?}",
        e.run.warnings
    );
    let text = e.run.warnings[0].to_string();
    assert!(
        text.starts_with("bin_10 is bound by class alone: 5 live bin objects"),
        "{text}"
    );
}

/// The learned domain of the four moves: one schema, from one bin into another.
const DOMAIN: &str = "(define (domain bins)
  (:requirements :strips :typing)
  (:types agent movable static - object gripper - agent cereal milk bread can - movable
    bin - static)
  (:predicates (inside ?x - object ?y - object))
  (:action holding_movable_inside
    ; trigger: (holding ?a ?o)
    :parameters (?a - gripper ?o - movable ?from - bin ?to - bin)
    :precondition (inside ?o ?from)
    :effect (and (inside ?o ?to) (not (inside ?o ?from)))))";

#[test]
fn goal_mode_with_stable_ids_reaches_each_compartment_and_names_it() {
    use grasp_orchestrator::goal::{run_goal_instances, GoalAtom, GoalObject, GoalOutcome};
    let domain = grasp_plan::parse_domain(DOMAIN).unwrap();
    // the goal of the demonstration's problem, over its objects (the perception's ids)
    let obj = |class: &str, key: String| GoalObject {
        class: class.into(),
        key,
    };
    let goal: Vec<GoalAtom> = OBJECTS
        .iter()
        .map(|&(class, id, k)| GoalAtom {
            predicate: "inside".into(),
            subject: obj(class, format!("{class}_{id}")),
            object: obj("bin", format!("bin_{}", COMPARTMENTS[k])),
        })
        .collect();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (result, table, told) = rt.block_on(async {
        let told: Told = Arc::default();
        let backend: Arc<dyn Backend> = Arc::new(Bins {
            told: told.clone(),
            oracle: BTreeMap::new(),
        });
        let bank = Bank::builder()
            .registry(Registry::from_toml_str(SKILLS).unwrap())
            .factory("bins", move |_| Ok(backend.clone()))
            .build()
            .await
            .unwrap();
        let config = ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            ..ServerConfig::default()
        };
        let server = Server::bind(Arc::new(bank), config).await.unwrap().spawn();
        let url = format!("ws://{}", server.local_addr());
        let client = Client::connect(&url, ClientConfig::default())
            .await
            .unwrap();
        let mut config = RunConfig::default();
        config.perception.agent_classes = vec!["gripper".into()];
        let mut o = Orchestrator::new(Table::new(Ids::Same, None), client, config)
            .await
            .unwrap();
        assert!(o.perception_ids());
        let result = run_goal_instances(&mut o, &domain, &goal, 1).await;
        // the steps name live nodes, each bound to its node: nothing left to class
        assert!(o.warnings().is_empty(), "{:?}", o.warnings());
        let table = o.env().clone();
        drop(server);
        let told = told.lock().unwrap().clone();
        (result, table, told)
    });
    assert_eq!(result.outcome, GoalOutcome::Reached, "{result:?}");
    assert!(table.success());
    assert!(
        table.calls_on_placed.is_empty(),
        "{:?}",
        table.calls_on_placed
    );
    let e = Episode {
        run: RunResult {
            actions: result.steps,
            steps: 0,
            seconds: 0.0,
            warnings: Vec::new(),
        },
        table,
        told,
    };
    assert_eq!(e.told.len(), 8, "{}", e.describe());
    check_places_told(&e);
}
