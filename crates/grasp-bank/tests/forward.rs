//! The bank's `openpi` backend forwarding to a Python openpi-compatible server
//! (tests/py/openpi_server.py, written with the `websockets` package and
//! openpi_client.msgpack_numpy), and the Rust client getting its actions back; plus
//! the remote's failure modes.

mod common;

use common::*;
use grasp_bank::{Bank, BankError, ClientSkills, Registry};
use grasp_openpi::{Client, ClientConfig, ClientError, ServerConfig, Value};

fn registry(url: &str) -> Registry {
    Registry::from_toml_str(&format!(
        r#"
[[skill]]
name = "place_left"
instruction = "Place the object to the left of the plate"
parameters = ["?h - hand", "?o - movable", "?p - plate"]
preconditions = ["holding(?h, ?o)"]
effects = ["left_of(?o, ?p)", "not holding(?h, ?o)"]
backend = {{ kind = "openpi", url = "{url}", connect_timeout_s = 5 }}
limits = {{ max_seconds = 20 }}
"#
    ))
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forwards_to_a_python_openpi_server() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let remote = PyServer::start(&[]).await;
    let bank = within(
        20,
        "bank build",
        Bank::builder().registry(registry(&remote.url())).build(),
    )
    .await
    .unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let mut client = within(
        10,
        "connect",
        Client::connect(&url(&server), ClientConfig::default()),
    )
    .await
    .unwrap();
    let skills = client.skills();
    assert_eq!(skills.len(), 1);
    assert_eq!(skills[0].effects[0].to_string(), "left_of(?o, ?p)");
    assert_eq!(skills[0].backend.kind, "openpi");

    for call in 1..=2 {
        let r = within(20, "infer", client.infer(&observation("place_left")))
            .await
            .unwrap();
        assert_eq!(r.actions.shape(), &[50, 6]);
        assert_eq!(r.actions.dtype(), grasp_openpi::DType::F32);
        let a = r.actions.to_vec::<f32>().unwrap();
        assert!(
            a.iter().all(|&x| x == call as f32),
            "call {call}: {:?}",
            &a[..6]
        );
        assert!(!r.done);
        assert_eq!(r.skill.as_deref(), Some("place_left"));
        // The remote got the skill's instruction as `prompt`, not the bank's `skill` key.
        assert_eq!(
            r.rest.get("received_prompt").and_then(Value::as_str),
            Some("Place the object to the left of the plate")
        );
        let keys: Vec<&str> = r
            .rest
            .get("received_keys")
            .unwrap()
            .as_array()
            .unwrap()
            .iter()
            .filter_map(Value::as_str)
            .collect();
        // The run's first request also says `restart: true`, so the remote starts over.
        let mut want = vec!["observation/image", "observation/state", "prompt"];
        if call == 1 {
            want.push("restart");
        }
        assert_eq!(keys, want);
        let state = r.rest.get("received_state").unwrap().as_ndarray().unwrap();
        assert_eq!(
            state.to_vec::<f32>().unwrap(),
            vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
        );
        assert!(r.rest.get("policy_timing").is_some());
        assert!(r.rest.get("remote_server_timing").is_some());
        assert!(r.server_timing("infer_ms").unwrap() >= 0.0);
    }
    server.shutdown().await.unwrap();
    remote.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_down_at_start_stops_the_bank() {
    // A port nobody listens on: bind, read the port, close.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("ws://127.0.0.1:{port}");
    let err = within(
        20,
        "bank build",
        Bank::builder().registry(registry(&url)).build(),
    )
    .await
    .unwrap_err();
    assert!(matches!(err, BankError::Load { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("place_left") && msg.contains(&url) && msg.contains("unreachable"),
        "{msg}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_dying_mid_skill_is_a_clear_error() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let remote = PyServer::start(&["--die-after", "2"]).await;
    let bank = within(
        20,
        "bank build",
        Bank::builder().registry(registry(&remote.url())).build(),
    )
    .await
    .unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let mut client = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    within(20, "first call", client.infer(&observation("place_left")))
        .await
        .unwrap();
    let err = within(
        30,
        "call to a dead remote",
        client.infer(&observation("place_left")),
    )
    .await
    .unwrap_err();
    let ClientError::Server(text) = &err else {
        panic!("expected the bank's error text, got {err}")
    };
    assert!(text.contains("place_left"), "{text}");
    assert!(text.contains(&remote.url()), "{text}");
    assert!(text.contains("dropped the connection"), "{text}");
    // The bank itself is fine: health check and metadata still work.
    let again = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    assert_eq!(again.skills().len(), 1);
    server.shutdown().await.unwrap();
    remote.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_error_text_reaches_the_client() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let remote = PyServer::start(&["--fail-after", "1"]).await;
    let bank = within(
        20,
        "bank build",
        Bank::builder().registry(registry(&remote.url())).build(),
    )
    .await
    .unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let mut client = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let err = within(20, "call", client.infer(&observation("place_left")))
        .await
        .unwrap_err();
    let ClientError::Server(text) = &err else {
        panic!("got {err}")
    };
    assert!(text.contains("test policy failure at request 1"), "{text}");
    assert!(
        text.contains("Traceback"),
        "the remote's traceback is passed on: {text}"
    );
    server.shutdown().await.unwrap();
    remote.stop().await;
}

/// A retry of the same skill over the pooled connection is a new episode for the
/// remote: the bank's first request of each run says `restart: true`, so a remote
/// that keeps per-run state (here a chained bank, whose scripted backend counts
/// the runs it starts; `grasp-lerobot serve` resets its policy the same way) starts
/// over instead of continuing the old run.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_retry_over_a_pooled_connection_restarts_the_remote() {
    use grasp_bank::ScriptedConfig;
    use grasp_openpi::ServerConfig;
    let (spec, backend, stats) = scripted("place_left", "Place it left", ScriptedConfig::default());
    let remote = Bank::builder().skill(spec, backend).build().await.unwrap();
    let remote = serve(remote, ServerConfig::default()).await;
    let front = Bank::builder()
        .registry(registry(&url(&remote)))
        .build()
        .await
        .unwrap();
    let front = serve(front, ServerConfig::default()).await;
    let mut client = Client::connect(&url(&front), ClientConfig::default())
        .await
        .unwrap();
    let starts = || stats.starts.load(std::sync::atomic::Ordering::Relaxed);
    let mut obs = observation("place_left");
    obs.insert("restart", Value::Bool(true));
    for attempt in 1..=3u64 {
        // As the orchestrator runs an attempt: `restart: true`, then more calls.
        within(20, "first call", client.infer(&obs)).await.unwrap();
        within(20, "next call", client.infer(&observation("place_left")))
            .await
            .unwrap();
        assert_eq!(
            starts(),
            attempt,
            "runs the remote started after attempt {attempt}"
        );
    }
    // Every call reached the remote.
    let infers = stats.infers.load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(infers, 6);
    front.shutdown().await.unwrap();
    remote.shutdown().await.unwrap();
}
