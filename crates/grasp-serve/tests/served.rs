//! `grasp serve` end to end in one process: the simulated table drives a served
//! task over the openpi wire, against the in-process orchestrator, and the faults
//! a robot can cause each end with a clear error while the server keeps serving.

use grasp_openpi::{Client, ClientConfig, Server, ServerConfig, ServerHandle, Value};
use grasp_orchestrator::{RunConfig, TaskAction};
use grasp_serve::{task_policy, ServeConfig, Task};
use grasp_sim::skills::OutcomeModel;
use grasp_sim::{Place, WorldConfig};
use grasp_sim_robot::episode::{reproduce, serve_sim_bank};
use grasp_sim_robot::robot::drive;
use std::net::SocketAddr;
use std::sync::Arc;

fn any_port() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

/// `obj` moves from below the plate (its loading slot) to `to` of the plate.
fn action(obj: &str, to: &str) -> TaskAction {
    let o = format!("{obj}_4");
    let line = serde_json::json!({
        "trigger": {"subject": "hand_1", "predicate": "holding", "object": o},
        "start_frame": 10, "end_frame": 40, "emitted_frame": 50, "confidence": 0.9,
        "pre": [{"subject": o, "predicate": "below", "object": "plate_2"}],
        "add": [{"subject": o, "predicate": to, "object": "plate_2"}],
        "del": [{"subject": o, "predicate": "below", "object": "plate_2"}],
        "objects": {
            "hand_1": {"id": 1, "class": "hand", "kind": "agent"},
            o.clone(): {"id": 4, "class": obj, "kind": "movable"},
            "plate_2": {"id": 2, "class": "plate", "kind": "static"}
        }
    });
    TaskAction::from_json(&line.to_string()).unwrap().remove(0)
}

fn actions() -> Vec<TaskAction> {
    vec![action("knife", "right_of"), action("fork", "left_of")]
}

fn config(url: &str) -> ServeConfig {
    ServeConfig {
        task: Task::Actions(actions()),
        bank_url: url.to_owned(),
        bank_api_key: None,
        run: RunConfig::default(),
        fps: 30.0,
        horizon: 50,
        classes: Vec::new(),
        observation_keys: vec!["state".into(), "sim".into()],
        max_task_seconds: 600.0,
    }
}

async fn serve(skills: &ServerHandle) -> ServerHandle {
    let policy = task_policy(config(&format!("ws://{}", skills.local_addr())))
        .await
        .unwrap();
    Server::bind(
        Arc::new(policy),
        ServerConfig {
            addr: any_port(),
            ..ServerConfig::default()
        },
    )
    .await
    .unwrap()
    .spawn()
}

const GOAL: [Place; 3] = [Place::Left, Place::Right, Place::Loading];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_served_task_matches_the_in_process_one() {
    for seed in [1u64, 2] {
        // Two banks with the same seed: outcomes drawn in the same order.
        let a = serve_sim_bank(OutcomeModel::default(), seed, false, any_port())
            .await
            .unwrap();
        let b = serve_sim_bank(OutcomeModel::default(), seed, false, any_port())
            .await
            .unwrap();
        let served = serve(&a).await;
        let url = format!("ws://{}", served.local_addr());
        let e = drive(&url, None, WorldConfig::default(), seed, Some(GOAL))
            .await
            .unwrap();
        let meta = &e.metadata;
        assert_eq!(meta.get("action_dim").and_then(Value::as_i64), Some(6));
        let task = meta
            .get("task")
            .unwrap()
            .get("actions")
            .unwrap()
            .as_array()
            .unwrap();
        let skills: Vec<&str> = task[0]
            .get("skills")
            .unwrap()
            .as_array()
            .unwrap()
            .iter()
            .filter_map(Value::as_str)
            .collect();
        assert_eq!(skills, ["pick_knife", "place_right"]);
        let local = reproduce(
            &actions(),
            GOAL,
            WorldConfig::default(),
            seed,
            &format!("ws://{}", b.local_addr()),
            RunConfig::default(),
        )
        .await
        .unwrap();
        let words: Vec<String> = local
            .run
            .actions
            .iter()
            .map(|r| grasp_serve::status::outcome_word(&r.outcome).to_owned())
            .collect();
        assert_eq!(e.outcomes(), words, "seed {seed}");
        assert_eq!(e.places, local.places, "seed {seed}");
        assert_eq!(e.task_success, Some(local.task_success));
        assert_eq!(
            e.skill_calls(),
            local
                .run
                .actions
                .iter()
                .map(|r| r.calls.len())
                .sum::<usize>()
        );
        for h in [served, a, b] {
            h.shutdown().await.unwrap();
        }
    }
}

fn frame(index: i64) -> Value {
    Value::from(
        format!(r#"{{"frame": {index}, "objects": [{{"label": "plate", "box": [260, 200, 380, 280], "score": 0.9}}]}}"#)
            .as_str(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn faults_end_clearly_and_the_server_keeps_serving() {
    let skills = serve_sim_bank(OutcomeModel::perfect(), 3, false, any_port())
        .await
        .unwrap();
    let served = serve(&skills).await;
    let url = format!("ws://{}", served.local_addr());
    let connect = || Client::connect(&url, ClientConfig::default());

    // Frames missing.
    let mut c = connect().await.unwrap();
    let e = c
        .infer(&Value::map([("state", Value::Nil)]))
        .await
        .unwrap_err()
        .to_string();
    assert!(e.contains("carries no perception"), "{e}");
    // Malformed.
    let mut c = connect().await.unwrap();
    let bad = Value::from(
        r#"{"frame": 1, "objects": [{"label": "plate", "box": [9, 0, 1, 1], "score": 0.9}]}"#,
    );
    let e = c
        .infer(&Value::map([("grasp/frame", bad)]))
        .await
        .unwrap_err()
        .to_string();
    assert!(e.contains("objects[0].box"), "{e}");
    // Out of order: the first request starts the task and gets a hold.
    let mut c = connect().await.unwrap();
    let r = c
        .infer(&Value::map([("grasp/frame", frame(5))]))
        .await
        .unwrap();
    let g = r.rest.get("grasp").unwrap();
    assert_eq!(g.get("phase").and_then(Value::as_str), Some("starting"));
    assert!(g.get("hold").and_then(Value::as_i64).unwrap() > 0);
    assert_eq!(r.actions.shape(), &[0, 6]);
    let e = c
        .infer(&Value::map([("grasp/frame", frame(5))]))
        .await
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 5 comes after frame 5"), "{e}");
    // A robot that leaves mid-task.
    let mut c = connect().await.unwrap();
    c.infer(&Value::map([("grasp/frame", frame(0))]))
        .await
        .unwrap();
    drop(c);
    // Another robot still completes its task.
    let e = drive(&url, None, WorldConfig::default(), 4, Some(GOAL))
        .await
        .unwrap();
    assert_eq!(e.outcomes(), ["done", "done"]);
    assert_eq!(e.task_success, Some(true));

    // The skills' bank dies: the next task ends with an error naming it.
    skills.shutdown().await.unwrap();
    let err = drive(&url, None, WorldConfig::default(), 5, None)
        .await
        .unwrap_err()
        .to_string();
    assert!(err.contains("policy bank with the skills"), "{err}");
    served.shutdown().await.unwrap();
}
