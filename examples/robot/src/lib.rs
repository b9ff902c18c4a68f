//! A toy robot behind [`grasp_orchestrator::Environment`], written with `grasp-orchestrator` as its
//! only grasp dependency: everything it names comes from `grasp_orchestrator`.
//!
//! The robot is a one-dimensional table seen by a camera from the front: a hand that
//! moves along it, a knife and a plate. Its perception is scripted: each control
//! step it reports the true boxes (in pixels) with track ids, no relations; the
//! orchestrator's live scene graph derives `left_of`, `right_of` and `holding`
//! from the boxes (QSR, with the plate as the reference), as for the simulated
//! dinner table. An open hand hovers above the table; a closed hand is lowered onto
//! it, so its box overlaps what it holds.
//!
//! A row of an action chunk is `[x, grip]`: the hand moves towards `x` (0 to 1 along
//! the table) by at most [`SPEED`] a step, and once there closes (grip > 0.5) or
//! opens. A hand that closes on the knife carries it; one that opens leaves it.

#![warn(missing_docs)]

use grasp_orchestrator::{
    Atom, BBox, Environment, Frame, NdArray, Object, ObjectKind, ObjectRecord, Observation,
    SkillTarget, TaskAction, Value, Vocab,
};

/// Control steps per second.
pub const FPS: f64 = 30.0;
/// How far the hand moves in one control step (table units).
pub const SPEED: f64 = 0.05;
/// Where the plate stands.
pub const PLATE_X: f64 = 0.5;
/// Where the knife starts: right of the plate.
pub const KNIFE_START: f64 = 0.9;

/// Track ids of the hand, the knife and the plate.
const HAND: u64 = 1;
const KNIFE: u64 = 2;
const PLATE: u64 = 3;

/// The table's x (0 to 1) in pixels.
fn px(x: f64) -> f64 {
    40.0 + 400.0 * x
}

/// The toy table and its robot.
pub struct ToyTable {
    vocab: Vocab,
    hand: f64,
    closed: bool,
    knife: f64,
    carried: bool,
    frame: u64,
    /// The skills the orchestrator started, with their targets' node ids (what a
    /// log of the robot would show).
    pub log: Vec<String>,
}

impl Default for ToyTable {
    fn default() -> Self {
        Self::new()
    }
}

impl ToyTable {
    /// The hand open above the plate, the knife right of it.
    pub fn new() -> Self {
        let mut vocab = Vocab::default();
        for c in ["hand", "knife", "plate"] {
            vocab.classes.intern(c);
        }
        ToyTable {
            vocab,
            hand: PLATE_X,
            closed: false,
            knife: KNIFE_START,
            carried: false,
            frame: 0,
            log: Vec::new(),
        }
    }

    /// Where the knife is (table units).
    pub fn knife(&self) -> f64 {
        self.knife
    }

    /// Whether the hand holds the knife.
    pub fn holds_knife(&self) -> bool {
        self.carried
    }

    /// One control step: move towards `x`, then grip or release once there.
    fn step(&mut self, x: f64, grip: bool) -> Frame {
        let d = x - self.hand;
        self.hand = if d.abs() <= SPEED {
            x
        } else {
            self.hand + SPEED * d.signum()
        };
        if self.carried {
            self.knife = self.hand;
        }
        if self.hand == x && grip != self.closed {
            self.closed = grip;
            self.carried = grip && (self.knife - self.hand).abs() < SPEED;
        }
        self.perceive()
    }

    /// What the camera's detector reports now: true boxes, ids, no relations.
    fn perceive(&mut self) -> Frame {
        let class = |name: &str| self.vocab.classes.get(name).expect("interned in new");
        let (hx, kx, plx) = (px(self.hand), px(self.knife), px(PLATE_X));
        // The hand hovers at y 100-140, or is lowered onto the table to grip.
        let hand_y = if self.closed { 190.0 } else { 100.0 };
        let object = |id, class, bbox| Object {
            id: Some(id),
            class,
            bbox,
            score: 0.95,
        };
        let f = Frame {
            index: self.frame,
            t: self.frame as f64 / FPS,
            objects: vec![
                object(
                    HAND,
                    class("hand"),
                    BBox::new(hx - 20.0, hand_y, hx + 20.0, hand_y + 40.0),
                ),
                object(
                    KNIFE,
                    class("knife"),
                    BBox::new(kx - 10.0, 200.0, kx + 10.0, 260.0),
                ),
                object(
                    PLATE,
                    class("plate"),
                    BBox::new(plx - 60.0, 200.0, plx + 60.0, 260.0),
                ),
            ],
            relations: Vec::new(),
        };
        self.frame += 1;
        f
    }

    /// A 4 x 12 camera image of the table (grey, the objects' columns lit), as an
    /// openpi policy would get it.
    fn image(&self) -> NdArray {
        let (w, h) = (12usize, 4usize);
        let col = |x: f64| ((x * (w - 1) as f64).round() as usize).min(w - 1);
        let mut px = vec![64u8; h * w * 3];
        for (x, rgb) in [
            (PLATE_X, [255, 255, 255]),
            (self.knife, [200, 200, 0]),
            (self.hand, [200, 0, 0]),
        ] {
            for row in 0..h {
                let i = (row * w + col(x)) * 3;
                px[i..i + 3].copy_from_slice(&rgb);
            }
        }
        NdArray::from_slice(vec![h, w, 3], &px).expect("h * w * 3 bytes")
    }
}

impl Environment for ToyTable {
    fn observe(&mut self) -> Observation {
        Observation {
            state: vec![self.hand as f32, if self.closed { 1.0 } else { 0.0 }],
            images: vec![("observation/image".into(), self.image())],
            extra: vec![("robot".into(), Value::from("toy table"))],
        }
    }

    fn act(&mut self, rows: &[Vec<f32>]) -> Vec<Frame> {
        rows.iter()
            .map(|r| {
                let x = r
                    .first()
                    .map_or(self.hand, |&x| f64::from(x).clamp(0.0, 1.0));
                let grip = r.get(1).map_or(self.closed, |&g| g > 0.5);
                self.step(x, grip)
            })
            .collect()
    }

    fn hold(&mut self, frames: usize) -> Vec<Frame> {
        (0..frames)
            .map(|_| self.step(self.hand, self.closed))
            .collect()
    }

    fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    fn fps(&self) -> f64 {
        FPS
    }

    fn skill_target(&mut self, target: &SkillTarget) {
        self.log.push(format!(
            "{} on {} (node {})",
            target.skill, target.name, target.node
        ));
    }
}

/// The task this table was shown: the hand moved the knife from right of the plate
/// to its left (what `grasp learn` would report, in its object names).
pub fn demonstrated_task() -> Vec<TaskAction> {
    let at = |p: &str| Atom::binary(p, "knife_2", "plate_3");
    let rec = |id, class: &str, kind| ObjectRecord::new(id, class, kind);
    vec![TaskAction {
        trigger: Atom::binary("holding", "hand_1", "knife_2"),
        pre: vec![at("right_of")],
        add: vec![at("left_of")],
        del: vec![at("right_of")],
        objects: [
            ("hand_1".into(), rec(HAND, "hand", ObjectKind::Agent)),
            ("knife_2".into(), rec(KNIFE, "knife", ObjectKind::Movable)),
            ("plate_3".into(), rec(PLATE, "plate", ObjectKind::Static)),
        ]
        .into_iter()
        .collect(),
    }]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closing_hand_carries_the_knife_and_an_opening_one_leaves_it() {
        let mut t = ToyTable::new();
        // to the knife, closing there
        let f = t.act(&vec![vec![0.9, 1.0]; 10]);
        assert_eq!(f.len(), 10);
        assert!(t.holds_knife());
        // to the left of the plate, opening there
        t.act(&vec![vec![0.1, 0.0]; 20]);
        assert!(!t.holds_knife());
        assert!((t.knife() - 0.1).abs() < 1e-6);
        // a hand that closes elsewhere holds nothing
        t.act(&vec![vec![0.5, 1.0]; 10]);
        assert!(!t.holds_knife());
        let last = t.hold(1).remove(0);
        assert_eq!(last.index, 40);
        assert_eq!(last.objects.len(), 3);
    }
}
