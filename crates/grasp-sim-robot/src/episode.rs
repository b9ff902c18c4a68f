//! One reproduction episode on the simulated tabletop: a bank with `sim` skills,
//! the world, the orchestrator, and whether the task came out right.

use crate::backend::SimBackend;
use crate::env::SimEnv;
use grasp_bank::{
    BackendSpec, Bank, BankError, Client, ClientConfig, Registry, Server, ServerConfig,
    ServerHandle,
};
use grasp_run::goal::{run_goal, ClassAtom, GoalResult};
use grasp_run::{Orchestrator, RunConfig, RunError, RunResult, TaskAction};
use grasp_sim::skills::OutcomeModel;
use grasp_sim::{GroundTruth, Place, WorldConfig};
use std::net::SocketAddr;
use std::sync::Arc;

/// A bank serving the dinner-table skills (shipped with the bank) with the `sim`
/// backend.
pub async fn sim_bank(outcomes: OutcomeModel, seed: u64) -> Result<Bank, BankError> {
    let registry = Registry::from_toml_str(grasp_bank::DINNER_SKILLS).map_err(BankError::from)?;
    let backend = SimBackend::new(outcomes, seed);
    let mut b = Bank::builder();
    for s in registry.skills() {
        let mut spec = s.clone();
        spec.backend = BackendSpec::kind("sim");
        b = b.skill(spec, backend.clone());
    }
    b.build().await
}

/// Starts a sim bank's server on `addr` (port 0: any free port).
pub async fn serve_sim_bank(
    outcomes: OutcomeModel,
    seed: u64,
    addr: SocketAddr,
) -> Result<ServerHandle, Box<dyn std::error::Error + Send + Sync>> {
    let bank = Arc::new(sim_bank(outcomes, seed).await?);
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

/// What an episode gave.
#[derive(Debug, Clone)]
pub struct Episode {
    /// The orchestrator's result.
    pub run: RunResult,
    /// Where the objects ended, by the world's true state.
    pub places: Vec<(String, Option<Place>)>,
    /// Every object where the demonstration left it.
    pub task_success: bool,
}

/// Reproduces `actions` in a fresh world (objects in their loading slots) through the
/// bank at `url`, and compares the end with `goal`.
pub async fn reproduce(
    actions: &[TaskAction],
    goal: [Place; 3],
    world: WorldConfig,
    seed: u64,
    url: &str,
    config: RunConfig,
) -> Result<Episode, RunError> {
    let env =
        SimEnv::new(world, seed, [Place::Loading; 3]).map_err(|e| RunError::Env(e.to_string()))?;
    let client = Client::connect(url, ClientConfig::default()).await?;
    let mut o = Orchestrator::new(env, client, config)?;
    let run = o.run(actions).await;
    let places = o.env().world.places();
    let task_success = places.iter().zip(goal).all(|((_, p), g)| *p == Some(g));
    Ok(Episode {
        run,
        places,
        task_success,
    })
}

/// One goal-based episode: from `start`, reach `goal` (the object places of another
/// demonstration) by planning with `domain`, replanning up to `max_replans` times.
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
    let env = SimEnv::new(world, seed, start).map_err(|e| RunError::Env(e.to_string()))?;
    let client = Client::connect(url, ClientConfig::default()).await?;
    let mut o = Orchestrator::new(env, client, config)?;
    let atoms: Vec<ClassAtom> = grasp_sim::dinner::OBJECTS
        .iter()
        .zip(goal)
        .map(|(c, p)| ClassAtom {
            predicate: p.predicate().to_owned(),
            subject_class: c.to_string(),
            object_class: "plate".into(),
        })
        .collect();
    let r = run_goal(&mut o, domain, &atoms, max_replans).await;
    let places = o.env().world.places();
    let ok = places.iter().zip(goal).all(|((_, p), g)| *p == Some(g));
    Ok((r, ok))
}
