//! A robot scene seen by a box-only detector: a gripper moves objects one by one from a
//! source bin into the compartments of another, every container of one class (`bin`),
//! as robosuite's PickPlace does (a Panda gripper, one bin of four objects, four
//! compartments).
//!
//! What makes it unlike the dinner table ([`crate::dinner`]): the agent is a robot's
//! `gripper`, whose box is about four times the held object's; there is no plate but
//! five static containers of one class, so an object's place is *which* container
//! encloses it; the frames carry boxes only, with some noise, and track ids when asked.
//! [`generate`] returns the frames with their header (naming `gripper` as the agent
//! class, nothing else) and the true moves with the true source and destination
//! container of each, by id and by box, for a test of Phase I (`grasp learn` with no
//! configuration) or, later, of a Phase II robot that binds containers.

use crate::rng::SimRng;
use crate::traj::{move_frames, Path, Pt};
use grasp_core::input::Header;
use grasp_core::{BBox, ClassId, Frame, NodeId, Object, Vocab};

/// The agent's class (the header's `agent_classes`).
pub const GRIPPER: &str = "gripper";
/// The class of every container: the source bin and the compartments.
pub const BIN: &str = "bin";
/// The objects, in their order in the source bin.
pub const OBJECTS: [&str; 4] = ["can", "milk", "bread", "cereal"];

/// Width and height of the image, pixels.
const IMAGE: [f64; 2] = [640.0, 480.0];
/// The gripper's box: 56 x 64, about four times the can's 26 x 34.
const GRIPPER_SIZE: (f64, f64) = (56.0, 64.0);
/// The objects' boxes, in [`OBJECTS`] order.
const OBJECT_SIZE: [(f64, f64); 4] = [(26.0, 34.0), (30.0, 50.0), (36.0, 26.0), (34.0, 54.0)];
/// The source bin, holding the four objects at the start.
const SOURCE: [f64; 4] = [20.0, 320.0, 330.0, 450.0];
/// The four compartments, side by side to the right of the source bin.
const COMPARTMENTS: [[f64; 4]; 4] = [
    [340.0, 320.0, 410.0, 450.0],
    [415.0, 320.0, 485.0, 450.0],
    [490.0, 320.0, 560.0, 450.0],
    [565.0, 320.0, 635.0, 450.0],
];
/// Where the objects stand in the source bin (centres, 50 px apart: the gripper over one
/// does not cover its neighbours).
const SLOTS_X: [f64; 4] = [100.0, 150.0, 200.0, 250.0];
/// The objects' centre line, in the bins.
const REST_Y: f64 = 390.0;
/// The height the gripper travels at, above the bins in the image.
const LANE_Y: f64 = 240.0;
/// Where the gripper starts and ends.
const HOME: Pt = (320.0, 140.0);
/// The held object's centre below the gripper's: it fills the lower part of the box.
const GRIP_DY: f64 = 14.0;

/// Parameters of a robot-scene demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct BinsConfig {
    /// Frames per second.
    pub fps: f64,
    /// Which compartment (0 to 3, left to right) each object of [`OBJECTS`] goes to, in
    /// the order the objects are moved: `(object, compartment)`.
    pub moves: Vec<(usize, usize)>,
    /// Standard deviation of each box coordinate's noise, pixels.
    pub jitter_px: f64,
    /// Chance that a detection is missed in a frame (the gripper and the held object
    /// are never missed while it is held).
    pub miss: f64,
    /// Whether the frames carry track ids (else a tracker must assign them).
    pub ids: bool,
    /// Gripper speed, pixels per second.
    pub speed: f64,
    /// The gripper's box, scaled from its default 56 x 64 (about four times the can's
    /// area) by this factor on each side: 2 gives about sixteen times the can's area, an
    /// IoU with the held can of about 0.06 (robosuite's camera).
    pub gripper_scale: f64,
}

impl Default for BinsConfig {
    fn default() -> Self {
        Self {
            fps: 30.0,
            // Each object into its own compartment, not in slot order.
            moves: vec![(0, 2), (1, 0), (2, 3), (3, 1)],
            jitter_px: 1.5,
            miss: 0.02,
            ids: true,
            speed: 300.0,
            gripper_scale: 1.0,
        }
    }
}

/// A container of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueContainer {
    /// Its id (the frames' when [`BinsConfig::ids`]).
    pub id: NodeId,
    /// Its exact box.
    pub bbox: BBox,
}

/// One true pick-and-place.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueMove {
    /// The moved object's class (one of [`OBJECTS`]).
    pub object: String,
    /// Its id.
    pub object_id: NodeId,
    /// The container it was taken from (the source bin).
    pub from: NodeId,
    /// The container it was put in (a compartment).
    pub to: NodeId,
    /// The frame the gripper closed on it.
    pub grasp: u64,
    /// The frame it opened.
    pub release: u64,
}

/// A robot-scene demonstration: the stream and what really happened.
#[derive(Debug, Clone)]
pub struct BinsDemo {
    /// The stream's header: the source and fps, and `gripper` as the agent class.
    pub header: Header,
    /// Class names of the frames.
    pub vocab: Vocab,
    /// Box-only detections (no relations), with ids when [`BinsConfig::ids`].
    pub frames: Vec<Frame>,
    /// The gripper's id.
    pub gripper: NodeId,
    /// The containers: the source bin first, then the compartments left to right.
    pub containers: Vec<TrueContainer>,
    /// The moves, in order.
    pub moves: Vec<TrueMove>,
}

impl BinsDemo {
    /// Writes the frames as native JSON Lines, header line first.
    ///
    /// # Errors
    ///
    /// The writer's error.
    pub fn write_frames<W: std::io::Write>(&self, w: W) -> std::io::Result<()> {
        grasp_core::output::write_jsonl(w, Some(&self.header), &self.frames, &self.vocab)
    }

    /// The true container whose box holds the point (the smallest, when boxes nest).
    pub fn container_at(&self, p: (f64, f64)) -> Option<NodeId> {
        self.containers
            .iter()
            .filter(|c| {
                p.0 >= c.bbox.x1 && p.0 <= c.bbox.x2 && p.1 >= c.bbox.y1 && p.1 <= c.bbox.y2
            })
            .min_by(|a, b| a.bbox.area().total_cmp(&b.bbox.area()))
            .map(|c| c.id)
    }
}

/// Generates a robot-scene demonstration: the gripper starts home, and for each of
/// `cfg.moves` goes above the object, descends, closes, lifts it, carries it above its
/// compartment, lowers it in, opens and lifts; then it goes home. Deterministic in
/// `seed` (the noise, the small offsets of each grasp and drop).
///
/// # Errors
///
/// [`crate::SimError::Config`] for an fps or speed that is not positive, a noise out of
/// range, a move naming an object or compartment that does not exist, an object moved
/// twice or two objects put in one compartment.
pub fn generate(cfg: &BinsConfig, seed: u64) -> Result<BinsDemo, crate::SimError> {
    let bad = |m: String| Err(crate::SimError::Config(m));
    if !(cfg.fps.is_finite() && cfg.fps > 0.0) {
        return bad(format!("fps {} is not a positive rate", cfg.fps));
    }
    if !(cfg.speed.is_finite() && cfg.speed > 0.0) {
        return bad(format!("speed {} is not positive", cfg.speed));
    }
    if !(cfg.jitter_px.is_finite() && (0.0..=10.0).contains(&cfg.jitter_px)) {
        return bad(format!("jitter_px {} not in [0, 10]", cfg.jitter_px));
    }
    if !(cfg.gripper_scale.is_finite() && (0.5..=3.0).contains(&cfg.gripper_scale)) {
        return bad(format!(
            "gripper_scale {} not in [0.5, 3]",
            cfg.gripper_scale
        ));
    }
    if !(0.0..0.5).contains(&cfg.miss) {
        return bad(format!("miss {} not in [0, 0.5)", cfg.miss));
    }
    for (k, &(o, c)) in cfg.moves.iter().enumerate() {
        if o >= OBJECTS.len() || c >= COMPARTMENTS.len() {
            return bad(format!("move {k}: no object {o} or compartment {c}"));
        }
        if cfg.moves[..k].iter().any(|&(p, d)| p == o || d == c) {
            return bad(format!(
                "move {k}: object {o} moved twice or compartment {c} filled twice"
            ));
        }
    }

    let mut vocab = Vocab::default();
    let gripper_c = vocab.classes.intern(GRIPPER);
    let bin_c = vocab.classes.intern(BIN);
    let obj_c: Vec<ClassId> = OBJECTS.iter().map(|o| vocab.classes.intern(o)).collect();
    // Ids: the gripper 1, the bins 2 to 6, the objects 7 to 10.
    let gripper_id: NodeId = 1;
    let containers: Vec<TrueContainer> = std::iter::once(SOURCE)
        .chain(COMPARTMENTS)
        .enumerate()
        .map(|(i, b)| TrueContainer {
            id: 2 + i as NodeId,
            bbox: BBox::from(b),
        })
        .collect();
    let obj_id = |o: usize| 7 + o as NodeId;

    // The motion script: the gripper's centre and the held object, frame by frame.
    let mut rng = SimRng::stream(seed, "bins/motion");
    let mut gripper = HOME;
    let mut objs: Vec<Pt> = SLOTS_X.iter().map(|&x| (x, REST_Y)).collect();
    let mut snaps: Vec<(Pt, Vec<Pt>, Option<usize>)> = Vec::new();
    let hold = |snaps: &mut Vec<_>, g: Pt, objs: &[Pt], held, s: f64| {
        for _ in 0..((s * cfg.fps).round() as usize).max(1) {
            snaps.push((g, objs.to_vec(), held));
        }
    };
    let travel = |snaps: &mut Vec<_>, g: &mut Pt, objs: &mut Vec<Pt>, to: &[Pt], held| {
        let mut pts = vec![*g];
        pts.extend_from_slice(to);
        let path = Path::new(&pts);
        let n = move_frames(path.len(), cfg.speed, 0.4, cfg.fps);
        for k in 1..=n {
            *g = path.at_time(k as f64 / n as f64);
            if let Some(o) = held {
                objs[o] = (g.0, g.1 + GRIP_DY);
            }
            snaps.push((*g, objs.clone(), held));
        }
    };
    hold(&mut snaps, gripper, &objs, None, 1.0);
    let mut moves = Vec::with_capacity(cfg.moves.len());
    for &(o, c) in &cfg.moves {
        let at = objs[o];
        let grip = (at.0 + rng.uniform(-2.0, 2.0), at.1 - GRIP_DY);
        travel(
            &mut snaps,
            &mut gripper,
            &mut objs,
            &[(grip.0, LANE_Y), grip],
            None,
        );
        let grasp = snaps.len() as u64;
        hold(&mut snaps, gripper, &objs, Some(o), 0.4);
        let cb = &containers[1 + c].bbox;
        let (cx, cy) = cb.center();
        let drop = (
            cx + rng.uniform(-4.0, 4.0),
            cy.max(REST_Y) + rng.uniform(-4.0, 4.0) - GRIP_DY,
        );
        travel(
            &mut snaps,
            &mut gripper,
            &mut objs,
            &[(grip.0, LANE_Y), (drop.0, LANE_Y), drop],
            Some(o),
        );
        hold(&mut snaps, gripper, &objs, Some(o), 0.3);
        let release = snaps.len() as u64 - 1;
        travel(
            &mut snaps,
            &mut gripper,
            &mut objs,
            &[(drop.0, LANE_Y)],
            None,
        );
        hold(&mut snaps, gripper, &objs, None, 0.3);
        moves.push(TrueMove {
            object: OBJECTS[o].to_owned(),
            object_id: obj_id(o),
            from: containers[0].id,
            to: containers[1 + c].id,
            grasp,
            release,
        });
    }
    travel(&mut snaps, &mut gripper, &mut objs, &[HOME], None);
    hold(&mut snaps, gripper, &objs, None, 1.5);

    // The detector: jittered boxes, scores, a few misses.
    let mut noise = SimRng::stream(seed, "bins/noise");
    let mut frames = Vec::with_capacity(snaps.len());
    for (f, (g, objs, held)) in snaps.iter().enumerate() {
        let mut objects = Vec::with_capacity(2 + containers.len() + objs.len());
        let mut push = |noise: &mut SimRng, id: NodeId, class: ClassId, b: BBox, keep: bool| {
            if !keep && noise.chance(cfg.miss) {
                return;
            }
            let mut j = || noise.normal() * cfg.jitter_px;
            let bbox = BBox::from([
                (b.x1 + j()).clamp(0.0, IMAGE[0]),
                (b.y1 + j()).clamp(0.0, IMAGE[1]),
                (b.x2 + j()).clamp(0.0, IMAGE[0]),
                (b.y2 + j()).clamp(0.0, IMAGE[1]),
            ]);
            let score = noise.uniform(0.7, 0.98);
            if bbox.x2 > bbox.x1 && bbox.y2 > bbox.y1 {
                objects.push(Object {
                    id: cfg.ids.then_some(id),
                    class,
                    bbox,
                    score,
                });
            }
        };
        push(
            &mut noise,
            gripper_id,
            gripper_c,
            centered(
                *g,
                (
                    GRIPPER_SIZE.0 * cfg.gripper_scale,
                    GRIPPER_SIZE.1 * cfg.gripper_scale,
                ),
            ),
            held.is_some(),
        );
        for c in &containers {
            push(&mut noise, c.id, bin_c, c.bbox, false);
        }
        for (o, &p) in objs.iter().enumerate() {
            push(
                &mut noise,
                obj_id(o),
                obj_c[o],
                centered(p, OBJECT_SIZE[o]),
                *held == Some(o),
            );
        }
        frames.push(Frame {
            index: f as u64,
            t: crate::frame_time(f, cfg.fps),
            objects,
            relations: Vec::new(),
        });
    }

    let header = Header {
        source: Some("grasp-sim bins".to_owned()),
        fps: Some(cfg.fps),
        agent_classes: Some(vec![GRIPPER.to_owned()]),
        ..Header::default()
    };
    Ok(BinsDemo {
        header,
        vocab,
        frames,
        gripper: gripper_id,
        containers,
        moves,
    })
}

fn centered(c: Pt, (w, h): (f64, f64)) -> BBox {
    BBox::from([c.0 - w / 2.0, c.1 - h / 2.0, c.0 + w / 2.0, c.1 + h / 2.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_end_in_their_compartments() {
        let cfg = BinsConfig {
            jitter_px: 0.0,
            miss: 0.0,
            ..BinsConfig::default()
        };
        let d = generate(&cfg, 7).unwrap();
        assert_eq!(d.moves.len(), 4);
        let last = d.frames.last().unwrap();
        for m in &d.moves {
            let o = last
                .objects
                .iter()
                .find(|o| o.id == Some(m.object_id))
                .unwrap();
            assert_eq!(d.container_at(o.bbox.center()), Some(m.to), "{}", m.object);
            let first = &d.frames[0];
            let o = first
                .objects
                .iter()
                .find(|o| o.id == Some(m.object_id))
                .unwrap();
            assert_eq!(d.container_at(o.bbox.center()), Some(m.from));
            assert!(m.grasp < m.release);
        }
        // The gripper's box is about four times the can's.
        let g = GRIPPER_SIZE.0 * GRIPPER_SIZE.1;
        let can = OBJECT_SIZE[0].0 * OBJECT_SIZE[0].1;
        assert!((3.5..4.5).contains(&(g / can)));
        assert_eq!(d.frames, generate(&cfg, 7).unwrap().frames);
    }

    #[test]
    fn bad_moves_are_refused() {
        let cfg = BinsConfig {
            moves: vec![(0, 1), (1, 1)],
            ..BinsConfig::default()
        };
        assert!(generate(&cfg, 1).is_err());
    }
}
