//! The kitchen scenario: a person moves things around, seen through a scene-graph
//! model (paper IV-A, IV-B).
//!
//! A person moves cup, bowl and bottle between a table, a shelf, a sink and a counter
//! (the running example of paper III-C: a glass from the table to a shelf). The
//! frames are what REACT-style SGG gives: detections without ids and, per ordered pair
//! of detected objects, a full distribution over an IndoorVG-like list of predicates
//! (all known to the default layer table), from which the multi-layer graph takes one
//! argmax per layer.
//!
//! The distributions are built from the symbolic truth:
//!
//! * each pair gets long-tailed noise: predicate `i` of the frequency-ranked list gets
//!   `noise_mass * prior_i * Gamma(shape)/shape` with a Zipf prior, so coarse
//!   predicates (`on`, `has`, `in`, `near`, `next to`) dominate the noise;
//! * the true predicate of each layer of the pair (`cup on table`, `cup in sink` in
//!   the topological layer; `person holding cup` in the functional layer while it is
//!   carried) gets a boost drawn from `true_score`, with probability `recall_*`;
//!   otherwise the boost goes to a coarse predicate instead, the bias the paper
//!   reports for REACT ("preferring coarse-grained ones such as next to or on",
//!   IV-B);
//! * a distribution summing over 0.99 is scaled down to 0.99 (softmax scores with a
//!   background column never sum over 1).
//!
//! The true topological relation of an object is its support while it rests there,
//! none while it is lifted; `holding` lasts from the grasp to the release, so during
//! the still phases both hold, as in the paper's figure.

use crate::noise::{Confusion, Detector, NoiseConfig, ScoreDist};
use crate::rng::SimRng;
use crate::scene::{
    centered, check_timing, det_boxes, frame_truth, free_slot, index_of, random_moves, task_object,
    true_action, true_object, Finish, Script, Span,
};
use crate::traj::{min_jerk, move_frames, Path, Pt};
use crate::{check_count, check_fps, Demo, SimError};
use grasp_core::{BBox, ClassId, Dist, Frame, Layer, NodeId, PredId, RelScores, Relation, Vocab};
use grasp_eval::truth::{ObjectRelation, TrueRelation};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The agent: the person holds what they carry.
pub const PERSON: &str = "person";
/// Objects the person moves.
pub const MOVABLES: [&str; 3] = ["cup", "bowl", "bottle"];
/// Static supports and the predicate of an object resting on (in) each.
pub const SUPPORTS: [&str; 4] = ["table", "shelf", "sink", "counter"];
/// Per support, the topological predicate of an object resting there.
pub const SUPPORT_PREDICATES: [&str; 4] = ["on", "on", "in", "on"];
/// The functional predicate that triggers an action.
pub const HOLDING: &str = "holding";
/// Image size in pixels.
pub const IMAGE: (f64, f64) = (640.0, 480.0);

/// IndoorVG-like predicates, most frequent first (the rank sets the noise prior).
/// Every name is in the default layer table.
pub const PREDICATES: [&str; 36] = [
    "on",
    "has",
    "in",
    "near",
    "next to",
    "with",
    "of",
    "wearing",
    "holding",
    "behind",
    "above",
    "sitting on",
    "in front of",
    "under",
    "standing on",
    "beside",
    "on top of",
    "attached to",
    "looking at",
    "carrying",
    "using",
    "part of",
    "against",
    "at",
    "below",
    "over",
    "inside",
    "touching",
    "eating",
    "drinking from",
    "covering",
    "hanging on",
    "filled with",
    "cutting",
    "pouring",
    "washing",
];

const PERSON_ID: NodeId = 1;
const MOV_IDS: [NodeId; 3] = [2, 3, 4];
const SUP_IDS: [NodeId; 4] = [5, 6, 7, 8];
const BYSTANDER_ID: NodeId = 9;

const SUPPORT_BOX: [[f64; 4]; 4] = [
    [190.0, 300.0, 450.0, 400.0],
    [500.0, 40.0, 630.0, 330.0],
    [20.0, 250.0, 170.0, 320.0],
    [20.0, 120.0, 170.0, 180.0],
];
/// Bottom y of an object resting on (in) each support.
const SUPPORT_Y: [f64; 4] = [300.0, 150.0, 305.0, 120.0];
const SUPPORT_X: [[f64; 3]; 4] = [
    [250.0, 320.0, 390.0],
    [530.0, 565.0, 600.0],
    [55.0, 95.0, 135.0],
    [55.0, 95.0, 135.0],
];
const MOV_SIZE: [(f64, f64); 3] = [(28.0, 34.0), (46.0, 26.0), (22.0, 62.0)];
const PERSON_SIZE: (f64, f64) = (110.0, 270.0);
const PERSON_Y: f64 = 305.0;
const STANDBY_X: f64 = 320.0;
const BYSTANDER_X: f64 = 70.0;
/// How high an object is lifted while carried.
const LIFT: f64 = 40.0;

/// One pick-and-place: move `object` (cup, bowl, bottle) to the support `target`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct KitchenTask {
    /// `cup`, `bowl` or `bottle` (any case).
    pub object: String,
    /// `table`, `shelf`, `sink` or `counter` (any case).
    pub target: String,
}

/// Timing of the person, in seconds and pixels per second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KitchenTiming {
    /// Still scene before the first movement (the tracker and refinement settle).
    pub start_idle_s: f64,
    /// Average walking speed and the minimum duration of a walk.
    pub walk_speed: f64,
    /// Minimum duration of a walk.
    pub walk_min_s: f64,
    /// Still time after reaching the object, before lifting it.
    pub grasp_s: f64,
    /// Minimum duration of the carry.
    pub carry_min_s: f64,
    /// Still time after placing the object, before leaving it.
    pub release_s: f64,
    /// Rest between two pick-and-places.
    pub rest_s: f64,
    /// Still scene after the last movement.
    pub end_idle_s: f64,
    /// Random relative variation of each duration and speed.
    pub variability: f64,
}

impl Default for KitchenTiming {
    fn default() -> Self {
        Self {
            start_idle_s: 1.0,
            walk_speed: 160.0,
            walk_min_s: 0.8,
            grasp_s: 0.6,
            carry_min_s: 1.5,
            release_s: 0.6,
            rest_s: 0.8,
            end_idle_s: 1.5,
            variability: 0.15,
        }
    }
}

/// How the simulated scene-graph model scores predicates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SggNoise {
    /// Score given to the true predicate of a layer (or to the coarse predicate that
    /// steals it).
    pub true_score: ScoreDist,
    /// Per frame, probability that the true topological predicate gets the boost.
    pub recall_topological: f64,
    /// Same for the functional one (`holding`: fine-grained, recognised less often).
    pub recall_functional: f64,
    /// Predicates that take the boost when the true one is missed.
    pub coarse: Vec<String>,
    /// Expected total noise per pair.
    pub noise_mass: f64,
    /// Gamma shape of each predicate's noise (larger: less heavy-tailed).
    pub noise_shape: f64,
    /// Exponent of the Zipf prior over the ranked predicate list.
    pub zipf: f64,
    /// Keep only the k best predicates of each distribution (`None`: all).
    pub top_k: Option<usize>,
}

impl Default for SggNoise {
    /// The paper measures R@100 = 0.29 for `holding` on IndoorVG images (IV-A); on a
    /// video of a clear scene, frame after frame, recognition is better, and the
    /// defaults are chosen so the pipeline can still learn (90 % of the frames for
    /// holding, 95 % for support relations). The noise stays under the multi-layer
    /// graph's relation threshold of 0.1 except in its rare tail (`on`, the noisiest
    /// predicate, averages 0.036 and passes 0.1 in well under 1 % of the frames).
    fn default() -> Self {
        Self {
            true_score: ScoreDist {
                mean: 0.6,
                concentration: 8.0,
            },
            recall_topological: 0.95,
            recall_functional: 0.9,
            coarse: ["on", "next to", "near", "has", "with"]
                .map(String::from)
                .to_vec(),
            noise_mass: 0.15,
            noise_shape: 4.0,
            zipf: 1.0,
            top_k: None,
        }
    }
}

impl SggNoise {
    fn validate(&self) -> Result<(), SimError> {
        let bad = |m: String| Err(SimError::Config(format!("sgg.{m}")));
        for (n, p) in [
            ("recall_topological", self.recall_topological),
            ("recall_functional", self.recall_functional),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad(format!("{n} = {p}: must be in [0, 1]"));
            }
        }
        if !(self.noise_mass >= 0.0 && self.noise_mass <= 1.0) {
            return bad(format!(
                "noise_mass = {}: must be in [0, 1]",
                self.noise_mass
            ));
        }
        if !(self.noise_shape > 0.0 && self.noise_shape.is_finite()) {
            return bad(format!("noise_shape = {}: must be > 0", self.noise_shape));
        }
        if !(self.zipf >= 0.0 && self.zipf.is_finite()) {
            return bad(format!("zipf = {}: must be >= 0", self.zipf));
        }
        if self.coarse.is_empty() {
            return bad("coarse: needs at least one predicate".into());
        }
        for c in &self.coarse {
            if !PREDICATES.contains(&c.as_str()) {
                return bad(format!("coarse: {c:?} is not in the predicate list"));
            }
        }
        if self.top_k == Some(0) {
            return bad("top_k: must be at least 1".into());
        }
        self.true_score.validate("sgg.true_score")
    }
}

/// Configuration of the kitchen scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KitchenConfig {
    /// Number of random pick-and-places (1 to 6), when `tasks` is not given.
    pub actions: usize,
    /// An explicit task list, played in order (overrides `actions`).
    pub tasks: Option<Vec<KitchenTask>>,
    /// Frames per second, in (0, 1000].
    pub fps: f64,
    /// How the person moves.
    pub timing: KitchenTiming,
    /// Detector noise; by default as the dinner table's, with cup and bowl confused.
    pub noise: NoiseConfig,
    /// The simulated scene-graph model's predicate scores.
    pub sgg: SggNoise,
    /// A second person stands by at the left, doing nothing: an agent with only noise
    /// relations.
    pub bystander: bool,
}

impl Default for KitchenConfig {
    fn default() -> Self {
        Self {
            actions: 3,
            tasks: None,
            fps: 30.0,
            timing: KitchenTiming::default(),
            noise: NoiseConfig {
                confusions: vec![Confusion {
                    a: "cup".into(),
                    b: "bowl".into(),
                    prob: 0.02,
                }],
                ..NoiseConfig::default()
            },
            sgg: SggNoise::default(),
            bystander: false,
        }
    }
}

impl KitchenTiming {
    fn validate(&self) -> Result<(), SimError> {
        check_timing(
            &[
                ("start_idle_s", self.start_idle_s),
                ("walk_min_s", self.walk_min_s),
                ("grasp_s", self.grasp_s),
                ("carry_min_s", self.carry_min_s),
                ("release_s", self.release_s),
                ("rest_s", self.rest_s),
                ("end_idle_s", self.end_idle_s),
            ],
            &[("walk_speed", self.walk_speed)],
            self.variability,
        )
    }
}

/// The task list: `cfg.tasks` checked, or `cfg.actions` random ones.
///
/// # Errors
///
/// [`SimError::ActionCount`] for a number of tasks out of range,
/// [`SimError::UnknownObject`] / [`SimError::UnknownTarget`] for a task naming what the
/// kitchen does not have, [`SimError::NoMove`] for a task that leaves its object in place.
pub fn plan(cfg: &KitchenConfig, seed: u64) -> Result<Vec<KitchenTask>, SimError> {
    let mut at = [0usize; 3]; // all start on the table
    if let Some(tasks) = &cfg.tasks {
        check_count(tasks.len())?;
        let mut out = Vec::with_capacity(tasks.len());
        for (index, t) in tasks.iter().enumerate() {
            let o = task_object(index, &t.object, &MOVABLES)?;
            let s = index_of(&SUPPORTS, &t.target).ok_or_else(|| SimError::UnknownTarget {
                index,
                target: t.target.clone(),
                expected: SUPPORTS.join(", "),
            })?;
            if at[o] == s {
                return Err(SimError::NoMove {
                    index,
                    object: MOVABLES[o].into(),
                    place: format!("{} the {}", SUPPORT_PREDICATES[s], SUPPORTS[s]),
                });
            }
            at[o] = s;
            out.push(KitchenTask {
                object: MOVABLES[o].into(),
                target: SUPPORTS[s].into(),
            });
        }
        return Ok(out);
    }
    check_count(cfg.actions)?;
    let mut rng = SimRng::stream(seed, "kitchen/tasks");
    let moves = random_moves(&mut rng, cfg.actions, &mut at, &[0, 1, 2, 3], 1, 3);
    Ok(moves
        .into_iter()
        .map(|(o, s)| KitchenTask {
            object: MOVABLES[o].into(),
            target: SUPPORTS[s].into(),
        })
        .collect())
}

#[derive(Debug, Clone, Copy)]
struct Snap {
    person_x: f64,
    objs: [Pt; 3],
    /// The object in the person's hand (grasp to release).
    held: Option<usize>,
    /// The object off its support (carry).
    lifted: Option<usize>,
    support: [usize; 3],
}

impl Script<Snap> {
    fn walk(&mut self, to: f64, speed: f64, min_s: f64) {
        let from = self.cur.person_x;
        let (speed, min_s) = (self.vary(speed), self.vary(min_s));
        let n = move_frames((to - from).abs(), speed, min_s, self.fps);
        for i in 1..=n {
            self.cur.person_x = from + (to - from) * min_jerk(i as f64 / n as f64);
            self.snaps.push(self.cur);
        }
    }

    /// Carries object `o` along `path` while the person walks to `to`.
    fn carry(&mut self, o: usize, path: &Path, to: f64, speed: f64, min_s: f64) {
        let from = self.cur.person_x;
        let (speed, min_s) = (self.vary(speed), self.vary(min_s));
        let n = move_frames(path.len(), speed, min_s, self.fps);
        self.cur.lifted = Some(o);
        for i in 1..=n {
            let tau = i as f64 / n as f64;
            self.cur.person_x = from + (to - from) * min_jerk(tau);
            self.cur.objs[o] = path.at_time(tau);
            if i == n {
                self.cur.lifted = None;
            }
            self.snaps.push(self.cur);
        }
        self.cur.lifted = None;
    }
}

/// Centre of an object of size `sz` resting in slot `k` of support `s`.
fn slot_center(s: usize, k: usize, sz: (f64, f64)) -> Pt {
    (SUPPORT_X[s][k], SUPPORT_Y[s] - sz.1 / 2.0)
}

/// Where the person stands to reach an object at x: to its left, or to its right
/// near the left edge.
fn reach_x(x: f64) -> f64 {
    let left = x - 70.0;
    if left >= 60.0 {
        left
    } else {
        (x + 70.0).min(IMAGE.0 - 55.0)
    }
}

/// Draws predicate distributions for one pair.
struct SggModel {
    preds: Vec<PredId>,
    /// `preds` as the list the full distributions share.
    list: Arc<[PredId]>,
    prior: Vec<f64>,
    coarse: Vec<usize>,
    cfg: SggNoise,
    rng: SimRng,
}

impl SggModel {
    fn new(cfg: &SggNoise, vocab: &mut Vocab, rng: SimRng) -> Self {
        let preds: Vec<PredId> = PREDICATES
            .iter()
            .map(|p| vocab.predicates.intern(p))
            .collect();
        let w: Vec<f64> = (0..PREDICATES.len())
            .map(|i| ((i + 1) as f64).powf(-cfg.zipf))
            .collect();
        let sum: f64 = w.iter().sum();
        let coarse = cfg
            .coarse
            .iter()
            .filter_map(|c| PREDICATES.iter().position(|p| p == c))
            .collect();
        Self {
            list: preds.clone().into(),
            preds,
            prior: w.into_iter().map(|x| x / sum).collect(),
            coarse,
            cfg: cfg.clone(),
            rng,
        }
    }

    /// `truths`: `(layer, index in PREDICATES)` of the pair's true relations.
    fn dist(&mut self, truths: &[(Layer, usize)]) -> RelScores {
        let k = self.cfg.noise_shape;
        let mut d: Vec<f64> = self
            .prior
            .iter()
            .map(|&p| self.cfg.noise_mass * p * self.rng.gamma(k) / k)
            .collect();
        for &(layer, t) in truths {
            let s = self.cfg.true_score.sample(&mut self.rng);
            let recall = if layer == Layer::Functional {
                self.cfg.recall_functional
            } else {
                self.cfg.recall_topological
            };
            if self.rng.chance(recall) {
                d[t] += s;
            } else {
                let others: Vec<usize> = self.coarse.iter().copied().filter(|&c| c != t).collect();
                let c = self.rng.pick(&others).copied().unwrap_or(t);
                d[c] += s;
            }
        }
        // Softmax scores with a background column: leave the background 1 %.
        let sum: f64 = d.iter().sum();
        if sum > 0.99 {
            d.iter_mut().for_each(|x| *x *= 0.99 / sum);
        }
        let scores = d.iter().map(|&x| crate::round(x, 1e4).clamp(0.0, 1.0));
        if let Some(k) = self.cfg.top_k {
            // Each pair's own best k, in score order: a list of its own.
            let mut out: Vec<(PredId, f64)> = self.preds.iter().copied().zip(scores).collect();
            out.sort_by(|a, b| b.1.total_cmp(&a.1));
            out.truncate(k);
            return RelScores::Dist(Dist::from_pairs(out));
        }
        RelScores::Dist(Dist::new(self.list.clone(), scores.collect()))
    }
}

/// Generates one demonstration.
///
/// # Errors
///
/// Those of [`plan`], and [`SimError::Config`] for a parameter of `cfg` out of range.
pub fn generate(cfg: &KitchenConfig, seed: u64) -> Result<Demo, SimError> {
    check_fps(cfg.fps)?;
    cfg.timing.validate()?;
    cfg.sgg.validate()?;
    let tasks = plan(cfg, seed)?;

    let mut vocab = Vocab::default();
    let person_c = vocab.classes.intern(PERSON);
    let mov_c: Vec<ClassId> = MOVABLES.iter().map(|c| vocab.classes.intern(c)).collect();
    let sup_c: Vec<ClassId> = SUPPORTS.iter().map(|c| vocab.classes.intern(c)).collect();
    cfg.noise.validate(&vocab)?;
    let mut sgg = SggModel::new(&cfg.sgg, &mut vocab, SimRng::stream(seed, "kitchen/sgg"));
    let pred_index = |name: &str| PREDICATES.iter().position(|p| *p == name).unwrap_or(0);
    let sup_pred: Vec<usize> = SUPPORT_PREDICATES.iter().map(|p| pred_index(p)).collect();
    let holding = pred_index(HOLDING);

    let t = &cfg.timing;
    let mut sc = Script::new(
        cfg.fps,
        t.variability,
        SimRng::stream(seed, "kitchen/motion"),
        Snap {
            person_x: STANDBY_X,
            objs: [0, 1, 2].map(|o| slot_center(0, o, MOV_SIZE[o])),
            held: None,
            lifted: None,
            support: [0; 3],
        },
    );
    let mut slot = [0usize, 1, 2];
    let mut spans = Vec::with_capacity(tasks.len());
    sc.hold(t.start_idle_s);
    for (k, task) in tasks.iter().enumerate() {
        let o = index_of(&MOVABLES, &task.object).unwrap_or(0);
        let s = index_of(&SUPPORTS, &task.target).unwrap_or(1);
        let from = sc.cur.support[o];
        let free = free_slot(o, &s, &sc.cur.support, &slot);
        let src = sc.cur.objs[o];
        let dst = slot_center(s, free, MOV_SIZE[o]);
        sc.walk(reach_x(src.0), t.walk_speed, t.walk_min_s);
        let grasp = sc.frame();
        sc.cur.held = Some(o);
        sc.hold(t.grasp_s);
        let top = src.1.min(dst.1) - LIFT;
        let path = Path::rounded(&[src, (src.0, top), (dst.0, top), dst], LIFT / 2.0);
        sc.carry(o, &path, reach_x(dst.0), t.walk_speed, t.carry_min_s);
        sc.cur.support[o] = s;
        slot[o] = free;
        sc.hold(t.release_s);
        let release = sc.frame() - 1;
        sc.cur.held = None;
        sc.walk(STANDBY_X, t.walk_speed, t.walk_min_s);
        sc.pause_after(k, tasks.len(), t.rest_s, t.end_idle_s);
        spans.push(Span {
            object: o,
            from,
            to: s,
            grasp,
            release,
        });
    }

    // The true objects, in detector order.
    let mut ids = vec![PERSON_ID];
    let mut classes = vec![person_c];
    ids.extend(MOV_IDS);
    classes.extend(&mov_c);
    ids.extend(SUP_IDS);
    classes.extend(&sup_c);
    if cfg.bystander {
        ids.push(BYSTANDER_ID);
        classes.push(person_c);
    }
    let n = ids.len();
    const M0: usize = 1; // first movable
    const S0: usize = 4; // first support
                         // Emitted pairs: (movable, support), (person, movable), (person, support), and the
                         // bystander's.
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for m in 0..3 {
        for s in 0..4 {
            pairs.push((M0 + m, S0 + s));
        }
    }
    let agents: Vec<usize> = if cfg.bystander { vec![0, 8] } else { vec![0] };
    for &a in &agents {
        for x in M0..S0 + 4 {
            pairs.push((a, x));
        }
    }

    let mut sizes = vec![(person_c, PERSON_SIZE)];
    sizes.extend(mov_c.iter().zip(MOV_SIZE).map(|(&c, s)| (c, s)));
    sizes.extend(sup_c.iter().enumerate().map(|(i, &c)| {
        let b = SUPPORT_BOX[i];
        (c, (b[2] - b[0], b[3] - b[1]))
    }));
    let mut det = Detector::new(
        &cfg.noise,
        &vocab,
        sizes,
        IMAGE,
        SimRng::stream(seed, "kitchen/noise"),
    );
    let mut frames = Vec::with_capacity(sc.snaps.len());
    let mut truth_frames = Vec::with_capacity(sc.snaps.len());
    let mut truths: Vec<Vec<(Layer, usize)>> = vec![Vec::new(); n * n];
    for (f, snap) in sc.snaps.iter().enumerate() {
        let mut boxes = Vec::with_capacity(n);
        boxes.push(centered((snap.person_x, PERSON_Y), PERSON_SIZE));
        for (&c, &sz) in snap.objs.iter().zip(&MOV_SIZE) {
            boxes.push(centered(c, sz));
        }
        for b in SUPPORT_BOX {
            boxes.push(BBox::from(b));
        }
        if cfg.bystander {
            boxes.push(centered((BYSTANDER_X, PERSON_Y), PERSON_SIZE));
        }

        // Symbolic truth.
        truths.iter_mut().for_each(Vec::clear);
        let mut relations = Vec::new();
        for m in 0..3 {
            if snap.lifted != Some(m) {
                let s = snap.support[m];
                truths[(M0 + m) * n + S0 + s].push((Layer::Topological, sup_pred[s]));
                relations.push(TrueRelation {
                    subject: MOV_IDS[m],
                    predicate: SUPPORT_PREDICATES[s].into(),
                    object: SUP_IDS[s],
                    layer: Layer::Topological,
                });
            }
        }
        if let Some(m) = snap.held {
            truths[M0 + m].push((Layer::Functional, holding));
            relations.push(TrueRelation {
                subject: PERSON_ID,
                predicate: HOLDING.into(),
                object: MOV_IDS[m],
                layer: Layer::Functional,
            });
        }
        truth_frames.push(frame_truth(f, &ids, &boxes, relations));

        // Detections, then the model's relations between detected objects.
        let held = |i: usize| (M0..S0).contains(&i) && snap.held == Some(i - M0);
        let (objects, pos) = det.detect(&det_boxes(&classes, &boxes, held));
        let mut rels = Vec::with_capacity(pairs.len());
        for &(a, b) in &pairs {
            let (Some(pa), Some(pb)) = (pos[a], pos[b]) else {
                continue;
            };
            rels.push(Relation {
                subject: pa,
                object: pb,
                scores: sgg.dist(&truths[a * n + b]),
            });
        }
        frames.push(Frame {
            index: f as u64,
            t: crate::frame_time(f, cfg.fps),
            objects,
            relations: rels,
        });
    }

    let sup_rel = |s: usize| ObjectRelation {
        predicate: SUPPORT_PREDICATES[s].into(),
        other: SUP_IDS[s],
        other_class: SUPPORTS[s].into(),
    };
    let actions = spans
        .iter()
        .enumerate()
        .map(|(index, sp)| {
            let o = sp.object;
            true_action(
                index,
                (PERSON_ID, PERSON),
                (MOV_IDS[o], MOVABLES[o]),
                HOLDING,
                [sp.grasp, sp.release],
                sp.grasp as usize,
                &truth_frames,
                sup_rel(sp.from),
                sup_rel(sp.to),
            )
        })
        .collect();

    let mut objects = vec![true_object(PERSON_ID, PERSON, true, false)];
    for m in 0..3 {
        objects.push(true_object(MOV_IDS[m], MOVABLES[m], false, true));
    }
    for s in 0..4 {
        objects.push(true_object(SUP_IDS[s], SUPPORTS[s], false, false));
    }
    if cfg.bystander {
        objects.push(true_object(BYSTANDER_ID, PERSON, true, false));
    }

    let finish = Finish {
        scenario: "kitchen",
        seed,
        fps: cfg.fps,
        image: IMAGE,
        predicates: PREDICATES.map(String::from).to_vec(),
        agent_class: PERSON,
        objects,
        actions,
        noise: det.stats.clone(),
    };
    Ok(finish.demo(vocab, frames, truth_frames))
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::LayerTable;

    #[test]
    fn every_predicate_has_a_layer_in_the_default_table() {
        let t = LayerTable::default_table();
        for p in PREDICATES {
            assert!(t.layer_of("cup", p, "table").is_some(), "{p}");
        }
        assert_eq!(
            t.layer_of("person", HOLDING, "cup"),
            Some(Layer::Functional)
        );
        for p in SUPPORT_PREDICATES {
            assert_eq!(t.layer_of("cup", p, "table"), Some(Layer::Topological));
        }
    }

    #[test]
    fn plan_checks_explicit_tasks() {
        let task = |o: &str, s: &str| KitchenTask {
            object: o.into(),
            target: s.into(),
        };
        let mut cfg = KitchenConfig {
            tasks: Some(vec![task("cup", "shelf"), task("Cup", "sink")]),
            ..KitchenConfig::default()
        };
        assert_eq!(plan(&cfg, 1).unwrap()[1].object, "cup");
        cfg.tasks = Some(vec![task("cup", "table")]);
        assert!(matches!(plan(&cfg, 1), Err(SimError::NoMove { .. })));
        cfg.tasks = Some(vec![task("cup", "roof")]);
        assert!(matches!(plan(&cfg, 1), Err(SimError::UnknownTarget { .. })));
        cfg.tasks = Some(vec![task("fork", "shelf")]);
        assert!(matches!(plan(&cfg, 1), Err(SimError::UnknownObject { .. })));
    }

    #[test]
    fn noise_favours_coarse_predicates_and_truth_wins() {
        let mut vocab = Vocab::default();
        let mut m = SggModel::new(&SggNoise::default(), &mut vocab, SimRng::seed_from_u64(5));
        let on = PREDICATES.iter().position(|p| *p == "on").unwrap();
        let holding = PREDICATES.iter().position(|p| *p == "holding").unwrap();
        let (mut over, mut wins, n) = (0, 0, 5000);
        for _ in 0..n {
            let RelScores::Dist(d) = m.dist(&[]) else {
                unreachable!()
            };
            let sum: f64 = d.iter().map(|x| x.1).sum();
            assert!(sum <= 1.0 + 1e-9);
            if d.scores[on] >= 0.1 {
                over += 1;
            }
            let RelScores::Dist(d) = m.dist(&[(Layer::Functional, holding)]) else {
                unreachable!()
            };
            let best = d.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            if best.0 == d.preds[holding] {
                wins += 1;
            }
        }
        assert!((over as f64) < 0.01 * n as f64, "{over}");
        let w = wins as f64 / n as f64;
        assert!((w - 0.9).abs() < 0.03, "{w}");
    }
}
