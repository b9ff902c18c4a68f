//! `grasp serve`: the whole Phase II task as one policy on the openpi wire.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use grasp_bank::{Backend, BackendSpec, Bank, Registry};
use grasp_openpi::{Server, ServerConfig};
use grasp_serve::{task_policy_with, ServeConfig, Task};
use grasp_sim_robot::SimBackend;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Serve a learned task as one policy that a robot drives over the openpi protocol.
///
/// To the robot, grasp serve is a policy server (websocket, msgpack with numpy arrays,
/// metadata on connect, GET /healthz) that performs the whole task. The metadata lists the
/// task (each action with the skills it maps to), the observation keys, the action dimension
/// and horizon. Each request is the robot's observation: its state, camera images and its
/// perception of that instant as native frames under `grasp/frame` (one frame) or
/// `grasp/frames` (the frames seen since the last reply), each as a map or its JSON line;
/// with --perception, a model on the server makes that frame from the request's camera image.
/// The reply carries the action chunk of the running skill, forwarded from the skills' policy
/// bank, and a `grasp` entry (phase: starting, checking_preconditions, acting, settling,
/// done; action index, skill, attempt; `hold: n` on an empty chunk means hold still for n
/// control steps; `last`: the last finished action, done, skipped or failed); `done: true`
/// ends the task, with every action's result. The orchestrator is `grasp run`'s:
/// preconditions on the live continuous scene graph, skills until done, effects, retries,
/// replanning in goal mode. One task per connection: `restart: true` starts over (after
/// `done`, a request without it is refused, so a robot that ignores `done` stops rather than
/// repeating the task), and a robot that leaves or stays silent past --idle-timeout ends its
/// task.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub task: crate::cmd::run::TaskArgs,
    /// Skill registry (TOML, as `grasp bank serve`): its skills are served in-process to the orchestrator.
    #[arg(long, required_unless_present = "bank")]
    pub skills: Option<PathBuf>,
    /// Use a running policy bank (`grasp bank serve`) at this URL instead of --skills.
    #[arg(long, conflicts_with = "skills")]
    pub bank: Option<String>,
    /// Key of the --bank, when it requires one.
    #[arg(long, env = "GRASP_BANK_API_KEY")]
    pub bank_api_key: Option<String>,
    /// Serve every skill of --skills with the simulated tabletop's scripted policies (the robot
    /// must then send the simulator's `sim` entry, as `grasp sim-robot` does).
    #[arg(long)]
    pub sim: bool,
    /// With --sim: every skill always works (default: the paper's success rates).
    #[arg(long)]
    pub perfect_skills: bool,
    /// With --sim: seed of the skill outcomes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Address to listen on. Anything but loopback needs --api-key.
    #[arg(long, default_value = "127.0.0.1:8000")]
    pub listen: SocketAddr,
    /// Key robots must send (`Authorization: Api-Key <key>`, `Bearer <key>` or `x-api-key`).
    #[arg(long, env = "GRASP_SERVE_API_KEY")]
    pub api_key: Option<String>,
    /// Largest request accepted, in bytes [default: 2 MiB; 32 MiB with --perception, as a
    /// 1280x720 RGB image alone is 2.7 MB].
    #[arg(long)]
    pub max_message_bytes: Option<usize>,
    /// A robot that sends nothing for this many seconds is disconnected and its task ended.
    #[arg(long, default_value_t = 60.0)]
    pub idle_timeout: f64,
    /// Longest task, in seconds.
    #[arg(long, default_value_t = 3600.0)]
    pub max_task_seconds: f64,
    /// The robot's control rate, in steps per second (times frames without `t`).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// The most rows of a chunk, announced in the metadata as `action_horizon` (a skill's
    /// last chunk holds what is left of its motion, often fewer rows).
    #[arg(long, default_value_t = 50)]
    pub horizon: usize,
    /// Observation keys the skills need besides the frames, announced in the metadata
    /// (comma-separated; default `state`, plus `sim` with --sim).
    #[arg(long, value_delimiter = ',')]
    pub observation_keys: Vec<String>,
    /// Perception on the server: an ONNX model (a REACT scene-graph export or an Ultralytics
    /// YOLO detector, as `grasp perceive --model`) run on the camera image of each request that
    /// carries no `grasp/frame(s)`; its frame is that instant's perception, as if the robot had
    /// sent it. The model is loaded once and shared by every robot.
    #[arg(long)]
    pub perception: Option<PathBuf>,
    /// With --perception: the observation key of the camera image (numpy uint8, H x W x 3 or
    /// 3 x H x W, RGB); a key not found at the top level is a path through nested maps
    /// separated by `/` (`images/cam_high`).
    #[arg(long, default_value = grasp_serve::perception::DEFAULT_IMAGE_KEY)]
    pub perception_image: String,
    /// With --perception: models loaded, so that this many robots' images are perceived at
    /// once (default 1: one model behind a lock; ONNX Runtime already spreads one run over the
    /// cores, see --threads).
    #[arg(long, default_value_t = 1)]
    pub perception_sessions: usize,
    #[command(flatten)]
    pub model: crate::cmd::perceive::ModelArgs,
}

/// Starts an in-process bank of the registry's skills on a free loopback port.
/// Its messages may be as large as the robot's (`max_message_bytes`): a request carries the
/// robot's camera images on to the skills.
async fn skills_bank(
    a: &Args,
    path: &std::path::Path,
    max_message_bytes: usize,
) -> Result<grasp_openpi::ServerHandle> {
    let registry = Registry::load(path).map_err(|e| BadInput(anyhow!("{e}")))?;
    let outcomes = super::sim_outcomes(a.perfect_skills);
    let sim: Arc<dyn Backend> = SimBackend::new(outcomes, a.seed);
    let mut b = Bank::builder();
    if a.sim {
        for s in registry.skills() {
            let mut spec = s.clone();
            spec.backend = BackendSpec::kind("sim");
            b = b.skill(spec, sim.clone());
        }
    } else {
        b = b
            .factory("sim", move |spec| {
                grasp_bank::backend::check_keys(spec, grasp_sim_robot::backend::OPTIONS)?;
                Ok(sim.clone())
            })
            .registry(registry);
    }
    let bank = b
        .build()
        .await
        .map_err(|e| anyhow!("loading the skills of {}: {e}", path.display()))?;
    let server = Server::bind(
        Arc::new(bank),
        ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            max_message_bytes,
            ..ServerConfig::default()
        },
    )
    .await?;
    Ok(server.spawn())
}

pub fn run(a: Args) -> Result<()> {
    if !(a.fps.is_finite() && a.fps > 0.0) {
        return Err(BadInput(anyhow!("--fps {}: must be a positive rate", a.fps)).into());
    }
    if !(a.idle_timeout.is_finite() && a.idle_timeout > 0.0 && a.idle_timeout <= 86_400.0) {
        return Err(BadInput(anyhow!(
            "--idle-timeout {}: must be a positive number of seconds, at most a day",
            a.idle_timeout
        ))
        .into());
    }
    if !(a.max_task_seconds.is_finite()
        && a.max_task_seconds > 0.0
        && a.max_task_seconds <= grasp_bank::bounds::MAX_SECONDS)
    {
        return Err(BadInput(anyhow!(
            "--max-task-seconds {}: must be a positive number of seconds, at most a day ({})",
            a.max_task_seconds,
            grasp_bank::bounds::MAX_SECONDS
        ))
        .into());
    }
    if !(1..=grasp_openpi::bounds::MAX_HORIZON).contains(&a.horizon) {
        return Err(BadInput(anyhow!(
            "--horizon {}: expected 1 to {} (the wire's bound on the rows of a chunk)",
            a.horizon,
            grasp_openpi::bounds::MAX_HORIZON
        ))
        .into());
    }
    if a.max_message_bytes == Some(0) {
        return Err(BadInput(anyhow!(
            "--max-message-bytes 0: must be a positive number of bytes"
        ))
        .into());
    }
    if a.sim && a.skills.is_none() {
        return Err(BadInput(anyhow!(
            "--sim serves the skills of --skills with the simulator: give --skills"
        ))
        .into());
    }
    let task = a.task.serve_task()?;
    let run = a.task.run_config()?;
    if !(1..=64).contains(&a.perception_sessions) {
        return Err(BadInput(anyhow!(
            "--perception-sessions {}: expected 1 to 64",
            a.perception_sessions
        ))
        .into());
    }
    let perception = match &a.perception {
        None => None,
        Some(path) => {
            let pool = crate::cmd::perceive::PerceiverPool::load(
                path,
                &a.model,
                a.perception_sessions,
                a.fps,
            )
            .with_context(|| format!("--perception {}", path.display()))?;
            eprintln!(
                "perception: {} on `{}` (classes {})",
                path.display(),
                a.perception_image,
                pool.class_names().join(", ")
            );
            Some(grasp_serve::ServedPerception {
                predicates: pool.predicate_names(),
                model: Arc::new(pool),
                image_key: a.perception_image.clone(),
            })
        }
    };
    let max_message_bytes = a.max_message_bytes.unwrap_or(if perception.is_some() {
        32 << 20
    } else {
        2 << 20
    });
    let mut keys = a.observation_keys.clone();
    if keys.is_empty() {
        keys.push("state".into());
        if a.sim {
            keys.push("sim".into());
        }
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let (url, local) = match (&a.bank, &a.skills) {
            (Some(url), _) => (url.clone(), None),
            (None, Some(path)) => {
                let h = skills_bank(&a, path, max_message_bytes).await?;
                (format!("ws://{}", h.local_addr()), Some(h))
            }
            (None, None) => unreachable!("clap requires --skills or --bank"),
        };
        let n = match &task {
            Task::Actions(v) => crate::count(v.len(), "action"),
            Task::Goal { goal, .. } => {
                format!("goal mode, {}", crate::count(goal.len(), "goal relation"))
            }
        };
        let cfg = ServeConfig {
            task,
            bank_url: url.clone(),
            bank_api_key: a.bank_api_key.clone(),
            run,
            fps: a.fps,
            horizon: a.horizon,
            classes: Vec::new(),
            observation_keys: keys,
            max_task_seconds: a.max_task_seconds,
        };
        let policy = task_policy_with(cfg, perception)
            .await
            .map_err(|e| anyhow!("{e}"))?;
        if let Some(actions) = policy
            .metadata()
            .get("task")
            .and_then(|t| t.get("actions"))
            .and_then(|v| v.as_array())
        {
            for act in actions {
                let text = |k: &str| act.get(k).and_then(|v| v.as_str()).unwrap_or("").to_owned();
                let skills: Vec<&str> = act
                    .get("skills")
                    .and_then(|v| v.as_array())
                    .map(|s| s.iter().filter_map(|x| x.as_str()).collect())
                    .unwrap_or_default();
                let how = if skills.is_empty() {
                    format!("no skill: {}", text("error"))
                } else {
                    skills.join(" then ")
                };
                eprintln!(
                    "  {}. {}  [{how}]",
                    act.get("index").and_then(|v| v.as_i64()).unwrap_or(0) + 1,
                    text("action")
                );
            }
        }
        let server_cfg = ServerConfig {
            addr: a.listen,
            api_key: a.api_key.clone(),
            max_message_bytes,
            idle_timeout: Some(Duration::from_secs_f64(a.idle_timeout)),
            ..ServerConfig::default()
        };
        let server = Server::bind(Arc::new(policy), server_cfg)
            .await
            .map_err(|e| BadInput(anyhow!("{e}")))?
            .on_event(Arc::new(|e| eprintln!("{e}")));
        eprintln!("grasp serve: {n}, skills from {url}");
        eprintln!(
            "listening on ws://{} (GET /healthz); Ctrl-C stops",
            server.local_addr()
        );
        server
            .serve_with_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await;
        if let Some(h) = local {
            let _ = h.shutdown().await;
        }
        eprintln!("stopped");
        Ok::<_, anyhow::Error>(())
    })
    .context("grasp serve")
}
