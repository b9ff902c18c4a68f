//! The simulated dinner table as a robot: [`SimEnv`] behind the orchestrator's
//! [`Environment`] trait, and the audit of which true object each action acted on.

use grasp_core::{Frame, Vocab};
use grasp_openpi::Value;
use grasp_orchestrator::{Environment, Observation, SkillTarget};
use grasp_sim::{Place, SimView, World, WorldConfig};
use std::collections::{BTreeMap, BTreeSet};

/// A bound instance farther than this from every true object of its class marks
/// none of them (pixels between box centres; objects lie 45 px apart or more).
const MEANT_RADIUS_PX: f64 = 30.0;

/// The simulated dinner table behind [`Environment`]. Its observation carries the
/// world's true state under `sim` for the bank's `sim` backend (a privileged,
/// scripted policy); real policies ignore it.
pub struct SimEnv {
    /// The simulated world: its true state scores a run, never steers it.
    pub world: World,
    last: Vec<f32>,
    /// Which true object each action meant and grasped.
    pub audit: InstanceAudit,
}

/// Counts the actions executed on the wrong instance, from the truth the simulator
/// has. The instance an action means is the true object of the bound node's class
/// nearest the box the orchestrator sent ([`SkillTarget`]). An action is on the wrong
/// instance when the hand closes on another true object during one of its skills
/// (a skill that starts with the hand holding is not checked again),
/// when no true object of the class is at that box, or (`names`, for learned
/// actions) when an object name of the run moves from one true object to another, or
/// two names share one.
#[derive(Debug, Clone, Default)]
pub struct InstanceAudit {
    /// Check that each object name keeps one true object (off in goal mode, whose
    /// names are live nodes and may change with tracking).
    pub names: bool,
    by_name: BTreeMap<String, usize>,
    current: Option<(usize, Option<usize>)>,
    targeted: BTreeSet<usize>,
    wrong: BTreeSet<usize>,
}

impl InstanceAudit {
    /// Actions (by index) a skill was run for with a target.
    pub fn targeted(&self) -> usize {
        self.targeted.len()
    }

    /// Actions (by index) executed, in part or whole, on the wrong instance.
    pub fn wrong(&self) -> usize {
        self.wrong.len()
    }

    /// The indexes of those actions.
    pub fn wrong_actions(&self) -> Vec<usize> {
        self.wrong.iter().copied().collect()
    }

    fn target(&mut self, world: &World, t: &SkillTarget) {
        if let Some(h) = world.held_index() {
            // A skill that starts holding (a place) grasps nothing: the pick that
            // took the object was checked.
            self.current = Some((t.action, Some(h)));
            return;
        }
        let c = ((t.bbox[0] + t.bbox[2]) / 2.0, (t.bbox[1] + t.bbox[3]) / 2.0);
        let meant = world
            .objects()
            .iter()
            .zip(world.centres())
            .enumerate()
            .filter(|(_, (class, _))| **class == t.class)
            .map(|(i, (_, p))| (i, (p.0 - c.0).hypot(p.1 - c.1)))
            .filter(|&(_, d)| d <= MEANT_RADIUS_PX)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i);
        self.targeted.insert(t.action);
        self.current = Some((t.action, meant));
        let Some(m) = meant else {
            self.wrong.insert(t.action);
            return;
        };
        if !self.names {
            return;
        }
        match self.by_name.get(&t.name) {
            Some(&j) if j != m => {
                self.wrong.insert(t.action);
            }
            Some(_) => {}
            None => {
                if self.by_name.values().any(|&j| j == m) {
                    self.wrong.insert(t.action);
                } else {
                    self.by_name.insert(t.name.clone(), m);
                }
            }
        }
    }

    fn grasped(&mut self, object: usize) {
        if let Some((action, meant)) = self.current {
            if meant != Some(object) {
                self.wrong.insert(action);
            }
        }
    }
}

impl SimEnv {
    /// A fresh world with fork, knife and spoon at `start`.
    ///
    /// # Errors
    ///
    /// Those of [`World::new`].
    pub fn new(
        cfg: WorldConfig,
        seed: u64,
        start: [Place; 3],
    ) -> Result<Self, grasp_sim::SimError> {
        Ok(Self::of(World::new(cfg, seed, start)?))
    }

    /// A fresh world with the movable objects `objects` (two knives, say), object
    /// `i` at `start[i]` ([`World::with_objects`]).
    ///
    /// # Errors
    ///
    /// Those of [`World::with_objects`]: a bad object list or a `start` of another length.
    pub fn with_objects(
        cfg: WorldConfig,
        seed: u64,
        objects: &[String],
        start: &[Place],
    ) -> Result<Self, grasp_sim::SimError> {
        Ok(Self::of(World::with_objects(cfg, seed, objects, start)?))
    }

    fn of(world: World) -> Self {
        let last = world.state().to_vec();
        Self {
            world,
            last,
            audit: InstanceAudit {
                names: true,
                ..InstanceAudit::default()
            },
        }
    }

    fn step(&mut self, row: &[f32]) -> Frame {
        let before = self.world.held_index();
        let f = self.world.step(row);
        if let (None, Some(o)) = (before, self.world.held_index()) {
            self.audit.grasped(o);
        }
        f
    }
}

/// The `sim` entry of an observation: hand, grip, held object, object centres.
pub fn view_to_value(v: &SimView) -> Value {
    let pt = |p: (f64, f64)| Value::Array(vec![Value::from(p.0), Value::from(p.1)]);
    Value::map([
        ("hand", pt(v.hand)),
        ("grip", Value::Bool(v.grip)),
        ("held", v.held.as_deref().map_or(Value::Nil, Value::from)),
        (
            "objects",
            Value::map(v.objects.iter().map(|(c, p)| (c.clone(), pt(*p)))),
        ),
        (
            "held_index",
            v.held_index.map_or(Value::Nil, |i| Value::UInt(i as u64)),
        ),
    ])
}

/// The inverse of [`view_to_value`].
pub fn view_from_value(v: &Value) -> Option<SimView> {
    let pt = |v: &Value| -> Option<(f64, f64)> {
        let a = v.as_array()?;
        Some((a.first()?.as_f64()?, a.get(1)?.as_f64()?))
    };
    let objects = v
        .get("objects")?
        .as_map()?
        .iter()
        .map(|(k, p)| Some((k.as_str()?.to_owned(), pt(p)?)))
        .collect::<Option<Vec<_>>>()?;
    Some(SimView {
        hand: pt(v.get("hand")?)?,
        grip: v.get("grip")?.as_bool()?,
        held: v.get("held").and_then(Value::as_str).map(str::to_owned),
        objects,
        held_index: v
            .get("held_index")
            .and_then(Value::as_f64)
            .filter(|i| i.fract() == 0.0 && (0.0..1e6).contains(i))
            .map(|i| i as usize),
    })
}

impl Environment for SimEnv {
    fn observe(&mut self) -> Observation {
        Observation {
            state: self.world.state().to_vec(),
            images: Vec::new(),
            extra: vec![("sim".into(), view_to_value(&self.world.view()))],
        }
    }

    fn act(&mut self, rows: &[Vec<f32>]) -> Vec<Frame> {
        rows.iter()
            .map(|r| {
                self.last = r.clone();
                self.step(r)
            })
            .collect()
    }

    fn hold(&mut self, frames: usize) -> Vec<Frame> {
        let s = self.world.state();
        let row = vec![s[0], s[1], s[2], 0.0, 0.0, 0.0];
        (0..frames).map(|_| self.step(&row)).collect()
    }

    fn skill_target(&mut self, target: &SkillTarget) {
        self.audit.target(&self.world, target);
    }

    fn vocab(&self) -> &Vocab {
        self.world.vocab()
    }

    fn fps(&self) -> f64 {
        self.world.fps()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_sim::skills::{plan_at, SkillKind};
    use grasp_sim::NoiseConfig;

    fn env() -> SimEnv {
        let objects: Vec<String> = ["fork", "knife", "knife", "spoon"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let cfg = WorldConfig {
            noise: NoiseConfig::none(),
            ..WorldConfig::default()
        };
        SimEnv::with_objects(cfg, 0, &objects, &[Place::Loading; 4]).unwrap()
    }

    fn target(env: &SimEnv, action: usize, name: &str, object: usize) -> SkillTarget {
        let c = env.world.centres()[object];
        SkillTarget {
            action,
            skill: "pick_knife".into(),
            name: name.into(),
            class: "knife".into(),
            node: 9,
            bbox: [c.0 - 12.0, c.1 - 52.0, c.0 + 12.0, c.1 + 52.0],
            params: Vec::new(),
        }
    }

    fn pick(env: &mut SimEnv, object: usize) {
        let c = env.world.centres()[object];
        let rows = plan_at(
            &SkillKind::Pick("knife".into()),
            &env.world.view(),
            Some(c),
            true,
        );
        let rows: Vec<Vec<f32>> = rows.iter().map(|r| r.to_vec()).collect();
        env.act(&rows);
    }

    #[test]
    fn the_audit_counts_picks_of_another_instance() {
        let mut e = env();
        let t = target(&e, 0, "knife_4", 1);
        e.skill_target(&t);
        pick(&mut e, 2); // the other knife
        assert_eq!(e.world.held_index(), Some(2));
        assert_eq!((e.audit.wrong(), e.audit.targeted()), (1, 1));

        let mut e = env();
        let t = target(&e, 0, "knife_4", 1);
        e.skill_target(&t);
        pick(&mut e, 1);
        assert_eq!((e.audit.wrong(), e.audit.targeted()), (0, 1));
        // a skill that starts holding (a place) is not checked again
        let t = target(&e, 1, "knife_7", 2);
        e.skill_target(&t);
        assert_eq!(e.audit.wrong(), 0);
        let s = e.world.state();
        e.act(&[vec![s[0], s[1], 0.0, 0.0, 0.0, 0.0]]); // let go
                                                        // a second name on the same true knife is the wrong instance
        let t = target(&e, 1, "knife_7", 1);
        e.skill_target(&t);
        assert_eq!(e.audit.wrong(), 1);
        // the first name on the other knife too
        let t = target(&e, 2, "knife_4", 2);
        e.skill_target(&t);
        assert_eq!(e.audit.wrong(), 2);
        // a box where no knife is
        let mut t = target(&e, 3, "knife_9", 0);
        t.bbox = [600.0, 20.0, 620.0, 40.0];
        e.skill_target(&t);
        assert_eq!((e.audit.wrong(), e.audit.targeted()), (3, 4));
    }
}
