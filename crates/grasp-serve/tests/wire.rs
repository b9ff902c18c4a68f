//! What a robot sees of the served task on the wire, request by request: the reply
//! keys, the policy's name, `restart: true`, the task's time limit and a request
//! after the last one ended refused without `restart: true`, and the errors of keys of the wrong type.

use grasp_openpi::{Client, ClientConfig, Server, ServerConfig, ServerHandle, Value};
use grasp_orchestrator::{RunConfig, TaskAction};
use grasp_serve::{task_policy, ServeConfig, Task};
use grasp_sim::skills::OutcomeModel;
use grasp_sim_robot::episode::serve_sim_bank;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

fn any_port() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

fn action() -> TaskAction {
    let line = serde_json::json!({
        "trigger": {"subject": "hand_1", "predicate": "holding", "object": "knife_4"},
        "start_frame": 10, "end_frame": 40, "emitted_frame": 50, "confidence": 0.9,
        "pre": [{"subject": "knife_4", "predicate": "below", "object": "plate_2"}],
        "add": [{"subject": "knife_4", "predicate": "right_of", "object": "plate_2"}],
        "del": [{"subject": "knife_4", "predicate": "below", "object": "plate_2"}],
        "objects": {
            "hand_1": {"id": 1, "class": "hand", "kind": "agent"},
            "knife_4": {"id": 4, "class": "knife", "kind": "movable"},
            "plate_2": {"id": 2, "class": "plate", "kind": "static"}
        }
    });
    TaskAction::from_json(&line.to_string()).unwrap().remove(0)
}

async fn serve(skills: &ServerHandle, max_task_seconds: f64) -> ServerHandle {
    let cfg = ServeConfig {
        task: Task::Actions(vec![action()]),
        bank_url: format!("ws://{}", skills.local_addr()),
        bank_api_key: None,
        run: RunConfig::default(),
        fps: 30.0,
        horizon: 50,
        classes: Vec::new(),
        observation_keys: vec!["state".into()],
        max_task_seconds,
    };
    let policy = task_policy(cfg).await.unwrap();
    let config = ServerConfig {
        addr: any_port(),
        ..ServerConfig::default()
    };
    Server::bind(Arc::new(policy), config)
        .await
        .unwrap()
        .spawn()
}

fn frame(index: i64) -> Value {
    Value::from(
        format!(r#"{{"frame": {index}, "objects": [{{"label": "plate", "box": [260, 200, 380, 280], "score": 0.9}}]}}"#)
            .as_str(),
    )
}

fn request(index: i64, extra: &[(&str, Value)]) -> Value {
    let mut v = Value::map([("grasp/frame", frame(index))]);
    for (k, x) in extra {
        v.insert(k, x.clone());
    }
    v
}

fn int(v: &Value, key: &str) -> Option<i64> {
    v.get(key).and_then(Value::as_i64)
}

fn phase(v: &Value) -> Option<&str> {
    v.get("grasp")?.get("phase")?.as_str()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replies_name_the_task_and_restart_starts_it_over() {
    let skills = serve_sim_bank(OutcomeModel::perfect(), 3, false, any_port())
        .await
        .unwrap();
    let served = serve(&skills, 600.0).await;
    let url = format!("ws://{}", served.local_addr());
    let mut c = Client::connect(&url, ClientConfig::default())
        .await
        .unwrap();
    let skills_meta = c.metadata().get("skills").unwrap().as_array().unwrap();
    assert_eq!(skills_meta.len(), 1);
    assert_eq!(
        skills_meta[0].get("name").and_then(Value::as_str),
        Some("grasp_task")
    );
    // A robot's prompt is not read; `skill` may name the task.
    let r = c
        .infer(&request(
            0,
            &[
                ("prompt", Value::from("set the table")),
                ("skill", Value::from("grasp_task")),
            ],
        ))
        .await
        .unwrap();
    assert_eq!(r.skill.as_deref(), Some("grasp_task"));
    assert!(!r.done && r.done_reason.is_none());
    assert_eq!(int(&r.rest, "step"), Some(1));
    assert_eq!(phase(&r.rest), Some("starting"));
    assert!(r.server_timing("infer_ms").is_some());
    assert!(r.server_timing("prev_total_ms").is_none());
    let keys: Vec<&str> = r
        .rest
        .as_map()
        .unwrap()
        .iter()
        .filter_map(|(k, _)| k.as_str())
        .collect();
    assert_eq!(
        keys,
        [
            "done",
            "done_reason",
            "skill",
            "step",
            "server_timing",
            "grasp"
        ]
    );
    let r = c.infer(&request(1, &[])).await.unwrap();
    assert_eq!(int(&r.rest, "step"), Some(2));
    assert!(r.server_timing("prev_total_ms").is_some());
    // `restart: true` starts a new task: its frames start again too.
    let r = c
        .infer(&request(0, &[("restart", Value::Bool(true))]))
        .await
        .unwrap();
    assert_eq!(int(&r.rest, "step"), Some(1));
    assert_eq!(phase(&r.rest), Some("starting"));

    // Keys of the wrong type, another policy's name: errors naming them.
    for (key, value, text) in [
        (
            "restart",
            Value::Int(3),
            "observation key `restart`: must be a bool, got int",
        ),
        (
            "skill",
            Value::Int(3),
            "observation key `skill`: must be a str, got int",
        ),
        (
            "skill",
            Value::from("pick_knife"),
            r#"unknown skill "pick_knife"; known skills: grasp_task"#,
        ),
    ] {
        let mut c = Client::connect(&url, ClientConfig::default())
            .await
            .unwrap();
        let e = c
            .infer(&request(0, &[(key, value)]))
            .await
            .unwrap_err()
            .to_string();
        assert!(e.contains(text), "{e}");
    }
    served.shutdown().await.unwrap();
    skills.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_task_past_its_time_ends_and_only_restart_starts_another() {
    let skills = serve_sim_bank(OutcomeModel::perfect(), 3, false, any_port())
        .await
        .unwrap();
    let served = serve(&skills, 1.0).await;
    let url = format!("ws://{}", served.local_addr());
    let mut c = Client::connect(&url, ClientConfig::default())
        .await
        .unwrap();
    let r = c.infer(&request(0, &[])).await.unwrap();
    assert_eq!(int(&r.rest, "step"), Some(1));
    tokio::time::sleep(Duration::from_millis(1100)).await;
    let r = c.infer(&request(1, &[])).await.unwrap();
    assert!(r.done, "{:?}", r.rest);
    assert_eq!(r.done_reason.as_deref(), Some("time_limit"));
    assert_eq!(r.actions.shape(), &[0, 6]);
    assert_eq!(int(&r.rest, "step"), Some(2));
    assert!(r.rest.get("grasp").is_none(), "{:?}", r.rest);
    // `restart: true` starts a new task, on the same connection.
    let r = c
        .infer(&request(0, &[("restart", Value::Bool(true))]))
        .await
        .unwrap();
    assert!(!r.done);
    assert_eq!(int(&r.rest, "step"), Some(1));
    assert_eq!(phase(&r.rest), Some("starting"));
    // Issue 25: a robot that ignores `done` silently started the task again. The
    // request after `done` without `restart` is refused, naming what to do.
    tokio::time::sleep(Duration::from_millis(1100)).await;
    let r = c.infer(&request(1, &[])).await.unwrap();
    assert_eq!(r.done_reason.as_deref(), Some("time_limit"));
    let e = c.infer(&request(2, &[])).await.unwrap_err().to_string();
    assert!(
        e.contains("the task on this connection is over (done_reason time_limit): stop at `done`, or send `restart: true` to start a new task"),
        "{e}"
    );
    served.shutdown().await.unwrap();
    skills.shutdown().await.unwrap();
}
