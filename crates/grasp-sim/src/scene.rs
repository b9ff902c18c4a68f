//! The scaffolding both scenario generators share.
//!
//! A scenario is a motion script (a snapshot of the scene per frame, built from
//! holds and movements whose durations a human varies), then per frame the
//! noiseless boxes, the true relations and the noisy detections, and at the end the
//! true pick-and-place actions in the form Algorithm 1 extracts them. What differs
//! between the dinner table and the kitchen is the scene (who moves, where things
//! rest, which relation source); this module holds what does not.

use crate::noise::TrueBox as DetBox;
use crate::rng::SimRng;
use crate::traj::Pt;
use crate::truth::{describe, run_around};
use crate::{Demo, SimError};
use grasp_core::input::Header;
use grasp_core::{BBox, ClassId, Frame, Layer, NodeId, Vocab};
use grasp_eval::truth::{
    FrameTruth, GroundTruth, NoiseStats, ObjectRelation, TrueAction, TrueBox, TrueObject,
    TrueRelation,
};

/// Checks a timing section: every duration in [0, 600] s, every speed > 0 px/s, the
/// variability in [0, 0.5]; the first fault is reported, in that order.
pub(crate) fn check_timing(
    durations: &[(&str, f64)],
    speeds: &[(&str, f64)],
    variability: f64,
) -> Result<(), SimError> {
    for &(n, x) in durations {
        if !(x.is_finite() && (0.0..=600.0).contains(&x)) {
            return Err(SimError::Config(format!(
                "timing.{n} = {x}: must be in [0, 600] s"
            )));
        }
    }
    for &(n, x) in speeds {
        if !(x.is_finite() && x > 0.0) {
            return Err(SimError::Config(format!(
                "timing.{n} = {x}: must be > 0 px/s"
            )));
        }
    }
    if !(0.0..=0.5).contains(&variability) {
        return Err(SimError::Config(format!(
            "timing.variability = {variability}: must be in [0, 0.5]"
        )));
    }
    Ok(())
}

/// The position of `name` (trimmed, any case) in `list`.
pub(crate) fn index_of(list: &[&str], name: &str) -> Option<usize> {
    let n = name.trim().to_ascii_lowercase();
    list.iter().position(|x| *x == n)
}

/// The movable object `name` of task `index`, as a position in `objects`.
pub(crate) fn task_object(index: usize, name: &str, objects: &[&str]) -> Result<usize, SimError> {
    index_of(objects, name).ok_or_else(|| SimError::UnknownObject {
        index,
        object: name.to_owned(),
        expected: objects.join(", "),
    })
}

/// `n` random pick-and-places of the objects starting at `at`: a uniform object,
/// then a uniform target among `targets` other than the object's current place and
/// holding fewer than `cap` other objects (`fallback` if none). `at` follows the
/// moves.
pub(crate) fn random_moves<P: Copy + PartialEq>(
    rng: &mut SimRng,
    n: usize,
    at: &mut [P],
    targets: &[P],
    fallback: P,
    cap: usize,
) -> Vec<(usize, P)> {
    (0..n)
        .map(|_| {
            let o = rng.below(at.len() as u64) as usize;
            let free: Vec<P> = targets
                .iter()
                .copied()
                .filter(|&p| p != at[o] && others_at(at, o, p) < cap)
                .collect();
            let target = *rng.pick(&free).unwrap_or(&fallback);
            at[o] = target;
            (o, target)
        })
        .collect()
}

/// How many objects other than `o` are at `p`.
pub(crate) fn others_at<P: PartialEq>(at: &[P], o: usize, p: P) -> usize {
    at.iter()
        .enumerate()
        .filter(|&(q, x)| q != o && *x == p)
        .count()
}

/// The first of the three slots of place `target` that no other object than `o`
/// occupies (`place[q]`, `slot[q]`: where object `q` is); 0 when all are taken.
pub(crate) fn free_slot<P: PartialEq>(o: usize, target: &P, place: &[P], slot: &[usize]) -> usize {
    (0..3)
        .find(|&s| !(0..place.len()).any(|q| q != o && place[q] == *target && slot[q] == s))
        .unwrap_or(0)
}

/// A box of size `(w, h)` centred at `c`, rounded to 0.01 px.
pub(crate) fn centered(c: Pt, (w, h): (f64, f64)) -> BBox {
    crate::round_box(BBox::new(
        c.0 - w / 2.0,
        c.1 - h / 2.0,
        c.0 + w / 2.0,
        c.1 + h / 2.0,
    ))
}

/// Builds the frame-by-frame scene: `cur` is the scene now, `snaps` one copy per
/// frame so far. Durations and speeds are varied by a random factor in
/// `[1 - var, 1 + var]` (a human is not a metronome).
pub(crate) struct Script<S> {
    pub fps: f64,
    pub var: f64,
    pub rng: SimRng,
    pub cur: S,
    pub snaps: Vec<S>,
}

impl<S: Copy> Script<S> {
    /// A script at `start`, no frame yet.
    pub fn new(fps: f64, var: f64, rng: SimRng, start: S) -> Self {
        Self {
            fps,
            var,
            rng,
            cur: start,
            snaps: Vec::new(),
        }
    }

    /// `x` scaled by a random factor in `[1 - var, 1 + var]`.
    pub fn vary(&mut self, x: f64) -> f64 {
        x * (1.0 + self.var * self.rng.uniform(-1.0, 1.0))
    }

    /// Keeps the scene still for about `secs`.
    pub fn hold(&mut self, secs: f64) {
        let n = (self.vary(secs) * self.fps).round() as usize;
        for _ in 0..n {
            self.snaps.push(self.cur);
        }
    }

    /// The still time after pick-and-place `k` of `n`: a rest, or the end idle after
    /// the last one.
    pub fn pause_after(&mut self, k: usize, n: usize, rest_s: f64, end_idle_s: f64) {
        self.hold(if k + 1 == n { end_idle_s } else { rest_s });
    }

    /// The number of frames so far, which is the index of the next one.
    pub fn frame(&self) -> u64 {
        self.snaps.len() as u64
    }
}

/// The truth of frame `f`: the noiseless box of each true object (`ids[i]` at
/// `boxes[i]`) and the true relations, sorted.
pub(crate) fn frame_truth(
    f: usize,
    ids: &[NodeId],
    boxes: &[BBox],
    mut relations: Vec<TrueRelation>,
) -> FrameTruth {
    relations.sort();
    FrameTruth {
        frame: f as u64,
        boxes: ids
            .iter()
            .zip(boxes)
            .map(|(&id, b)| TrueBox {
                id,
                bbox: b.to_array(),
            })
            .collect(),
        relations,
    }
}

/// What the simulated detector sees: true object `i` of class `classes[i]` at
/// `boxes[i]`, `held(i)` when it is in an agent's hand.
pub(crate) fn det_boxes(
    classes: &[ClassId],
    boxes: &[BBox],
    held: impl Fn(usize) -> bool,
) -> Vec<DetBox> {
    classes
        .iter()
        .zip(boxes)
        .enumerate()
        .map(|(i, (&class, &bbox))| DetBox {
            class,
            bbox,
            held: held(i),
        })
        .collect()
}

/// A true object of the scene.
pub(crate) fn true_object(id: NodeId, class: &str, agent: bool, movable: bool) -> TrueObject {
    TrueObject {
        id,
        class: class.into(),
        agent,
        movable,
    }
}

/// One grasp-to-release span of the motion script.
pub(crate) struct Span<P> {
    /// Index of the moved object among the scenario's movables.
    pub object: usize,
    pub from: P,
    pub to: P,
    pub grasp: u64,
    pub release: u64,
}

/// The true pick-and-place `index`: `agent` holds `object` from `grasp` to `release`,
/// the object's relation changes from `from` to `to`. Its holding episode is the run
/// of `<agent, trigger, object>` in `frames` around frame `at`, or grasp..release
/// when that relation does not hold at `at`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn true_action(
    index: usize,
    (agent, agent_class): (NodeId, &str),
    (object, object_class): (NodeId, &str),
    trigger: &str,
    [grasp, release]: [u64; 2],
    at: usize,
    frames: &[FrameTruth],
    from: ObjectRelation,
    to: ObjectRelation,
) -> TrueAction {
    let rel = TrueRelation {
        subject: agent,
        predicate: trigger.to_owned(),
        object,
        layer: Layer::Functional,
    };
    let holding = run_around(frames, &rel, at).unwrap_or([grasp, release]);
    let mut a = TrueAction {
        index,
        agent,
        agent_class: agent_class.into(),
        object,
        object_class: object_class.into(),
        trigger: trigger.into(),
        grasp_frame: grasp,
        release_frame: release,
        holding,
        pre: vec![from.clone()],
        add: vec![to],
        del: vec![from],
        description: String::new(),
    };
    describe(&mut a);
    a
}

/// The parts of a generated demonstration that are not per frame.
pub(crate) struct Finish<'a> {
    pub scenario: &'a str,
    pub seed: u64,
    pub fps: f64,
    pub image: (f64, f64),
    /// The predicate names of the header (empty when a QSR source makes relations).
    pub predicates: Vec<String>,
    pub agent_class: &'a str,
    pub objects: Vec<TrueObject>,
    pub actions: Vec<TrueAction>,
    pub noise: NoiseStats,
}

impl Finish<'_> {
    /// The demonstration: the native header, the frames and their ground truth.
    pub fn demo(self, vocab: Vocab, frames: Vec<Frame>, truth_frames: Vec<FrameTruth>) -> Demo {
        let header = Header {
            source: Some(format!("grasp-sim {}", self.scenario)),
            fps: Some(self.fps),
            classes: vocab.classes.names().to_vec(),
            predicates: self.predicates,
            agent_classes: Some(vec![self.agent_class.into()]),
            label_base: None,
            image_size: None,
        };
        let truth = GroundTruth {
            scenario: self.scenario.into(),
            seed: self.seed,
            fps: self.fps,
            image_size: [self.image.0, self.image.1],
            objects: self.objects,
            actions: self.actions,
            frames: truth_frames,
            noise: self.noise,
        };
        Demo {
            header,
            vocab,
            frames,
            truth,
        }
    }
}
