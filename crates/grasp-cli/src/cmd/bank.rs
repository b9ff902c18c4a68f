//! `grasp bank serve`: the policy bank as an openpi-compatible server.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_bank::{Backend, BackendSpec, Bank, Registry};
use grasp_openpi::{Server, ServerConfig};
use grasp_sim_robot::SimBackend;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(clap::Subcommand)]
pub enum What {
    /// Serve the skills of a registry over the openpi policy-server protocol.
    Serve(ServeArgs),
}

/// Serve a bank of skill policies over the openpi policy-server protocol (websocket,
/// msgpack with numpy arrays, metadata on connect, GET /healthz), so openpi's
/// WebsocketClientPolicy and `grasp run` can call it.
///
/// Every backend is loaded before the first connection is accepted. A request picks its
/// skill by the `skill` key, else by matching `prompt` to the instructions; `restart: true`
/// starts the skill over; a request for another skill preempts the running one. Replies
/// carry `actions` ([horizon, dim] f32), `done`, `done_reason`, `skill` and `server_timing`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// Skill registry (TOML; see crates/grasp-bank/data/dinner_skills.toml).
    #[arg(long)]
    pub skills: PathBuf,
    /// Address to listen on. Anything but loopback needs --api-key.
    #[arg(long, default_value = "127.0.0.1:8000")]
    pub listen: SocketAddr,
    /// Key clients must send (`Authorization: Api-Key <key>`, `Bearer <key>` or `x-api-key`).
    /// An empty or blank key is no key (refused with a non-loopback --listen).
    #[arg(long, env = "GRASP_BANK_API_KEY")]
    pub api_key: Option<String>,
    /// Largest request accepted, in bytes.
    #[arg(long, default_value_t = 2 << 20)]
    pub max_message_bytes: usize,
    /// Serve every skill with the simulated tabletop's scripted policies, whatever the registry's backends.
    #[arg(long)]
    pub sim: bool,
    /// Sim backend: every skill always works (default: the paper's rates, pick knife 0.8, fork 0.6, spoon 0.7, place 1.0).
    #[arg(long)]
    pub perfect_skills: bool,
    /// Sim backend: seed of the skill outcomes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Serve(s) => serve(s),
    }
}

fn serve(a: ServeArgs) -> Result<()> {
    if a.max_message_bytes == 0 {
        return Err(BadInput(anyhow!(
            "--max-message-bytes 0: must be a positive number of bytes"
        ))
        .into());
    }
    let registry = Registry::load(&a.skills).map_err(|e| BadInput(anyhow!("{e}")))?;
    let registry_kinds: Vec<String> = registry
        .skills()
        .iter()
        .map(|s| s.backend.kind.clone())
        .collect();
    let outcomes = super::sim_outcomes(a.perfect_skills);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let sim: Arc<dyn Backend> = SimBackend::new(outcomes, a.seed);
        let mut b = Bank::builder();
        if a.sim {
            for s in registry.skills() {
                let mut spec = s.clone();
                spec.backend = BackendSpec::kind("sim");
                b = b.skill(spec, sim.clone());
            }
        } else {
            let sim = sim.clone();
            b = b
                .factory("sim", move |spec| {
                    grasp_bank::backend::check_keys(spec, grasp_sim_robot::backend::OPTIONS)?;
                    Ok(sim.clone())
                })
                .registry(registry);
        }
        let sim_hint = if a.sim || registry_kinds.iter().all(|k| k == "sim") {
            ""
        } else {
            " (to serve every skill with the simulated tabletop instead, add --sim)"
        };
        let bank = Arc::new(
            b.build()
                .await
                .map_err(|e| anyhow!("loading the skills: {e}{sim_hint}"))?,
        );
        let names: Vec<String> = bank
            .skills()
            .iter()
            .map(|s| format!("{} ({})", s.name, s.backend.kind))
            .collect();
        if a.api_key.as_deref().is_some_and(|k| k.trim().is_empty()) {
            eprintln!("the API key (--api-key or GRASP_BANK_API_KEY) is empty or blank: treated as no key");
        }
        let cfg = ServerConfig {
            addr: a.listen,
            api_key: a.api_key.clone(),
            max_message_bytes: a.max_message_bytes,
            ..ServerConfig::default()
        };
        let server = Server::bind(bank, cfg)
            .await
            .map_err(|e| BadInput(anyhow!("{e}")))?
            .on_event(Arc::new(|e| eprintln!("{e}")));
        eprintln!(
            "policy bank: {} loaded: {}",
            crate::count(names.len(), "skill"),
            names.join(", ")
        );
        eprintln!(
            "listening on ws://{} (GET /healthz); Ctrl-C stops",
            server.local_addr()
        );
        server
            .serve_with_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await;
        eprintln!("stopped");
        Ok::<_, anyhow::Error>(())
    })
    .context("policy bank")
}
