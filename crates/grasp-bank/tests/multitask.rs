//! One multi-task VLA as the whole bank (`data/multitask_skills.toml`): every skill
//! forwards to one openpi server, which must see each skill's own instruction as its
//! `prompt`, in the order the skills run, a `restart: true` at the start of each run of a
//! skill (another skill, or a retry of the same one over a pooled connection), and the
//! observation's `target` entry unchanged. The server is `grasp_openpi::Server` with a
//! policy that records every request it gets; the client calls the bank as the
//! orchestrator does (`skill`, `prompt`, `target`, `restart: true` on a skill's first call).
//! Also: a skill's `policy` option names the remote's policy in every request's `skill` key
//! (`data/lerobot_skills.toml`, one LeRobot worker of six policies).

mod common;

use std::sync::{Arc, Mutex};

use common::*;
use grasp_bank::{Bank, Registry};
use grasp_openpi::{
    Client, ClientConfig, NdArray, Policy, PolicySession, Server, ServerConfig, ServerHandle, Value,
};

/// One request the remote got, on which of its connections.
#[derive(Debug, Clone)]
struct Seen {
    connection: usize,
    request: Value,
}

/// An openpi policy that records its requests and answers a 2 x 6 chunk filled with
/// the request's number (1-based).
struct Recorder {
    metadata: Value,
    seen: Arc<Mutex<Vec<Seen>>>,
    connections: Mutex<usize>,
}

struct RecorderSession {
    connection: usize,
    seen: Arc<Mutex<Vec<Seen>>>,
}

impl Policy for Recorder {
    type Session = RecorderSession;

    fn metadata(&self) -> &Value {
        &self.metadata
    }

    fn connect(self: &Arc<Self>) -> RecorderSession {
        let mut n = self.connections.lock().unwrap();
        *n += 1;
        RecorderSession {
            connection: *n,
            seen: self.seen.clone(),
        }
    }
}

impl PolicySession for RecorderSession {
    type Error = String;

    async fn call(&mut self, request: Value) -> Result<Value, String> {
        let mut seen = self.seen.lock().unwrap();
        seen.push(Seen {
            connection: self.connection,
            request,
        });
        let n = seen.len() as f32;
        Ok(Value::map([(
            "actions",
            Value::from(NdArray::filled_f32(2, 6, n)),
        )]))
    }
}

async fn recorder() -> (ServerHandle, Arc<Mutex<Vec<Seen>>>) {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let policy = Arc::new(Recorder {
        metadata: Value::map([("policy", Value::from("multi-task test double"))]),
        seen: seen.clone(),
        connections: Mutex::new(0),
    });
    let config = ServerConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        ..ServerConfig::default()
    };
    let server = Server::bind(policy, config).await.unwrap().spawn();
    (server, seen)
}

/// A registry of `data/` with its one URL (`ws://127.0.0.1:8001`) replaced by `url`.
fn registry(file: &str, url: &str) -> Registry {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("data")
            .join(file),
    )
    .unwrap();
    assert_eq!(text.matches("ws://127.0.0.1:8001").count(), 6, "{file}");
    Registry::from_toml_str(&text.replace("ws://127.0.0.1:8001", url)).unwrap()
}

/// The `target` entry as the orchestrator sends it (the moved object) and as it may
/// grow (one entry per bound parameter): whatever it holds must arrive unchanged.
fn target(i: usize) -> Value {
    let instance = |name: &str, class: &str, id: u32, x: f64| {
        Value::map([
            ("name", Value::from(name)),
            ("class", Value::from(class)),
            ("id", Value::from(id)),
            (
                "box",
                Value::Array(vec![
                    Value::from(x),
                    Value::from(20.0),
                    Value::from(x + 30.5),
                    Value::from(64.0),
                ]),
            ),
        ])
    };
    if i.is_multiple_of(2) {
        instance("knife_4", "knife", 4, 10.0 * i as f64)
    } else {
        Value::Array(vec![
            Value::map([
                ("parameter", Value::from("?o")),
                ("instance", instance("fork_7", "fork", 7, 1.5)),
            ]),
            Value::map([
                ("parameter", Value::from("?p")),
                ("instance", instance("plate_2", "plate", 2, 100.0)),
            ]),
        ])
    }
}

fn strings(v: &Value, key: &str) -> Option<String> {
    v.get(key).and_then(Value::as_str).map(str::to_owned)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_skill_of_a_multi_task_bank_prompts_one_server_with_its_own_instruction() {
    let (remote, seen) = recorder().await;
    let reg = registry("multitask_skills.toml", &url(&remote));
    let skills: Vec<(String, String)> = reg
        .skills()
        .iter()
        .map(|s| (s.name.clone(), s.instruction.clone()))
        .collect();
    assert_eq!(skills.len(), 6);
    let bank = within(20, "bank build", Bank::builder().registry(reg).build())
        .await
        .unwrap();
    let front = serve(bank, ServerConfig::default()).await;
    let mut client = within(
        10,
        "connect",
        Client::connect(&url(&front), ClientConfig::default()),
    )
    .await
    .unwrap();
    seen.lock().unwrap().clear();

    // The task's skills in the order an orchestrator runs them (a pick, a place...), the
    // third one retried; each run: 3 calls, the first with `restart: true`.
    let order = [0usize, 3, 1, 1, 4, 2, 5];
    let mut want = Vec::new();
    for (run, &i) in order.iter().enumerate() {
        let (name, instruction) = &skills[i];
        for call in 0..3 {
            let mut obs = observation(name);
            obs.insert("prompt", Value::from(instruction.as_str()));
            obs.insert("target", target(run));
            if call == 0 {
                obs.insert("restart", Value::Bool(true));
            }
            let r = within(20, "infer", client.infer(&obs)).await.unwrap();
            assert_eq!(r.skill.as_deref(), Some(name.as_str()));
            assert_eq!(r.actions.shape(), &[2, 6]);
            assert!(!r.done);
            want.push((instruction.clone(), call == 0, target(run)));
        }
    }
    let got = seen.lock().unwrap().clone();
    assert_eq!(got.len(), want.len(), "every call reached the one server");
    for (k, (s, (prompt, restart, target))) in got.iter().zip(&want).enumerate() {
        let r = &s.request;
        assert_eq!(
            strings(r, "prompt").as_deref(),
            Some(prompt.as_str()),
            "request {k}: the prompt"
        );
        assert_eq!(
            r.get("restart").and_then(Value::as_bool).unwrap_or(false),
            *restart,
            "request {k}: restart"
        );
        assert_eq!(r.get("target"), Some(target), "request {k}: the target");
        assert!(
            r.get("skill").is_none(),
            "request {k}: the bank's `skill` key is not forwarded"
        );
        let state = r.get("observation/state").unwrap().as_ndarray().unwrap();
        assert_eq!(state.to_vec::<f32>().unwrap()[5], 0.5);
    }
    // A run's calls stay on one connection to the remote.
    for run in got.chunks(3) {
        assert!(run.iter().all(|s| s.connection == run[0].connection));
    }

    // A client that sends only `skill`: the bank gives the remote the instruction; one
    // that sends its own prompt (an instruction filled with the bound objects) is heard.
    seen.lock().unwrap().clear();
    let (name, instruction) = &skills[5];
    let mut obs = observation(name);
    obs.insert("restart", Value::Bool(true));
    within(20, "infer", client.infer(&obs)).await.unwrap();
    let mut obs = observation(name);
    obs.insert("prompt", Value::from("Place the fork inside the plate"));
    obs.insert("restart", Value::Bool(true));
    within(20, "infer", client.infer(&obs)).await.unwrap();
    let got = seen.lock().unwrap().clone();
    assert_eq!(
        strings(&got[0].request, "prompt").as_deref(),
        Some(instruction.as_str())
    );
    assert_eq!(
        strings(&got[1].request, "prompt").as_deref(),
        Some("Place the fork inside the plate")
    );
    assert!(got.iter().all(|s| s.request.get("restart").is_some()));
    front.shutdown().await.unwrap();
    remote.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_skills_policy_option_names_the_remote_policy_in_every_request() {
    let (remote, seen) = recorder().await;
    let reg = registry("lerobot_skills.toml", &url(&remote));
    let names: Vec<String> = reg.skills().iter().map(|s| s.name.clone()).collect();
    let bank = within(20, "bank build", Bank::builder().registry(reg).build())
        .await
        .unwrap();
    let front = serve(bank, ServerConfig::default()).await;
    let mut client = Client::connect(&url(&front), ClientConfig::default())
        .await
        .unwrap();
    seen.lock().unwrap().clear();
    for name in &names {
        for call in 0..2 {
            let mut obs = observation(name);
            if call == 0 {
                obs.insert("restart", Value::Bool(true));
            }
            within(20, "infer", client.infer(&obs)).await.unwrap();
        }
    }
    let got = seen.lock().unwrap().clone();
    assert_eq!(got.len(), 12);
    for (k, s) in got.iter().enumerate() {
        let name = &names[k / 2];
        assert_eq!(
            strings(&s.request, "skill").as_deref(),
            Some(name.as_str()),
            "request {k}"
        );
        assert_eq!(
            s.request.get("restart").is_some(),
            k % 2 == 0,
            "request {k}"
        );
    }
    front.shutdown().await.unwrap();
    remote.shutdown().await.unwrap();
}
