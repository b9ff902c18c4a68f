//! The simulated table as a robot-side client of `grasp serve` (`grasp
//! sim-robot`): the loop a real robot runs, with the simulator's perception.
//!
//! Each request carries the robot's state, the simulator's `sim` entry (for the
//! scripted `sim` skills, as a privileged policy would read it) and, under
//! `grasp/frames`, the native frames its detector saw since the previous reply.
//! Each reply's chunk is executed row by row; an empty chunk with `grasp.hold = n`
//! means "hold still for n control steps"; `done: true` ends the task. A chunk
//! narrower than the robot's [`ACTION_DIM`] or with a non-finite value is refused
//! ([`RobotError::Protocol`]), and the robot closes its websocket when it leaves.

use crate::env::SimEnv;
use grasp_core::Frame;
use grasp_openpi::{Client, ClientConfig, ClientError, Value};
use grasp_orchestrator::Environment;
use grasp_sim::{Place, WorldConfig};

/// Columns of an action row the simulated robot takes: its state's (hand x, hand y,
/// grip, then three unused), as `grasp-lerobot robot` takes one per action key.
pub const ACTION_DIM: usize = 6;

/// Bound on the requests of one task, so that a server that never says done cannot
/// keep the robot forever (a 6-action task takes a few hundred).
pub const MAX_REQUESTS: usize = 100_000;

/// Why a served episode failed.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The server refused or failed (its error text), or the connection broke.
    #[error("grasp serve: {0}")]
    Server(#[from] ClientError),
    /// The world could not be made.
    #[error("simulator: {0}")]
    Sim(String),
    /// The server sent something the robot cannot execute.
    #[error("grasp serve sent {0}")]
    Protocol(String),
    /// [`MAX_REQUESTS`] requests without `done`.
    #[error("no `done` after {MAX_REQUESTS} requests")]
    TooLong,
}

/// One task through `grasp serve`.
#[derive(Debug, Clone)]
pub struct ServedEpisode {
    /// The `grasp` entry of the last reply (the task's results).
    pub grasp: Value,
    /// The metadata the server sent on connect.
    pub metadata: Value,
    /// Where the objects ended, by the world's true state.
    pub places: Vec<(String, Option<Place>)>,
    /// Every object where `goal` says (when given).
    pub task_success: Option<bool>,
    /// Requests sent.
    pub requests: usize,
    /// Control steps executed (holds included).
    pub steps: usize,
}

impl ServedEpisode {
    /// The finished actions' outcomes (`done`, `skipped`, `failed`), in order.
    pub fn outcomes(&self) -> Vec<String> {
        self.grasp
            .get("outcomes")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Skill runs over the task, from the final results.
    pub fn skill_calls(&self) -> usize {
        self.grasp
            .get("results")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|r| r.get("skills").and_then(Value::as_array))
                    .map(<[Value]>::len)
                    .sum()
            })
            .unwrap_or(0)
    }
}

/// Refuses a chunk the robot cannot execute, as `grasp-lerobot robot` does: rows
/// narrower than [`ACTION_DIM`], or a value that is not finite (a NaN row would leave
/// the hand where it is, silently).
fn check_chunk(dim: usize, values: &[f64]) -> Result<(), RobotError> {
    if dim < ACTION_DIM {
        return Err(RobotError::Protocol(format!(
            "actions of {dim} values, the robot takes {ACTION_DIM} (hand x, hand y, grip, then three unused)"
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(RobotError::Protocol(format!(
            "a chunk with a non-finite value: actions[{}, {}] is {}",
            i / dim,
            i % dim,
            values[i]
        )));
    }
    Ok(())
}

/// The observation the simulated robot sends: state, `sim`, the frames seen.
fn observation(env: &mut SimEnv, frames: &[Frame], first: bool) -> Value {
    let mut obs = env.observe().to_value();
    let vocab = env.vocab();
    obs.insert(
        "grasp/frames",
        Value::Array(
            frames
                .iter()
                .map(|f| {
                    Value::from(
                        grasp_core::output::frame_value(f, vocab)
                            .to_string()
                            .as_str(),
                    )
                })
                .collect(),
        ),
    );
    if first {
        obs.insert("restart", Value::Bool(true));
    }
    obs
}

/// Drives one task on a fresh table (objects in their loading slots, detector
/// noise seeded by `seed`) through `grasp serve` at `url`, and compares the end
/// with `goal` when given.
///
/// # Errors
///
/// [`RobotError::Server`] when `grasp serve` refuses, fails or goes away,
/// [`RobotError::Protocol`] for a reply the robot cannot execute (a non-finite or narrow
/// chunk), [`RobotError::TooLong`] without `done`, [`RobotError::Sim`] when the table
/// cannot be made.
pub async fn drive(
    url: &str,
    api_key: Option<String>,
    world: WorldConfig,
    seed: u64,
    goal: Option<[Place; 3]>,
) -> Result<ServedEpisode, RobotError> {
    let objects: Vec<String> = grasp_sim::dinner::OBJECTS
        .iter()
        .map(|o| o.to_string())
        .collect();
    let goal: Option<Vec<(String, Place)>> = goal.map(|g| objects.iter().cloned().zip(g).collect());
    drive_on(url, api_key, world, seed, &objects, goal.as_deref()).await
}

/// [`drive`] on a table with the movable objects `objects` (two knives, say), in
/// their loading slots; `goal` is `(class, end place)` in the table's order
/// ([`crate::episode::final_places_of`]), objects of one class being
/// interchangeable ([`crate::episode::same_ends`]).
///
/// # Errors
///
/// Those of [`drive`], and [`RobotError::Sim`] when the table cannot be made.
pub async fn drive_on(
    url: &str,
    api_key: Option<String>,
    world: WorldConfig,
    seed: u64,
    objects: &[String],
    goal: Option<&[(String, Place)]>,
) -> Result<ServedEpisode, RobotError> {
    let mut env = SimEnv::with_objects(world, seed, objects, &vec![Place::Loading; objects.len()])
        .map_err(|e| RobotError::Sim(e.to_string()))?;
    let mut client = Client::connect(
        url,
        ClientConfig {
            api_key,
            ..ClientConfig::default()
        },
    )
    .await?;
    let r = run_task(&mut client, &mut env, goal).await;
    // A websocket close at the end, whatever the outcome: the server logs a robot
    // that left, not a connection reset.
    client.close().await;
    r
}

/// The request loop of [`drive_on`] on a connected client.
async fn run_task(
    client: &mut Client,
    env: &mut SimEnv,
    goal: Option<&[(String, Place)]>,
) -> Result<ServedEpisode, RobotError> {
    let metadata = client.metadata().clone();
    let mut frames = env.hold(1);
    let mut steps = 1;
    for requests in 1..=MAX_REQUESTS {
        let obs = observation(env, &frames, requests == 1);
        let reply = client.infer(&obs).await?;
        let grasp = reply.rest.get("grasp").cloned().unwrap_or(Value::Nil);
        if reply.done {
            let places = env.world.places();
            let task_success = goal.map(|g| crate::episode::same_ends(&places, g));
            return Ok(ServedEpisode {
                grasp,
                metadata,
                places,
                task_success,
                requests,
                steps,
            });
        }
        let shape = reply.actions.shape().to_vec();
        let values = reply
            .actions
            .to_f64_vec()
            .ok_or_else(|| RobotError::Protocol("a non-numeric action chunk".into()))?;
        let rows: Vec<Vec<f32>> = match shape.as_slice() {
            [h, d] if *h > 0 && *d > 0 => {
                check_chunk(*d, &values)?;
                values
                    .chunks(*d)
                    .map(|r| r.iter().map(|&x| x as f32).collect())
                    .collect()
            }
            [_, _] => Vec::new(),
            s => {
                return Err(RobotError::Protocol(format!(
                    "an action chunk of shape {s:?}, not [horizon, dim]"
                )))
            }
        };
        frames = if rows.is_empty() {
            let n = grasp
                .get("hold")
                .and_then(Value::as_i64)
                .unwrap_or(1)
                .clamp(1, 10_000) as usize;
            env.hold(n)
        } else {
            env.act(&rows)
        };
        steps += frames.len();
    }
    Err(RobotError::TooLong)
}
