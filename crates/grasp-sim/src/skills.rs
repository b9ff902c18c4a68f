//! Scripted skill policies for the simulated tabletop, standing in for the policy
//! bank's VLA policies (paper III-D), with the paper's outcome model (Table III:
//! pick knife 0.8, fork 0.6, spoon 0.7; place 1.0).
//!
//! The skills are the paper's six: `pick_fork`, `pick_knife`, `pick_spoon`,
//! `place_left`, `place_right`, `place_inside`. A policy sees the world's true state
//! ([`SimView`]) when the skill starts and plans the whole motion: approach, grasp or
//! release, retreat. Whether the skill works is drawn once from the outcome model; a
//! failing pick closes the gripper beside the object, a failing place lets go in the
//! hand's travel lane, in the slot's column but short of it, so the failure shows in
//! the scene, where the orchestrator must notice it on its continuous scene graph.
//! The bank backend that serves these skills lives in the crate `grasp-sim-robot`.

use crate::dinner::{Place, IMAGE, INSIDE_X, LEFT_X, OBJECTS, REST, RIGHT_X, ROW_Y};
use crate::rng::SimRng;
use crate::traj::Pt;
use crate::world::{SimView, LANE};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Success probability per skill name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutcomeModel {
    /// Probability in [0, 1] that a call of the skill works, by skill name; a skill
    /// not listed always works.
    pub success: BTreeMap<String, f64>,
}

impl Default for OutcomeModel {
    /// The paper's Table III (SmolVLA policies on the real robot, 10 runs each).
    fn default() -> Self {
        let success = [
            ("pick_knife", 0.8),
            ("pick_fork", 0.6),
            ("pick_spoon", 0.7),
            ("place_left", 1.0),
            ("place_right", 1.0),
            ("place_inside", 1.0),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect();
        Self { success }
    }
}

impl OutcomeModel {
    /// Every skill always works.
    pub fn perfect() -> Self {
        let mut m = Self::default();
        m.success.values_mut().for_each(|v| *v = 1.0);
        m
    }

    /// The success probability of `skill` (1 for a skill the model does not list).
    pub fn probability(&self, skill: &str) -> f64 {
        self.success.get(skill).copied().unwrap_or(1.0)
    }
}

/// What a sim skill does.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SkillKind {
    /// Pick the object of this class.
    Pick(String),
    /// Place the held object there.
    Place(Place),
}

/// `pick_<object>` or `place_<left|right|inside>`.
pub fn skill_kind(name: &str) -> Option<SkillKind> {
    if let Some(o) = name.strip_prefix("pick_") {
        return OBJECTS.contains(&o).then(|| SkillKind::Pick(o.to_owned()));
    }
    let p = Place::parse(name.strip_prefix("place_")?)?;
    (p != Place::Loading).then_some(SkillKind::Place(p))
}

const SPEED: f64 = 6.0;
const DWELL: usize = 8;
/// How far beside the object a failing pick closes the gripper.
const MISS_PX: f64 = 25.0;

/// How far outside the image a coordinate of a [`SimView`] may lie and still be on
/// the table (a held object hangs off the hand, which the world keeps in the image).
pub const TABLE_MARGIN_PX: f64 = 32.0;

/// Most rows of one straight move: the table's diagonal at the skills' speed, so
/// that no view, however wrong, makes a plan longer than [`MAX_PLAN_ROWS`].
const MAX_MOVE_ROWS: usize = 160;

/// Most rows of one skill's motion plan (six moves and three dwells).
pub const MAX_PLAN_ROWS: usize = 6 * MAX_MOVE_ROWS + 3 * DWELL;

/// A coordinate of a [`SimView`] that is not on the table ([`check_view`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{field}: {axis} = {} is off the table ({axis} from {lo} to {hi} px: the {w}x{h} image and a {margin} px margin)",
    number_text(*value),
    lo = -TABLE_MARGIN_PX,
    w = IMAGE.0,
    h = IMAGE.1,
    margin = TABLE_MARGIN_PX
)]
pub struct OffTable {
    /// The view's field, as the `sim` entry of an observation names it
    /// (`sim.hand`, `sim.objects.knife`).
    pub field: String,
    /// `x` or `y`.
    pub axis: char,
    /// The coordinate.
    pub value: f64,
    /// Its bound (the image's width or height plus the margin).
    pub hi: f64,
}

/// A number for a message as the bank writes its bounds: as written for everyday
/// sizes, in exponent form (`1e15`) for huge or tiny ones, never hundreds of digits.
fn number_text(x: f64) -> String {
    if x != 0.0 && !(1e-6..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Checks that every coordinate of `view` (hand and objects) is a finite number on
/// the table: the image extended by [`TABLE_MARGIN_PX`]. A skill plans its motion
/// from these, so a view off the table would make a plan of any length.
///
/// # Errors
/// The first coordinate off the table, named as in the observation's `sim` entry.
pub fn check_view(view: &SimView) -> Result<(), OffTable> {
    let point = |field: String, p: Pt| -> Result<(), OffTable> {
        for (axis, value, size) in [('x', p.0, IMAGE.0), ('y', p.1, IMAGE.1)] {
            let hi = size + TABLE_MARGIN_PX;
            if !(-TABLE_MARGIN_PX..=hi).contains(&value) {
                return Err(OffTable {
                    field,
                    axis,
                    value,
                    hi,
                });
            }
        }
        Ok(())
    };
    point("sim.hand".into(), view.hand)?;
    for (class, p) in &view.objects {
        point(format!("sim.objects.{class}"), *p)?;
    }
    Ok(())
}

fn go(rows: &mut Vec<[f32; 6]>, from: &mut Pt, to: Pt, grip: bool) {
    let d = (to.0 - from.0).hypot(to.1 - from.1);
    // A view off the table (1e15, infinity) stops at the bound, not at usize::MAX.
    let n = (d / SPEED).ceil().max(1.0).min(MAX_MOVE_ROWS as f64) as usize;
    for i in 1..=n {
        let s = i as f64 / n as f64;
        rows.push([
            (from.0 + (to.0 - from.0) * s) as f32,
            (from.1 + (to.1 - from.1) * s) as f32,
            if grip { 1.0 } else { 0.0 },
            0.0,
            0.0,
            0.0,
        ]);
    }
    *from = to;
}

fn dwell(rows: &mut Vec<[f32; 6]>, at: Pt, grip: bool) {
    for _ in 0..DWELL {
        rows.push([
            at.0 as f32,
            at.1 as f32,
            if grip { 1.0 } else { 0.0 },
            0.0,
            0.0,
            0.0,
        ]);
    }
}

/// Whether object `i` of the view is the held one: by its position when the view
/// has it (two knives), else by class.
fn is_held(view: &SimView, i: usize) -> bool {
    match view.held_index {
        Some(h) => h == i,
        None => view.held.as_deref() == Some(view.objects[i].0.as_str()),
    }
}

/// The free slot of `place` nearest its first, given where the objects are.
fn free_slot(place: Place, view: &SimView) -> Pt {
    let xs = match place {
        Place::Left => LEFT_X,
        Place::Right => RIGHT_X,
        _ => INSIDE_X,
    };
    xs.iter()
        .map(|&x| (x, ROW_Y))
        .find(|s| {
            (0..view.objects.len())
                .filter(|&i| !is_held(view, i))
                .all(|i| {
                    let p = view.objects[i].1;
                    (p.0 - s.0).hypot(p.1 - s.1) > 20.0
                })
        })
        .unwrap_or((xs[0], ROW_Y))
}

/// The object a pick of `class` goes for: the one of that class nearest `target`
/// (the centre of the box the orchestrator bound the action to), else the first of
/// that class.
fn pick_target(view: &SimView, class: &str, target: Option<Pt>) -> Option<Pt> {
    let of_class = view.objects.iter().filter(|(c, _)| c == class);
    match target {
        Some(t) => of_class.map(|&(_, p)| p).min_by(|a, b| {
            let d = |p: &Pt| (p.0 - t.0).hypot(p.1 - t.1);
            d(a).total_cmp(&d(b))
        }),
        None => of_class.map(|&(_, p)| p).next(),
    }
}

/// The motion of a skill from `view`; `success` says whether it will work. At most
/// [`MAX_PLAN_ROWS`] rows, whatever the view (check it with [`check_view`] first: a
/// view off the table gives a plan that means nothing).
pub fn plan(kind: &SkillKind, view: &SimView, success: bool) -> Vec<[f32; 6]> {
    plan_at(kind, view, None, success)
}

/// [`plan`] for the instance at `target` (the centre of the bound instance's box):
/// with two knives on the table, a pick goes for the knife nearest it.
pub fn plan_at(
    kind: &SkillKind,
    view: &SimView,
    target: Option<Pt>,
    success: bool,
) -> Vec<[f32; 6]> {
    let mut rows = Vec::new();
    let mut at = view.hand;
    match kind {
        SkillKind::Pick(class) => {
            let Some(obj) = pick_target(view, class, target) else {
                return rows;
            };
            let target = if success {
                obj
            } else {
                (obj.0 + MISS_PX, obj.1)
            };
            let up = (at.0, LANE);
            go(&mut rows, &mut at, up, view.grip);
            go(&mut rows, &mut at, (target.0, LANE), false);
            go(&mut rows, &mut at, target, false);
            dwell(&mut rows, at, true);
            go(&mut rows, &mut at, (target.0, LANE), true);
            dwell(&mut rows, at, true);
        }
        SkillKind::Place(place) => {
            let slot = free_slot(*place, view);
            // The held object hangs off the hand's centre; bring the object, not the hand, to the slot.
            let off = (0..view.objects.len())
                .find(|&i| view.held.is_some() && is_held(view, i))
                .map_or((0.0, 0.0), |i| {
                    let p = view.objects[i].1;
                    (p.0 - view.hand.0, p.1 - view.hand.1)
                });
            let drop = (slot.0 - off.0, slot.1 - off.1);
            let up = (at.0, LANE);
            go(&mut rows, &mut at, up, view.grip);
            go(&mut rows, &mut at, (drop.0, LANE), view.grip);
            if success {
                go(&mut rows, &mut at, drop, view.grip);
            }
            dwell(&mut rows, at, false);
            let up = (at.0, LANE);
            go(&mut rows, &mut at, up, false);
            go(&mut rows, &mut at, REST, false);
            dwell(&mut rows, at, false);
        }
    }
    rows
}

/// Draws the outcome of one skill call and plans it.
pub fn run_skill(
    name: &str,
    view: &SimView,
    outcomes: &OutcomeModel,
    rng: &mut SimRng,
) -> Option<(bool, Vec<[f32; 6]>)> {
    run_skill_at(name, view, None, outcomes, rng)
}

/// [`run_skill`] on the instance at `target` ([`plan_at`]).
pub fn run_skill_at(
    name: &str,
    view: &SimView,
    target: Option<Pt>,
    outcomes: &OutcomeModel,
    rng: &mut SimRng,
) -> Option<(bool, Vec<[f32; 6]>)> {
    let kind = skill_kind(name)?;
    let ok = rng.chance(outcomes.probability(name));
    Some((ok, plan_at(&kind, view, target, ok)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{World, WorldConfig};
    use crate::NoiseConfig;

    fn world() -> World {
        World::new(
            WorldConfig {
                noise: NoiseConfig::none(),
                ..Default::default()
            },
            0,
            [Place::Loading; 3],
        )
        .unwrap()
    }

    fn exec(w: &mut World, rows: &[[f32; 6]]) {
        for r in rows {
            w.step(r);
        }
    }

    #[test]
    fn pick_then_place_moves_the_object() {
        let mut w = world();
        let rows = plan(&SkillKind::Pick("knife".into()), &w.view(), true);
        exec(&mut w, &rows);
        assert_eq!(w.view().held.as_deref(), Some("knife"));
        let rows = plan(&SkillKind::Place(Place::Right), &w.view(), true);
        exec(&mut w, &rows);
        assert_eq!(w.view().held, None);
        let places = w.places();
        assert_eq!(places[1], ("knife".to_string(), Some(Place::Right)));
        assert_eq!(places[0].1, Some(Place::Loading));
        // and a second object to the same place takes the next slot
        let rows = plan(&SkillKind::Pick("fork".into()), &w.view(), true);
        exec(&mut w, &rows);
        let rows = plan(&SkillKind::Place(Place::Right), &w.view(), true);
        exec(&mut w, &rows);
        assert_eq!(w.places()[0].1, Some(Place::Right));
        let v = w.view();
        assert!(
            (v.objects[0].1 .0 - v.objects[1].1 .0).abs() > 30.0,
            "{v:?}"
        );
    }

    #[test]
    fn failing_skills_leave_the_scene_unchanged_or_visibly_wrong() {
        let mut w = world();
        let rows = plan(&SkillKind::Pick("fork".into()), &w.view(), false);
        exec(&mut w, &rows);
        assert_eq!(w.view().held, None, "a failed pick holds nothing");
        assert_eq!(w.places()[0].1, Some(Place::Loading));
        let rows = plan(&SkillKind::Pick("fork".into()), &w.view(), true);
        exec(&mut w, &rows);
        let rows = plan(&SkillKind::Place(Place::Inside), &w.view(), false);
        exec(&mut w, &rows);
        assert_eq!(w.view().held, None);
        assert_ne!(
            w.places()[0].1,
            Some(Place::Inside),
            "a failed place drops it elsewhere"
        );
    }

    #[test]
    fn a_pick_goes_for_the_instance_at_its_target() {
        let objects: Vec<String> = ["fork", "knife", "knife", "spoon"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let mut w = World::with_objects(
            WorldConfig {
                noise: NoiseConfig::none(),
                ..Default::default()
            },
            0,
            &objects,
            &[Place::Loading; 4],
        )
        .unwrap();
        let second = w.centres()[2];
        let near = Some((second.0 + 4.0, second.1 - 3.0));
        let rows = plan_at(&SkillKind::Pick("knife".into()), &w.view(), near, true);
        exec(&mut w, &rows);
        assert_eq!(w.held_index(), Some(2));
        let rows = plan_at(&SkillKind::Place(Place::Left), &w.view(), near, true);
        exec(&mut w, &rows);
        let places = w.places();
        assert_eq!(places[2], ("knife".to_string(), Some(Place::Left)));
        assert_eq!(places[1], ("knife".to_string(), Some(Place::Loading)));
        // without a target, the first knife
        let rows = plan(&SkillKind::Pick("knife".into()), &w.view(), true);
        exec(&mut w, &rows);
        assert_eq!(w.held_index(), Some(1));
        let rows = plan(&SkillKind::Place(Place::Left), &w.view(), true);
        exec(&mut w, &rows);
        let v = w.view();
        assert_eq!(w.places()[1].1, Some(Place::Left));
        assert!(
            (v.objects[1].1 .0 - v.objects[2].1 .0).abs() > 30.0,
            "{v:?}"
        );
    }

    #[test]
    fn a_plan_from_a_view_off_the_table_is_bounded() {
        let mut far = world().view();
        for hand in [
            (1e15, 440.0),
            (f64::INFINITY, 440.0),
            (300.0, f64::NEG_INFINITY),
        ] {
            far.hand = hand;
            for kind in [
                SkillKind::Pick("knife".into()),
                SkillKind::Place(Place::Left),
            ] {
                for ok in [true, false] {
                    let rows = plan(&kind, &far, ok);
                    assert!(rows.len() <= MAX_PLAN_ROWS, "{hand:?}: {}", rows.len());
                }
            }
        }
        // Every view on the table plans below the bound: a corner to the far corner.
        let mut corner = world().view();
        corner.hand = (-TABLE_MARGIN_PX, -TABLE_MARGIN_PX);
        corner.objects[0].1 = (IMAGE.0 + TABLE_MARGIN_PX, IMAGE.1 + TABLE_MARGIN_PX);
        let rows = plan(&SkillKind::Pick("fork".into()), &corner, true);
        let d = (IMAGE.0 + 2.0 * TABLE_MARGIN_PX).hypot(IMAGE.1 + 2.0 * TABLE_MARGIN_PX);
        assert!((d / SPEED).ceil() as usize <= MAX_MOVE_ROWS, "{d}");
        assert!(rows.len() < MAX_PLAN_ROWS, "{}", rows.len());
    }

    #[test]
    fn a_view_off_the_table_is_refused() {
        let w = world();
        assert_eq!(check_view(&w.view()), Ok(()));
        let mut far = w.view();
        far.hand = (1e15, 440.0);
        let e = check_view(&far).unwrap_err();
        assert_eq!(
            e.to_string(),
            "sim.hand: x = 1e15 is off the table (x from -32 to 672 px: the 640x480 image and a 32 px margin)"
        );
        for hand in [(f64::INFINITY, 440.0), (300.0, f64::NEG_INFINITY)] {
            far.hand = hand;
            assert!(check_view(&far).is_err(), "{hand:?}");
        }
        let mut obj = w.view();
        obj.objects[1].1 .1 = 513.0;
        assert_eq!(
            check_view(&obj).unwrap_err().to_string(),
            "sim.objects.knife: y = 513 is off the table (y from -32 to 512 px: the 640x480 image and a 32 px margin)"
        );
        obj.objects[1].1 .1 = f64::NAN;
        assert_eq!(check_view(&obj).unwrap_err().value.to_string(), "NaN");
    }

    #[test]
    fn outcome_model_has_the_papers_rates() {
        let m = OutcomeModel::default();
        assert_eq!(m.probability("pick_knife"), 0.8);
        assert_eq!(m.probability("pick_fork"), 0.6);
        assert_eq!(m.probability("pick_spoon"), 0.7);
        assert_eq!(m.probability("place_left"), 1.0);
        let mut rng = SimRng::seed_from_u64(3);
        let w = world();
        let n = 4000;
        let ok = (0..n)
            .filter(|_| run_skill("pick_fork", &w.view(), &m, &mut rng).unwrap().0)
            .count();
        assert!((ok as f64 / n as f64 - 0.6).abs() < 0.03, "{ok}");
        assert!(run_skill("wave", &w.view(), &m, &mut rng).is_none());
        assert_eq!(
            skill_kind("place_left_of"),
            Some(SkillKind::Place(Place::Left))
        );
    }
}
