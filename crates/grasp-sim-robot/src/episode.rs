//! One reproduction episode on the simulated tabletop: a bank with `sim` skills,
//! the world, the orchestrator, and whether the task came out right.

use crate::backend::SimBackend;
use crate::env::SimEnv;
use grasp_bank::{BackendSpec, Bank, BankError, Registry};
use grasp_openpi::{Client, ClientConfig, Server, ServerConfig, ServerHandle};
use grasp_orchestrator::goal::{run_goal_instances, GoalAtom, GoalObject, GoalResult};
use grasp_orchestrator::{Orchestrator, RunConfig, RunError, RunResult, TaskAction};
use grasp_sim::skills::OutcomeModel;
use grasp_sim::{GroundTruth, Place, WorldConfig};
use std::net::SocketAddr;
use std::sync::Arc;

/// A bank serving the dinner-table skills (shipped with the bank) with the `sim`
/// backend; with `never_done`, skills that never say done (as VLA policies), which
/// the orchestrator ends on their effects.
///
/// # Errors
///
/// [`BankError`] when the shipped registry does not read or the bank cannot be built.
pub async fn sim_bank(
    outcomes: OutcomeModel,
    seed: u64,
    never_done: bool,
) -> Result<Bank, BankError> {
    let registry = Registry::from_toml_str(grasp_bank::DINNER_SKILLS).map_err(BankError::from)?;
    let backend = SimBackend::new(outcomes, seed);
    let mut b = Bank::builder();
    for s in registry.skills() {
        let mut spec = s.clone();
        spec.backend = BackendSpec::kind("sim");
        if never_done {
            spec.backend = spec.backend.with("never_done", true);
        }
        b = b.skill(spec, backend.clone());
    }
    b.build().await
}

/// Why a sim bank's server did not start ([`serve_sim_bank`]).
#[derive(Debug, thiserror::Error)]
pub enum SimBankError {
    /// The bank could not be built.
    #[error(transparent)]
    Bank(#[from] BankError),
    /// Its server could not start.
    #[error(transparent)]
    Server(#[from] grasp_openpi::ServerError),
}

/// Starts a sim bank's server on `addr` (port 0: any free port); `never_done` as in
/// [`sim_bank`].
///
/// # Errors
///
/// [`SimBankError::Bank`] when the bank cannot be built ([`sim_bank`]),
/// [`SimBankError::Server`] when its server cannot start (the address cannot be bound,
/// or is not loopback without an API key).
pub async fn serve_sim_bank(
    outcomes: OutcomeModel,
    seed: u64,
    never_done: bool,
    addr: SocketAddr,
) -> Result<ServerHandle, SimBankError> {
    let bank = Arc::new(sim_bank(outcomes, seed, never_done).await?);
    let server = Server::bind(
        bank,
        ServerConfig {
            addr,
            ..ServerConfig::default()
        },
    )
    .await?;
    Ok(server.spawn())
}

/// Where each of fork, knife, spoon ends in the demonstration.
pub fn final_places(truth: &GroundTruth) -> [Place; 3] {
    let mut places = [Place::Loading; 3];
    for a in &truth.actions {
        if let (Some(i), Some(rel)) = (
            grasp_sim::dinner::OBJECTS
                .iter()
                .position(|o| *o == a.object_class),
            a.add.first(),
        ) {
            if let Some(p) = Place::parse(&rel.predicate) {
                places[i] = p;
            }
        }
    }
    places
}

/// The movable objects of a demonstration's table and where each ends, in the
/// table's order: `(class, place)`.
pub fn final_places_of(truth: &GroundTruth) -> Vec<(String, Place)> {
    let movable: Vec<&grasp_sim::TrueObject> = truth.objects.iter().filter(|o| o.movable).collect();
    let mut places: Vec<(String, Place)> = movable
        .iter()
        .map(|o| (o.class.clone(), Place::Loading))
        .collect();
    for a in &truth.actions {
        if let (Some(i), Some(rel)) = (movable.iter().position(|o| o.id == a.object), a.add.first())
        {
            if let Some(p) = Place::parse(&rel.predicate) {
                places[i].1 = p;
            }
        }
    }
    places
}

/// Whether the objects ended as `goal` says, objects of one class being
/// interchangeable: for each class, the same places as often (with fork, knife and
/// spoon, each object at its own place).
pub fn same_ends(places: &[(String, Option<Place>)], goal: &[(String, Place)]) -> bool {
    let mut have: Vec<(String, Option<Place>)> = places.to_vec();
    let mut want: Vec<(String, Option<Place>)> =
        goal.iter().map(|(c, p)| (c.clone(), Some(*p))).collect();
    have.sort();
    want.sort();
    have == want
}

/// What an episode gave.
#[derive(Debug, Clone)]
pub struct Episode {
    /// The orchestrator's result.
    pub run: RunResult,
    /// Where the objects ended, by the world's true state.
    pub places: Vec<(String, Option<Place>)>,
    /// Every object where the demonstration left it (objects of one class being
    /// interchangeable, [`same_ends`]).
    pub task_success: bool,
    /// Actions executed on the wrong instance ([`crate::env::InstanceAudit`]).
    pub wrong_instance: usize,
    /// Actions a skill was run for.
    pub targeted: usize,
}

/// Reproduces `actions` in a fresh world (objects in their loading slots) through the
/// bank at `url`, and compares the end with `goal`.
///
/// # Errors
///
/// [`RunError`] when the bank fails (unreachable, an error reply), the live scene
/// graph rejects a frame, or the table cannot be made ([`RunError::Env`]).
pub async fn reproduce(
    actions: &[TaskAction],
    goal: [Place; 3],
    world: WorldConfig,
    seed: u64,
    url: &str,
    config: RunConfig,
) -> Result<Episode, RunError> {
    let goal: Vec<(String, Place)> = grasp_sim::dinner::OBJECTS
        .iter()
        .zip(goal)
        .map(|(c, p)| (c.to_string(), p))
        .collect();
    reproduce_on(actions, &goal, world, seed, url, config).await
}

/// [`reproduce`] on a table with the objects of `goal` (`(class, end place)` in the
/// table's order, [`final_places_of`]): two knives, say.
///
/// # Errors
///
/// Those of [`reproduce`], and [`RunError::Env`] when the table cannot be made.
pub async fn reproduce_on(
    actions: &[TaskAction],
    goal: &[(String, Place)],
    world: WorldConfig,
    seed: u64,
    url: &str,
    config: RunConfig,
) -> Result<Episode, RunError> {
    let objects: Vec<String> = goal.iter().map(|(c, _)| c.clone()).collect();
    let env = SimEnv::with_objects(world, seed, &objects, &vec![Place::Loading; objects.len()])
        .map_err(|e| RunError::Env(e.to_string()))?;
    let client = Client::connect(url, ClientConfig::default()).await?;
    let mut o = Orchestrator::new(env, client, config).await?;
    let run = o.run(actions).await;
    let places = o.env().world.places();
    let task_success = same_ends(&places, goal);
    Ok(Episode {
        run,
        places,
        task_success,
        wrong_instance: o.env().audit.wrong(),
        targeted: o.env().audit.targeted(),
    })
}

/// What a goal episode gave.
#[derive(Debug, Clone)]
pub struct GoalEpisode {
    /// The goal run's result.
    pub result: GoalResult,
    /// Every object where the goal puts it ([`same_ends`]).
    pub success: bool,
    /// Plan steps executed on another instance than the one they name.
    pub wrong_instance: usize,
}

/// One goal-based episode: from `start`, reach `goal` (the object places of another
/// demonstration) by planning with `domain`, replanning up to `max_replans` times.
///
/// # Errors
///
/// [`RunError`] when the bank fails, the live scene graph rejects a frame, or the table
/// cannot be made ([`RunError::Env`]).
#[allow(clippy::too_many_arguments)]
pub async fn reach_goal(
    domain: &grasp_domain::Domain,
    goal: [Place; 3],
    start: [Place; 3],
    world: WorldConfig,
    seed: u64,
    url: &str,
    config: RunConfig,
    max_replans: u32,
) -> Result<(GoalResult, bool), RunError> {
    let goal: Vec<(String, Place)> = grasp_sim::dinner::OBJECTS
        .iter()
        .zip(goal)
        .map(|(c, p)| (c.to_string(), p))
        .collect();
    let e = reach_goal_on(domain, &goal, &start, world, seed, url, config, max_replans).await?;
    Ok((e.result, e.success))
}

/// [`reach_goal`] on a table with the objects of `goal` (`(class, place)` in the
/// table's order), object `i` starting at `start[i]`. Each object is its own goal
/// object: with two knives, one knife must end at each knife's place.
///
/// # Errors
///
/// Those of [`reach_goal`], and [`RunError::Env`] when the table cannot be made.
#[allow(clippy::too_many_arguments)]
pub async fn reach_goal_on(
    domain: &grasp_domain::Domain,
    goal: &[(String, Place)],
    start: &[Place],
    world: WorldConfig,
    seed: u64,
    url: &str,
    config: RunConfig,
    max_replans: u32,
) -> Result<GoalEpisode, RunError> {
    let objects: Vec<String> = goal.iter().map(|(c, _)| c.clone()).collect();
    let mut env = SimEnv::with_objects(world, seed, &objects, start)
        .map_err(|e| RunError::Env(e.to_string()))?;
    env.audit.names = false;
    let client = Client::connect(url, ClientConfig::default()).await?;
    let mut o = Orchestrator::new(env, client, config).await?;
    let atoms: Vec<GoalAtom> = goal
        .iter()
        .enumerate()
        .map(|(i, (c, p))| GoalAtom {
            predicate: p.predicate().to_owned(),
            subject: GoalObject {
                class: c.clone(),
                key: format!("{c}#{i}"),
            },
            object: GoalObject {
                class: "plate".into(),
                key: "plate".into(),
            },
        })
        .collect();
    let result = run_goal_instances(&mut o, domain, &atoms, max_replans).await;
    let places = o.env().world.places();
    let success = same_ends(&places, goal);
    Ok(GoalEpisode {
        result,
        success,
        wrong_instance: o.env().audit.wrong(),
    })
}
