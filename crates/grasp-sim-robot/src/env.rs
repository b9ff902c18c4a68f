//! The simulated dinner table as a robot: [`SimEnv`] behind the orchestrator's
//! [`Environment`] trait.

use grasp_bank::Value;
use grasp_core::{Frame, Vocab};
use grasp_run::{Environment, Observation};
use grasp_sim::{Place, SimView, World, WorldConfig};

/// The simulated dinner table behind [`Environment`]. Its observation carries the
/// world's true state under `sim` for the bank's `sim` backend (a privileged,
/// scripted policy); real policies ignore it.
pub struct SimEnv {
    /// The simulated world: its true state scores a run, never steers it.
    pub world: World,
    last: Vec<f32>,
}

impl SimEnv {
    /// A fresh world with fork, knife and spoon at `start`.
    pub fn new(
        cfg: WorldConfig,
        seed: u64,
        start: [Place; 3],
    ) -> Result<Self, grasp_sim::SimError> {
        let world = World::new(cfg, seed, start)?;
        let last = world.state().to_vec();
        Ok(Self { world, last })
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
                self.world.step(r)
            })
            .collect()
    }

    fn hold(&mut self, frames: usize) -> Vec<Frame> {
        let s = self.world.state();
        let row = vec![s[0], s[1], s[2], 0.0, 0.0, 0.0];
        (0..frames).map(|_| self.world.step(&row)).collect()
    }

    fn vocab(&self) -> &Vocab {
        self.world.vocab()
    }

    fn fps(&self) -> f64 {
        self.world.fps()
    }
}
