//! The dinner-table scenario (paper IV-C), the built-in default.
//!
//! A 640x480 camera looks down on a table. A static plate sits in the middle; fork,
//! knife and spoon lie in a loading area below it (larger y in image coordinates, so
//! the QSR source calls them `below` the plate). A hand picks one object at a time and
//! places it `left_of`, `right_of` or `inside` the plate: 1 to 6 pick-and-places, in
//! any order, an object possibly moved more than once, each target differing from the
//! object's current place.
//!
//! The layout keeps the QSR truth unambiguous and lets the learner see clean episodes:
//!
//! * places are slots (three left, three right, three inside the plate, one per
//!   object in the loading area), so that placed objects never overlap;
//! * the hand rests at the right edge, in a free horizontal "lane" between the plate
//!   row and the loading row, and travels in that lane, entering the rows only in the
//!   column of the slot it goes to: an empty hand never overlaps an object it is not
//!   about to grasp, so the noiseless `holding` episodes are exactly the actions;
//! * every movement follows a minimum-jerk profile on a path with rounded corners
//!   (see [`crate::traj`]); the hand stays still for `grasp_s` after reaching the
//!   object and `release_s` after placing it, the carry lasts at least `carry_min_s` (1.2 s by default), and the hand
//!   rests between actions. Algorithm 1 reads P zeta = 10 frames before a holding
//!   episode starts and E zeta frames after it ends, and state refinement needs
//!   theta = 3 frames to accept a change: with these timings the object is static in
//!   both windows, and a relation change persists for seconds.

use crate::noise::{Detector, NoiseConfig};
use crate::rng::SimRng;
use crate::scene::{
    centered, check_timing, det_boxes, frame_truth, free_slot, index_of, others_at, random_moves,
    true_action, true_object, Finish, Script, Span,
};
use crate::traj::{move_frames, Path, Pt};
use crate::{check_count, check_fps, Demo, SimError};
use grasp_core::{BBox, ClassId, Frame, Layer, NodeId, Object, RelScores, Vocab};
use grasp_domain::pred_name;
use grasp_eval::transitions::TableDynamics;
use grasp_eval::truth::{ObjectRelation, TrueRelation};
use grasp_graph::qsr::{self, QsrConfig, QsrSource};
use serde::{Deserialize, Serialize};

/// The movable objects of the default table, in loading-area order (left to right);
/// also the classes a table can have ([`DinnerConfig::objects`] repeats them).
pub const OBJECTS: [&str; 3] = ["fork", "knife", "spoon"];
/// Most movable objects on one table (the loading area holds four side by side).
pub const MAX_OBJECTS: usize = 4;
/// The agent: it holds the objects it moves.
pub const HAND: &str = "hand";
/// The static reference of every topological relation.
pub const PLATE: &str = "plate";
/// Image size in pixels.
pub const IMAGE: (f64, f64) = (640.0, 480.0);

/// The true model of the table, as PDDL: pick any of fork, knife and spoon from anywhere
/// and place it left of, right of or inside the plate (the reference of `grasp eval
/// --reference` and `grasp bench models`, `data/dinner_reference.pddl`).
pub const REFERENCE: &str = include_str!("../data/dinner_reference.pddl");

/// The true pick-and-place dynamics of the table, for the transition score
/// ([`grasp_eval::transitions`]): fork, knife and spoon, from below (the loading area),
/// left of, right of or inside the plate to left of, right of or inside it.
pub fn table_dynamics() -> TableDynamics {
    let name = |p: Place| pred_name(p.predicate());
    TableDynamics {
        movables: OBJECTS.iter().map(|s| s.to_string()).collect(),
        agent: HAND.to_owned(),
        support: PLATE.to_owned(),
        places: [Place::Loading, Place::Left, Place::Right, Place::Inside]
            .into_iter()
            .map(name)
            .collect(),
        targets: Place::TARGETS.into_iter().map(name).collect(),
    }
}

/// Where each object ended ([`crate::World::places`]), for people: `fork in the
/// loading area, knife left of the plate, spoon in the hand` (`None`: held).
pub fn describe_places(places: &[(String, Option<Place>)]) -> String {
    places
        .iter()
        .map(|(o, p)| format!("{o} {}", p.map_or("in the hand", Place::describe)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// True ids: hand 1, plate 2, the movable objects 3, 4, ... in loading-area order
/// (fork 3, knife 4, spoon 5 on the default table).
pub(crate) const HAND_ID: NodeId = 1;
pub(crate) const PLATE_ID: NodeId = 2;
pub(crate) const FIRST_OBJ_ID: NodeId = 3;

pub(crate) const PLATE_CENTER: Pt = (320.0, 190.0);
pub(crate) const PLATE_SIZE: (f64, f64) = (160.0, 160.0);
/// Centre y of the objects left of, right of and inside the plate.
pub(crate) const ROW_Y: f64 = 190.0;
/// Centre y of the loading area.
pub(crate) const LOADING_Y: f64 = 370.0;
/// The free lane between the two rows (the hand's box spans 252..308; objects of the
/// plate row end at 242, those of the loading row start at 318).
pub(crate) const LANE_Y: f64 = 280.0;
pub(crate) const REST: Pt = (606.0, LANE_Y);
/// Corners of the hand's paths are rounded with this radius; 30 px keeps the hand
/// out of the neighbouring slots while it turns from the lane into a column.
const CORNER_RADIUS: f64 = 30.0;
pub(crate) const HAND_SIZE: (f64, f64) = (56.0, 56.0);
/// Fork, knife, spoon.
pub(crate) const SIZES: [(f64, f64); 3] = [(26.0, 92.0), (24.0, 104.0), (30.0, 90.0)];
/// Distance between two loading slots: the hand (56 px) entering one column stays
/// clear of the neighbouring objects (at most 30 px wide).
pub(crate) const LOADING_STEP: f64 = 60.0;
/// Slot centres, nearest to the plate first. The hand (56 px) entering one column
/// never overlaps an object in the next one.
pub(crate) const LEFT_X: [f64; 3] = [200.0, 155.0, 110.0];
pub(crate) const RIGHT_X: [f64; 3] = [440.0, 485.0, 530.0];
pub(crate) const INSIDE_X: [f64; 3] = [320.0, 276.0, 364.0];

/// Where an object is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Place {
    /// The loading area below the plate (start only; not a place target).
    Loading,
    /// Left of the plate.
    #[serde(alias = "left_of")]
    Left,
    /// Right of the plate.
    #[serde(alias = "right_of")]
    Right,
    /// Inside the plate.
    #[serde(alias = "in")]
    Inside,
}

impl Place {
    /// The places a task can target.
    pub const TARGETS: [Place; 3] = [Place::Left, Place::Right, Place::Inside];

    /// The QSR predicate of an object at this place, w.r.t. the plate.
    pub fn predicate(self) -> &'static str {
        match self {
            Place::Loading => qsr::BELOW,
            Place::Left => qsr::LEFT_OF,
            Place::Right => qsr::RIGHT_OF,
            Place::Inside => qsr::INSIDE,
        }
    }

    /// The name used in task lists and error messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Place::Loading => "loading",
            Place::Left => "left",
            Place::Right => "right",
            Place::Inside => "inside",
        }
    }

    /// Where an object at this place is, for people: `in the loading area`, `left of
    /// the plate`, `right of the plate`, `inside the plate`.
    pub fn describe(self) -> &'static str {
        match self {
            Place::Loading => "in the loading area",
            Place::Left => "left of the plate",
            Place::Right => "right of the plate",
            Place::Inside => "inside the plate",
        }
    }

    /// Parses `left`/`left_of`, `right`/`right_of`, `inside`/`in`, `loading`/`below`.
    pub fn parse(s: &str) -> Option<Place> {
        match s
            .trim()
            .to_ascii_lowercase()
            .replace([' ', '-'], "_")
            .as_str()
        {
            "left" | "left_of" => Some(Place::Left),
            "right" | "right_of" => Some(Place::Right),
            "inside" | "in" => Some(Place::Inside),
            "loading" | "below" => Some(Place::Loading),
            _ => None,
        }
    }

    /// Slot `k` of this place; in the loading area, the slot of object `obj` of `n`.
    pub(crate) fn slot(self, k: usize, obj: usize, n: usize) -> Pt {
        match self {
            Place::Loading => (loading_x(obj, n), LOADING_Y),
            Place::Left => (LEFT_X[k], ROW_Y),
            Place::Right => (RIGHT_X[k], ROW_Y),
            Place::Inside => (INSIDE_X[k], ROW_Y),
        }
    }
}

/// The loading slot's centre x of object `obj` of `n`, the row centred under the
/// plate (260, 320, 380 for three objects).
pub(crate) fn loading_x(obj: usize, n: usize) -> f64 {
    PLATE_CENTER.0 + LOADING_STEP * (obj as f64 - (n as f64 - 1.0) / 2.0)
}

/// The size of a movable object of `class` (one of [`OBJECTS`]).
pub(crate) fn size_of(class: &str) -> (f64, f64) {
    OBJECTS
        .iter()
        .position(|o| *o == class)
        .map_or(SIZES[1], |i| SIZES[i])
}

/// The name of object `o` of `objects` in task lists: its class when the class is
/// there once, else `<class>#<k>` with `k` its rank among that class, from 1, left to
/// right (`knife#2`).
pub fn instance_name(objects: &[String], o: usize) -> String {
    let class = &objects[o];
    if objects.iter().filter(|c| *c == class).count() < 2 {
        return class.clone();
    }
    let k = objects[..o].iter().filter(|c| *c == class).count() + 1;
    format!("{class}#{k}")
}

/// The object a task names among `objects`: `knife` (the first knife) or `knife#2`
/// (the second, left to right), any case.
fn find_object(objects: &[String], name: &str) -> Option<usize> {
    let n = name.trim().to_ascii_lowercase();
    let (class, k) = match n.split_once('#') {
        Some((c, k)) => (c.trim().to_owned(), k.trim().parse::<usize>().ok()?),
        None => (n.clone(), 1),
    };
    objects
        .iter()
        .enumerate()
        .filter(|(_, c)| **c == class)
        .nth(k.checked_sub(1)?)
        .map(|(i, _)| i)
}

/// One pick-and-place: move `object` (fork, knife or spoon) to `target`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DinnerTask {
    /// `fork`, `knife` or `spoon` (any case); on a table with two knives, `knife#2`
    /// is the second from the left (`knife` alone the first).
    pub object: String,
    /// Where it goes (not the loading area).
    pub target: Place,
}

/// Timing of the hand, in seconds and pixels per second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DinnerTiming {
    /// Still scene before the first movement (the tracker and refinement settle).
    pub start_idle_s: f64,
    /// Minimum duration of the empty hand's movement to the object.
    pub approach_min_s: f64,
    /// Minimum duration of the empty hand's movement back to rest.
    pub retreat_min_s: f64,
    /// Minimum duration of the carry.
    pub carry_min_s: f64,
    /// Still time after reaching the object, before lifting it.
    pub grasp_s: f64,
    /// Still time after placing the object, before leaving it.
    pub release_s: f64,
    /// Rest between two pick-and-places.
    pub rest_s: f64,
    /// Still scene after the last movement.
    pub end_idle_s: f64,
    /// Average speed of the empty hand and of the carrying hand. With the plate
    /// 160 px wide (about 26 cm), the default carry of 120 px/s is about 20 cm/s, a
    /// careful demonstration; at the minimum-jerk peak (1.875 x the average) the
    /// 24 px wide knife then moves 7.5 px a frame, under a third of its width, which
    /// a constant-velocity tracker can follow through a missed detection.
    pub hand_speed: f64,
    /// Average speed of the carrying hand.
    pub carry_speed: f64,
    /// Each duration and speed is scaled by a random factor in
    /// `[1 - variability, 1 + variability]` (a human is not a metronome).
    pub variability: f64,
}

impl Default for DinnerTiming {
    fn default() -> Self {
        Self {
            start_idle_s: 1.0,
            approach_min_s: 0.8,
            retreat_min_s: 0.8,
            carry_min_s: 1.2,
            grasp_s: 0.5,
            release_s: 0.5,
            rest_s: 0.7,
            end_idle_s: 1.5,
            hand_speed: 300.0,
            carry_speed: 120.0,
            variability: 0.15,
        }
    }
}

impl DinnerTiming {
    fn validate(&self) -> Result<(), SimError> {
        check_timing(
            &[
                ("start_idle_s", self.start_idle_s),
                ("approach_min_s", self.approach_min_s),
                ("retreat_min_s", self.retreat_min_s),
                ("carry_min_s", self.carry_min_s),
                ("grasp_s", self.grasp_s),
                ("release_s", self.release_s),
                ("rest_s", self.rest_s),
                ("end_idle_s", self.end_idle_s),
            ],
            &[
                ("hand_speed", self.hand_speed),
                ("carry_speed", self.carry_speed),
            ],
            self.variability,
        )
    }
}

/// Configuration of the dinner-table scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DinnerConfig {
    /// Number of random pick-and-places (1 to 6), when `tasks` is not given.
    pub actions: usize,
    /// An explicit task list, played in order (overrides `actions`).
    pub tasks: Option<Vec<DinnerTask>>,
    /// Frames per second, in (0, 1000].
    pub fps: f64,
    /// How the hand moves.
    pub timing: DinnerTiming,
    /// The simulated detector.
    pub noise: NoiseConfig,
    /// The QSR parameters of the ground truth (holding IoU, inside margin, direction
    /// rule). The reference is always the plate and the agent the hand. Use the same
    /// parameters in the learner for the truth to be its noiseless counterpart.
    pub qsr: QsrConfig,
    /// The movable objects in loading-area order, left to right: 1 to
    /// [`MAX_OBJECTS`] of fork, knife and spoon, a class possibly more than once
    /// (`["fork", "knife", "knife", "spoon"]`: several objects of one class).
    /// Absent: fork, knife, spoon.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub objects: Option<Vec<String>>,
}

impl Default for DinnerConfig {
    fn default() -> Self {
        Self {
            actions: 3,
            tasks: None,
            fps: 30.0,
            timing: DinnerTiming::default(),
            noise: NoiseConfig::default(),
            qsr: QsrConfig::default(),
            objects: None,
        }
    }
}

impl DinnerConfig {
    /// The movable objects of the table (checked): [`DinnerConfig::objects`] or
    /// fork, knife, spoon.
    ///
    /// # Errors
    ///
    /// [`SimError::Config`] when the list is empty, too long or names an object
    /// the table does not have (see [`check_objects`]).
    pub fn object_list(&self) -> Result<Vec<String>, SimError> {
        let Some(list) = &self.objects else {
            return Ok(OBJECTS.iter().map(|o| o.to_string()).collect());
        };
        check_objects(list)
    }
}

/// A table's movable objects, lower-cased: 1 to [`MAX_OBJECTS`], each one of
/// [`OBJECTS`].
///
/// # Errors
///
/// [`SimError::Config`] naming the list when it is empty, longer than
/// [`MAX_OBJECTS`] or names another object.
pub fn check_objects(list: &[String]) -> Result<Vec<String>, SimError> {
    if list.is_empty() || list.len() > MAX_OBJECTS {
        return Err(SimError::Config(format!(
            "objects: {} objects, expected 1 to {MAX_OBJECTS}",
            list.len()
        )));
    }
    list.iter()
        .enumerate()
        .map(|(i, o)| {
            index_of(&OBJECTS, o)
                .map(|k| OBJECTS[k].to_owned())
                .ok_or_else(|| {
                    SimError::Config(format!(
                        "objects[{i}]: unknown object {o:?} (expected one of {})",
                        OBJECTS.join(", ")
                    ))
                })
        })
        .collect()
}

/// The task list of a demonstration: `cfg.tasks` checked, or `cfg.actions` random
/// tasks (uniform object, uniform target among those differing from its place).
///
/// # Errors
///
/// [`SimError::ActionCount`] for a number of tasks out of range,
/// [`SimError::UnknownObject`] / [`SimError::UnknownTarget`] for a task naming what the
/// table does not have, [`SimError::NoMove`] for a task that leaves its object in place,
/// [`SimError::Config`] for a bad object list.
pub fn plan(cfg: &DinnerConfig, seed: u64) -> Result<Vec<DinnerTask>, SimError> {
    let objects = cfg.object_list()?;
    let mut place = vec![Place::Loading; objects.len()];
    if let Some(tasks) = &cfg.tasks {
        check_count(tasks.len())?;
        let mut chosen = Vec::with_capacity(tasks.len());
        for (index, t) in tasks.iter().enumerate() {
            let o = find_object(&objects, &t.object).ok_or_else(|| SimError::UnknownObject {
                index,
                object: t.object.clone(),
                expected: (0..objects.len())
                    .map(|o| instance_name(&objects, o))
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
            if t.target == Place::Loading {
                return Err(SimError::UnknownTarget {
                    index,
                    target: "loading".into(),
                    expected: "left, right, inside".into(),
                });
            }
            if place[o] == t.target {
                return Err(SimError::NoMove {
                    index,
                    object: instance_name(&objects, o),
                    place: t.target.as_str().into(),
                });
            }
            if others_at(&place, o, t.target) >= 3 {
                return Err(SimError::Config(format!(
                    "task {index}: {} already holds three objects, the most a place has room for",
                    t.target.as_str()
                )));
            }
            place[o] = t.target;
            chosen.push(o);
        }
        return Ok(tasks
            .iter()
            .zip(chosen)
            .map(|(t, o)| DinnerTask {
                object: instance_name(&objects, o),
                target: t.target,
            })
            .collect());
    }
    check_count(cfg.actions)?;
    let mut rng = SimRng::stream(seed, "dinner/tasks");
    let moves = random_moves(
        &mut rng,
        cfg.actions,
        &mut place,
        &Place::TARGETS,
        Place::Left,
        3,
    );
    Ok(moves
        .into_iter()
        .map(|(o, target)| DinnerTask {
            object: instance_name(&objects, o),
            target,
        })
        .collect())
}

/// The scene at one frame.
#[derive(Debug, Clone, Copy)]
struct Snap {
    hand: Pt,
    /// The first `n` are the table's objects.
    objs: [Pt; MAX_OBJECTS],
    held: Option<usize>,
}

impl Script<Snap> {
    /// Moves the hand along `pts`; a held object keeps its offset from the hand.
    fn move_hand(&mut self, pts: &[Pt], speed: f64, min_s: f64, carry: Option<(usize, Pt)>) {
        let path = Path::rounded(pts, CORNER_RADIUS);
        let (speed, min_s) = (self.vary(speed), self.vary(min_s));
        let n = move_frames(path.len(), speed, min_s, self.fps);
        for i in 1..=n {
            let p = path.at_time(i as f64 / n as f64);
            self.cur.hand = p;
            if let Some((o, off)) = carry {
                self.cur.objs[o] = (p.0 - off.0, p.1 - off.1);
            }
            self.snaps.push(self.cur);
        }
    }
}

/// Generates one demonstration.
///
/// # Errors
///
/// Those of [`plan`], and [`SimError::Config`] for a parameter of `cfg` out of range.
pub fn generate(cfg: &DinnerConfig, seed: u64) -> Result<Demo, SimError> {
    check_fps(cfg.fps)?;
    cfg.timing.validate()?;
    let tasks = plan(cfg, seed)?;
    let objects = cfg.object_list()?;
    let n_obj = objects.len();
    let qcfg = QsrConfig {
        reference_class: Some(PLATE.into()),
        agent_classes: vec![HAND.into()],
        ..cfg.qsr.clone()
    };
    qcfg.validate()
        .map_err(|e| SimError::Config(e.to_string()))?;

    let mut vocab = Vocab::default();
    let hand_c = vocab.classes.intern(HAND);
    let plate_c = vocab.classes.intern(PLATE);
    let obj_c: Vec<ClassId> = objects.iter().map(|o| vocab.classes.intern(o)).collect();
    let qsr = QsrSource::new(qcfg, &mut vocab);
    cfg.noise.validate(&vocab)?;

    // The motion script.
    let t = &cfg.timing;
    let mut sc = Script::new(
        cfg.fps,
        t.variability,
        SimRng::stream(seed, "dinner/motion"),
        Snap {
            hand: REST,
            objs: std::array::from_fn(|o| Place::Loading.slot(0, o, n_obj)),
            held: None,
        },
    );
    let mut place = vec![Place::Loading; n_obj];
    let mut slot = vec![0usize; n_obj];
    let mut spans = Vec::with_capacity(tasks.len());
    sc.hold(t.start_idle_s);
    for (k, task) in tasks.iter().enumerate() {
        let o = find_object(&objects, &task.object).unwrap_or(0);
        let from = place[o];
        let s = free_slot(o, &task.target, &place, &slot);
        let src = sc.cur.objs[o];
        let dst0 = task.target.slot(s, o, n_obj);
        // A human does not hit the slot centre exactly.
        let dst = (
            dst0.0 + sc.rng.uniform(-2.0, 2.0),
            dst0.1 + sc.rng.uniform(-3.0, 3.0),
        );
        // The hand takes the object a little off its centre, along its long axis.
        let off = (0.0, sc.rng.uniform(-8.0, 8.0));
        let grip = (src.0 + off.0, src.1 + off.1);
        let drop = (dst.0 + off.0, dst.1 + off.1);

        let h = sc.cur.hand;
        sc.move_hand(
            &[h, (grip.0, LANE_Y), grip],
            t.hand_speed,
            t.approach_min_s,
            None,
        );
        let grasp = sc.frame();
        sc.cur.held = Some(o);
        sc.hold(t.grasp_s);
        sc.move_hand(
            &[grip, (grip.0, LANE_Y), (drop.0, LANE_Y), drop],
            t.carry_speed,
            t.carry_min_s,
            Some((o, off)),
        );
        sc.hold(t.release_s);
        let release = sc.frame() - 1;
        sc.cur.held = None;
        place[o] = task.target;
        slot[o] = s;
        sc.move_hand(
            &[drop, (drop.0, LANE_Y), REST],
            t.hand_speed,
            t.retreat_min_s,
            None,
        );
        sc.pause_after(k, tasks.len(), t.rest_s, t.end_idle_s);
        spans.push(Span {
            object: o,
            from,
            to: task.target,
            grasp,
            release,
        });
    }

    // Noiseless truth (QSR on exact boxes) and noisy detections, frame by frame.
    let obj_ids: Vec<NodeId> = (0..n_obj as NodeId).map(|o| FIRST_OBJ_ID + o).collect();
    let ids: Vec<NodeId> = [HAND_ID, PLATE_ID]
        .into_iter()
        .chain(obj_ids.iter().copied())
        .collect();
    let classes: Vec<ClassId> = [hand_c, plate_c]
        .into_iter()
        .chain(obj_c.iter().copied())
        .collect();
    let obj_size: Vec<(f64, f64)> = objects.iter().map(|c| size_of(c)).collect();
    // False detections take the size of a class: one entry per class of the table.
    let mut sizes = vec![(hand_c, HAND_SIZE), (plate_c, PLATE_SIZE)];
    for (&c, &sz) in obj_c.iter().zip(&obj_size) {
        if !sizes.iter().any(|(k, _)| *k == c) {
            sizes.push((c, sz));
        }
    }
    let mut det = Detector::new(
        &cfg.noise,
        &vocab,
        sizes,
        IMAGE,
        SimRng::stream(seed, "dinner/noise"),
    );
    let mut frames = Vec::with_capacity(sc.snaps.len());
    let mut truth_frames = Vec::with_capacity(sc.snaps.len());
    let mut exact = Frame {
        index: 0,
        t: 0.0,
        objects: Vec::with_capacity(2 + n_obj),
        relations: Vec::new(),
    };
    for (f, snap) in sc.snaps.iter().enumerate() {
        let t = crate::frame_time(f, cfg.fps);
        let mut boxes: Vec<BBox> = Vec::with_capacity(2 + n_obj);
        boxes.push(centered(snap.hand, HAND_SIZE));
        boxes.push(centered(PLATE_CENTER, PLATE_SIZE));
        for (&c, &sz) in snap.objs.iter().zip(&obj_size) {
            boxes.push(centered(c, sz));
        }
        exact.index = f as u64;
        exact.t = t;
        exact.objects.clear();
        for i in 0..ids.len() {
            exact.objects.push(Object {
                id: Some(ids[i]),
                class: classes[i],
                bbox: boxes[i],
                score: 1.0,
            });
        }
        qsr.annotate(&mut exact);
        let relations: Vec<TrueRelation> = exact
            .relations
            .iter()
            .filter_map(|r| match r.scores {
                RelScores::Single {
                    predicate, layer, ..
                } => Some(TrueRelation {
                    subject: ids[r.subject],
                    predicate: vocab.predicate_name(predicate).to_owned(),
                    object: ids[r.object],
                    layer: layer.unwrap_or(Layer::Topological),
                }),
                RelScores::Dist(_) => None,
            })
            .collect();
        truth_frames.push(frame_truth(f, &ids, &boxes, relations));

        let held = |i: usize| i >= 2 && snap.held == Some(i - 2);
        let (objects, _) = det.detect(&det_boxes(&classes, &boxes, held));
        frames.push(Frame {
            index: f as u64,
            t,
            objects,
            relations: Vec::new(),
        });
    }

    let plate_rel = |p: Place| ObjectRelation {
        predicate: p.predicate().to_owned(),
        other: PLATE_ID,
        other_class: PLATE.to_owned(),
    };
    let actions = spans
        .iter()
        .enumerate()
        .map(|(index, sp)| {
            let o = sp.object;
            true_action(
                index,
                (HAND_ID, HAND),
                (obj_ids[o], objects[o].as_str()),
                qsr::HOLDING,
                [sp.grasp, sp.release],
                ((sp.grasp + sp.release) / 2) as usize,
                &truth_frames,
                plate_rel(sp.from),
                plate_rel(sp.to),
            )
        })
        .collect();

    let mut true_objects = vec![
        true_object(HAND_ID, HAND, true, false),
        true_object(PLATE_ID, PLATE, false, false),
    ];
    for o in 0..n_obj {
        true_objects.push(true_object(obj_ids[o], &objects[o], false, true));
    }

    let finish = Finish {
        scenario: "dinner",
        seed,
        fps: cfg.fps,
        image: IMAGE,
        predicates: Vec::new(),
        agent_class: HAND,
        objects: true_objects,
        actions,
        noise: det.stats.clone(),
    };
    Ok(finish.demo(vocab, frames, truth_frames))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_checks_explicit_tasks() {
        let task = |o: &str, p| DinnerTask {
            object: o.into(),
            target: p,
        };
        let mut cfg = DinnerConfig {
            tasks: Some(vec![task("Fork", Place::Left), task("fork", Place::Inside)]),
            ..DinnerConfig::default()
        };
        let p = plan(&cfg, 0).unwrap();
        assert_eq!(p[0].object, "fork");
        cfg.tasks = Some(vec![task("fork", Place::Left), task("fork", Place::Left)]);
        assert!(matches!(
            plan(&cfg, 0),
            Err(SimError::NoMove { index: 1, .. })
        ));
        cfg.tasks = Some(vec![task("cup", Place::Left)]);
        assert!(matches!(
            plan(&cfg, 0),
            Err(SimError::UnknownObject { index: 0, .. })
        ));
        cfg.tasks = Some(vec![task("knife", Place::Loading)]);
        assert!(matches!(plan(&cfg, 0), Err(SimError::UnknownTarget { .. })));
        cfg.tasks = Some(vec![]);
        assert!(matches!(
            plan(&cfg, 0),
            Err(SimError::ActionCount { got: 0, .. })
        ));
        cfg.tasks = None;
        cfg.actions = 7;
        assert!(matches!(
            plan(&cfg, 0),
            Err(SimError::ActionCount { got: 7, .. })
        ));
    }

    #[test]
    fn random_plans_move_objects_somewhere_new() {
        for seed in 0..50 {
            let cfg = DinnerConfig {
                actions: 6,
                ..DinnerConfig::default()
            };
            let p = plan(&cfg, seed).unwrap();
            assert_eq!(p.len(), 6);
            let mut place = [Place::Loading; 3];
            let objects = cfg.object_list().unwrap();
            for t in &p {
                let o = find_object(&objects, &t.object).unwrap();
                assert_ne!(place[o], t.target);
                assert_ne!(t.target, Place::Loading);
                place[o] = t.target;
            }
        }
    }

    #[test]
    fn tables_with_two_knives() {
        let objects: Vec<String> = ["fork", "knife", "knife", "spoon"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(instance_name(&objects, 1), "knife#1");
        assert_eq!(instance_name(&objects, 2), "knife#2");
        assert_eq!(instance_name(&objects, 3), "spoon");
        assert_eq!(find_object(&objects, "Knife#2"), Some(2));
        assert_eq!(find_object(&objects, "knife"), Some(1));
        assert_eq!(find_object(&objects, "knife#3"), None);
        assert_eq!(find_object(&objects, "knife#0"), None);
        let xs: Vec<f64> = (0..4).map(|o| loading_x(o, 4)).collect();
        assert_eq!(xs, [230.0, 290.0, 350.0, 410.0]);
        assert_eq!(
            (0..3).map(|o| loading_x(o, 3)).collect::<Vec<_>>(),
            [260.0, 320.0, 380.0]
        );
        let cfg = DinnerConfig {
            actions: 6,
            objects: Some(objects.clone()),
            ..DinnerConfig::default()
        };
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..40 {
            for t in plan(&cfg, seed).unwrap() {
                seen.insert(t.object);
            }
        }
        assert!(
            seen.contains("knife#1") && seen.contains("knife#2"),
            "{seen:?}"
        );
        let bad = DinnerConfig {
            objects: Some(vec!["cup".into()]),
            ..DinnerConfig::default()
        };
        assert!(matches!(plan(&bad, 0), Err(SimError::Config(m)) if m.contains("objects[0]")));
        let bad = DinnerConfig {
            objects: Some(vec!["fork".into(); 5]),
            ..DinnerConfig::default()
        };
        assert!(matches!(plan(&bad, 0), Err(SimError::Config(m)) if m.contains("1 to 4")));
        // a fourth object cannot go where three already are
        let task = |o: &str, p| DinnerTask {
            object: o.into(),
            target: p,
        };
        let full = DinnerConfig {
            objects: Some(objects),
            tasks: Some(vec![
                task("fork", Place::Left),
                task("knife#1", Place::Left),
                task("knife#2", Place::Left),
                task("spoon", Place::Left),
            ]),
            ..DinnerConfig::default()
        };
        assert!(matches!(plan(&full, 0), Err(SimError::Config(m)) if m.contains("task 3")));
    }

    #[test]
    fn place_names() {
        assert_eq!(Place::parse("left_of"), Some(Place::Left));
        assert_eq!(Place::parse("Right"), Some(Place::Right));
        assert_eq!(Place::parse("in"), Some(Place::Inside));
        assert_eq!(Place::parse("up"), None);
        let t: DinnerTask =
            serde_json::from_str(r#"{"object": "fork", "target": "left_of"}"#).unwrap();
        assert_eq!(t.target, Place::Left);
    }
}
