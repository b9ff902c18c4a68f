//! The dinner table as a world a robot acts in (Phase II, paper III-D and IV-C).
//!
//! A hand (the robot's gripper) moves toward commanded positions, closes on an
//! object whose centre is within reach, carries it, and releases it where it is.
//! Every step is watched by the same simulated detector as the demonstrations
//! ([`crate::noise`]), so the orchestrator checks preconditions and effects on a
//! continuous scene graph built from noisy detections, as on a real robot.
//!
//! An action row is `[x, y, grip, 0, 0, 0]`: the hand's target centre in pixels and
//! the gripper (above 0.5 closed), one row per frame ([`WorldConfig::fps`], 30 by
//! default). The crate `grasp-sim-robot` puts this world behind the orchestrator's
//! environment interface.

use crate::dinner::{
    check_objects, size_of, Place, HAND, HAND_SIZE, IMAGE, LANE_Y, OBJECTS, PLATE, PLATE_CENTER,
    PLATE_SIZE, REST,
};
use crate::noise::{Detector, NoiseConfig, TrueBox};
use crate::rng::SimRng;
use crate::traj::Pt;
use crate::SimError;
use grasp_core::{BBox, ClassId, Frame, Object, RelScores, Vocab};
use grasp_graph::qsr::{QsrConfig, QsrSource};
use serde::{Deserialize, Serialize};

/// Parameters of the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// The simulated detector that watches the robot.
    pub noise: NoiseConfig,
    /// Frames (control steps) per second; default 30, the demonstrations' rate.
    pub fps: f64,
    /// Fastest the hand moves, pixels per frame; default 8.
    pub max_speed_px: f64,
    /// The gripper closes on an object whose centre is at most this far from its own,
    /// in pixels; default 14.
    pub grasp_radius_px: f64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            noise: NoiseConfig::default(),
            fps: 30.0,
            max_speed_px: 8.0,
            grasp_radius_px: 14.0,
        }
    }
}

/// What the scripted sim policies see: the world's true state (a policy in
/// simulation may be privileged; its failures come from the outcome model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimView {
    /// The hand's centre, in pixels.
    pub hand: Pt,
    /// Whether the gripper is closed.
    pub grip: bool,
    /// The held object's class.
    pub held: Option<String>,
    /// `(class, centre)` of each movable object, in the world's order (fork, knife
    /// and spoon on the default table; a class may come more than once).
    pub objects: Vec<(String, Pt)>,
    /// The held object's position in `objects` (which of two knives).
    #[serde(default)]
    pub held_index: Option<usize>,
}

/// The tabletop world.
#[derive(Debug, Clone)]
pub struct World {
    cfg: WorldConfig,
    vocab: Vocab,
    classes: Vec<ClassId>,
    /// The movable objects' classes, in order.
    objects: Vec<String>,
    /// Their sizes.
    sizes: Vec<(f64, f64)>,
    /// Their centres.
    objs: Vec<Pt>,
    hand: Pt,
    grip: bool,
    /// Held object and its offset from the hand's centre.
    held: Option<(usize, Pt)>,
    detector: Detector,
    /// QSR on the true boxes tells where the objects truly are.
    qsr: QsrSource,
    frame: u64,
}

impl World {
    /// A world with fork, knife and spoon at `start` (their loading slots when
    /// `Place::Loading`, else the first free slot of that place).
    ///
    /// # Errors
    ///
    /// Those of [`World::with_objects`].
    pub fn new(cfg: WorldConfig, seed: u64, start: [Place; 3]) -> Result<Self, SimError> {
        let objects: Vec<String> = OBJECTS.iter().map(|o| o.to_string()).collect();
        Self::with_objects(cfg, seed, &objects, &start)
    }

    /// A world with the movable objects `objects` (classes among fork, knife, spoon,
    /// one possibly more than once, at most [`crate::dinner::MAX_OBJECTS`]), object
    /// `i` at `start[i]` as in [`World::new`].
    ///
    /// # Errors
    ///
    /// [`SimError::Config`] for a bad object list (see [`crate::dinner::check_objects`])
    /// or a `start` of another length.
    pub fn with_objects(
        cfg: WorldConfig,
        seed: u64,
        objects: &[String],
        start: &[Place],
    ) -> Result<Self, SimError> {
        let objects = check_objects(objects)?;
        if start.len() != objects.len() {
            return Err(SimError::Config(format!(
                "{} start places for {} objects",
                start.len(),
                objects.len()
            )));
        }
        let n = objects.len();
        let mut vocab = Vocab::default();
        let mut classes = vec![vocab.classes.intern(HAND), vocab.classes.intern(PLATE)];
        classes.extend(objects.iter().map(|o| vocab.classes.intern(o)));
        cfg.noise.validate(&vocab)?;
        let mut objs = vec![(0.0, 0.0); n];
        let mut used: Vec<(Place, usize)> = Vec::new();
        for (o, &p) in start.iter().enumerate() {
            let k = (0..3).find(|k| !used.contains(&(p, *k))).unwrap_or(0);
            used.push((p, k));
            objs[o] = p.slot(k, o, n);
        }
        let sizes: Vec<(f64, f64)> = objects.iter().map(|c| size_of(c)).collect();
        // False detections take the size of a class: one entry per class.
        let mut fp: Vec<(ClassId, (f64, f64))> = Vec::new();
        for (&c, &sz) in classes[2..].iter().zip(&sizes) {
            if !fp.iter().any(|(k, _)| *k == c) {
                fp.push((c, sz));
            }
        }
        fp.push((classes[0], HAND_SIZE));
        let qsr_cfg = QsrConfig {
            reference_class: Some(PLATE.into()),
            agent_classes: vec![HAND.into()],
            ..QsrConfig::default()
        };
        let qsr = QsrSource::new(qsr_cfg, &mut vocab);
        let detector = Detector::new(
            &cfg.noise,
            &vocab,
            fp,
            IMAGE,
            SimRng::stream(seed, "world/detector"),
        );
        Ok(Self {
            cfg,
            vocab,
            classes,
            objects,
            sizes,
            objs,
            hand: REST,
            grip: false,
            held: None,
            detector,
            qsr,
            frame: 0,
        })
    }

    /// The classes (hand, plate, fork, knife, spoon) and the QSR predicates its
    /// frames refer to.
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// Frames stepped so far: the index the next [`step`](Self::step) gives its frame.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Frames per second ([`WorldConfig::fps`]).
    pub fn fps(&self) -> f64 {
        self.cfg.fps
    }

    /// Proprioception: `[hand x, hand y, grip, 0, 0, 0]`.
    pub fn state(&self) -> [f32; 6] {
        [
            self.hand.0 as f32,
            self.hand.1 as f32,
            if self.grip { 1.0 } else { 0.0 },
            0.0,
            0.0,
            0.0,
        ]
    }

    /// The true state for the scripted skills: hand, gripper, held object, the
    /// centres of the movable objects.
    pub fn view(&self) -> SimView {
        SimView {
            hand: self.hand,
            grip: self.grip,
            held: self.held.map(|(o, _)| self.objects[o].clone()),
            objects: self
                .objects
                .iter()
                .zip(&self.objs)
                .map(|(c, p)| (c.clone(), *p))
                .collect(),
            held_index: self.held.map(|(o, _)| o),
        }
    }

    /// The movable objects' classes, in the world's order.
    pub fn objects(&self) -> &[String] {
        &self.objects
    }

    /// The position of the held object among [`World::objects`], if any.
    pub fn held_index(&self) -> Option<usize> {
        self.held.map(|(o, _)| o)
    }

    /// The true centre of each movable object, in the world's order.
    pub fn centres(&self) -> &[Pt] {
        &self.objs
    }

    fn boxes(&self) -> Vec<TrueBox> {
        let c = |p: Pt, (w, h): (f64, f64)| {
            BBox::new(p.0 - w / 2.0, p.1 - h / 2.0, p.0 + w / 2.0, p.1 + h / 2.0)
        };
        let mut v = vec![
            TrueBox {
                class: self.classes[0],
                bbox: c(self.hand, HAND_SIZE),
                held: false,
            },
            TrueBox {
                class: self.classes[1],
                bbox: c(PLATE_CENTER, PLATE_SIZE),
                held: false,
            },
        ];
        for (o, (&centre, &size)) in self.objs.iter().zip(&self.sizes).enumerate() {
            v.push(TrueBox {
                class: self.classes[2 + o],
                bbox: c(centre, size),
                held: self.held.is_some_and(|h| h.0 == o),
            });
        }
        v
    }

    /// One frame: the hand moves toward `cmd` (at most `max_speed_px`), the gripper
    /// closes or opens, and the detector watches. Returns the frame's detections
    /// (no ids, no relations: a tracker and QSR make them).
    pub fn step(&mut self, cmd: &[f32]) -> Frame {
        if cmd.len() >= 2 && cmd[0].is_finite() && cmd[1].is_finite() {
            let (tx, ty) = (
                f64::from(cmd[0]).clamp(0.0, IMAGE.0),
                f64::from(cmd[1]).clamp(0.0, IMAGE.1),
            );
            let (dx, dy) = (tx - self.hand.0, ty - self.hand.1);
            let d = dx.hypot(dy);
            let k = if d > self.cfg.max_speed_px {
                self.cfg.max_speed_px / d
            } else {
                1.0
            };
            self.hand = (self.hand.0 + dx * k, self.hand.1 + dy * k);
        }
        let close = cmd.get(2).is_some_and(|g| *g > 0.5);
        if close && !self.grip {
            // The gripper closes on the nearest object within reach, if any.
            let near = (0..self.objs.len())
                .map(|o| {
                    (
                        o,
                        (self.objs[o].0 - self.hand.0).hypot(self.objs[o].1 - self.hand.1),
                    )
                })
                .filter(|&(_, d)| d <= self.cfg.grasp_radius_px)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((o, _)) = near {
                self.held = Some((
                    o,
                    (self.objs[o].0 - self.hand.0, self.objs[o].1 - self.hand.1),
                ));
            }
        } else if !close && self.grip {
            self.held = None;
        }
        self.grip = close;
        if let Some((o, off)) = self.held {
            self.objs[o] = (self.hand.0 + off.0, self.hand.1 + off.1);
        }
        let (objects, _) = self.detector.detect(&self.boxes());
        let f = Frame {
            index: self.frame,
            t: self.frame as f64 / self.cfg.fps,
            objects,
            relations: Vec::new(),
        };
        self.frame += 1;
        f
    }

    /// Where each object truly is w.r.t. the plate: QSR on the exact boxes, the
    /// rule perception uses (`None` while held, or for a relation that is no place).
    pub fn places(&self) -> Vec<(String, Option<Place>)> {
        let truth = self.boxes();
        let frame = Frame {
            index: self.frame,
            t: 0.0,
            objects: truth
                .iter()
                .map(|b| Object {
                    id: None,
                    class: b.class,
                    bbox: b.bbox,
                    score: 1.0,
                })
                .collect(),
            relations: Vec::new(),
        };
        let rels = self.qsr.relations(&frame);
        (0..self.objs.len())
            .map(|o| {
                let place = if self.held.is_some_and(|h| h.0 == o) {
                    None
                } else {
                    rels.iter()
                        .find(|r| r.subject == 2 + o && r.object == 1)
                        .and_then(|r| match &r.scores {
                            RelScores::Single { predicate, .. } => {
                                Place::parse(self.vocab.predicate_name(*predicate))
                            }
                            RelScores::Dist(_) => None,
                        })
                };
                (self.objects[o].clone(), place)
            })
            .collect()
    }
}

/// The hand's lane between the rows, where it travels.
pub(crate) const LANE: f64 = LANE_Y;
