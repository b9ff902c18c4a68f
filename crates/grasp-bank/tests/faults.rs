//! Fault behaviour of the bank server: failing and hanging backends, bad and
//! oversized messages, unknown skills, concurrent clients, preemption, limits,
//! restarts, slow peers, health and API keys. Every step is bounded in time.

mod common;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use common::*;
use grasp_bank::{Bank, ScriptedConfig};
use grasp_openpi::{
    encode, Client, ClientConfig, ClientError, Server, ServerConfig, ServerError, Value,
};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::Message;

fn cfg() -> ScriptedConfig {
    ScriptedConfig::default()
}

async fn two_skill_bank(
    a: ScriptedConfig,
    b: ScriptedConfig,
) -> (Bank, [std::sync::Arc<grasp_bank::ScriptedStats>; 2]) {
    let (sa, ba, ta) = scripted("pick_knife", "Pick up the knife from the table", a);
    let (sb, bb, tb) = scripted("place_left", "Place the object to the left of the plate", b);
    let bank = Bank::builder()
        .skill(sa, ba)
        .skill(sb, bb)
        .build()
        .await
        .unwrap();
    (bank, [ta, tb])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failing_backend_gets_1011_and_others_keep_working() {
    let (bank, _) = two_skill_bank(
        ScriptedConfig {
            fail_at: Some(2),
            ..cfg()
        },
        cfg(),
    )
    .await;
    let server = serve(bank, ServerConfig::default()).await;
    // A second client, connected before the failure, must be unaffected by it.
    let mut other = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    other.infer(&observation("place_left")).await.unwrap();

    let req = Message::binary(encode(&observation("pick_knife")).unwrap());
    let raw = within(
        10,
        "raw exchange",
        raw_exchange(&url(&server), vec![req.clone(), req.clone(), req]),
    )
    .await;
    assert_eq!(raw.replies.len(), 1);
    assert_eq!(raw.texts.len(), 1);
    assert!(
        raw.texts[0].contains("scripted failure at call 2"),
        "{:?}",
        raw.texts
    );
    assert!(raw.texts[0].contains("pick_knife"), "{:?}", raw.texts);
    assert_eq!(raw.close_code, Some(1011));

    let r = within(10, "other client", other.infer(&observation("place_left")))
        .await
        .unwrap();
    assert_eq!(r.rest.get("step"), Some(&Value::Int(2)));
    // And new connections are served.
    let mut fresh = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    assert!(fresh.infer(&observation("pick_knife")).await.is_ok());
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hanging_backend_ends_at_the_time_limit() {
    let (spec, b, stats) = scripted(
        "pick_knife",
        "Pick up the knife",
        ScriptedConfig {
            hang_at: Some(2),
            ..cfg()
        },
    );
    let spec = with_limits(spec, 100, 0.5);
    let bank = Bank::builder().skill(spec, b).build().await.unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let mut c = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let t0 = Instant::now();
    let r1 = within(5, "call 1", c.infer(&observation("pick_knife")))
        .await
        .unwrap();
    assert!(!r1.done);
    let r2 = within(5, "hanging call", c.infer(&observation("pick_knife")))
        .await
        .unwrap();
    let took = t0.elapsed();
    assert!(r2.done);
    assert_eq!(r2.done_reason.as_deref(), Some("time_limit"));
    assert_eq!(r2.actions.shape(), &[0, 6]);
    assert!(
        took >= Duration::from_millis(450) && took < Duration::from_secs(3),
        "{took:?}"
    );
    assert_eq!(
        stats.cancels.load(Ordering::Relaxed),
        1,
        "the backend is told to stop"
    );
    // The next call starts a new run.
    let r3 = within(5, "call after", c.infer(&observation("pick_knife")))
        .await
        .unwrap();
    assert_eq!(r3.rest.get("step"), Some(&Value::Int(1)));
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn step_limit_then_new_run() {
    let (spec, b, _) = scripted("pick_knife", "Pick up the knife", cfg());
    let bank = Bank::builder()
        .skill(with_limits(spec, 3, 60.0), b)
        .build()
        .await
        .unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let mut c = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let mut seen = vec![];
    for _ in 0..4 {
        let r = within(5, "call", c.infer(&observation("pick_knife")))
            .await
            .unwrap();
        seen.push((
            r.rest.get("step").and_then(Value::as_i64).unwrap(),
            r.done_reason.clone(),
        ));
    }
    assert_eq!(
        seen,
        vec![
            (1, None),
            (2, None),
            (3, Some("step_limit".to_owned())),
            (1, None)
        ]
    );
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_messages_are_refused() {
    let (bank, _) = two_skill_bank(cfg(), cfg()).await;
    let server = serve(bank, ServerConfig::default()).await;
    let u = url(&server);
    let cases: Vec<(Message, &str)> = vec![
        (
            Message::binary(b"\xc1 not msgpack".to_vec()),
            "cannot decode the observation",
        ),
        (
            Message::binary(b"{\"skill\": \"pick_knife\"}".to_vec()),
            "cannot decode the observation",
        ),
        (
            Message::binary(encode(&Value::Array(vec![Value::Int(1)])).unwrap()),
            "must be a msgpack map, got array",
        ),
        (
            Message::binary(encode(&Value::map([("skill", Value::Int(3))])).unwrap()),
            "`skill`: must be a str",
        ),
        (
            Message::binary(encode(&Value::map([("x", Value::Nil)])).unwrap()),
            "names no skill",
        ),
        (Message::text("{}"), "expected a binary frame"),
    ];
    for (msg, want) in cases {
        let raw = within(10, want, raw_exchange(&u, vec![msg])).await;
        assert_eq!(raw.texts.len(), 1, "{want}: {raw:?}");
        assert!(raw.texts[0].contains(want), "{want}: {}", raw.texts[0]);
        assert_eq!(raw.close_code, Some(1011), "{want}");
    }
    let mut c = Client::connect(&u, ClientConfig::default()).await.unwrap();
    assert!(
        c.infer(&observation("pick_knife")).await.is_ok(),
        "still serving"
    );
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_messages_are_refused() {
    let (bank, _) = two_skill_bank(cfg(), cfg()).await;
    let config = ServerConfig {
        max_message_bytes: 64 * 1024,
        ..ServerConfig::default()
    };
    let server = serve(bank, config).await;
    // The observation holds a 147 KiB image: over the 64 KiB limit.
    let big = Message::binary(encode(&observation("pick_knife")).unwrap());
    let raw = within(10, "oversized", raw_exchange(&url(&server), vec![big])).await;
    assert!(raw.replies.is_empty());
    assert_eq!(raw.texts.len(), 1, "{raw:?}");
    assert!(
        raw.texts[0].contains("refused") && raw.texts[0].contains("65536"),
        "{}",
        raw.texts[0]
    );
    assert_eq!(raw.close_code, Some(1009));
    // A small one still goes through.
    let small = Value::map([("skill", "pick_knife".into())]);
    let raw = within(
        10,
        "small",
        raw_exchange(
            &url(&server),
            vec![Message::binary(encode(&small).unwrap())],
        ),
    )
    .await;
    assert_eq!(raw.replies.len(), 1);
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_skill_names_it_and_the_known_ones() {
    let (bank, _) = two_skill_bank(cfg(), cfg()).await;
    let server = serve(bank, ServerConfig::default()).await;
    let mut c = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let err = within(5, "unknown", c.infer(&observation("pick_cup")))
        .await
        .unwrap_err();
    let ClientError::Server(text) = err else {
        panic!("{err}")
    };
    assert_eq!(
        text,
        "unknown skill \"pick_cup\"; known skills: pick_knife, place_left"
    );
    let err = within(
        5,
        "bad prompt",
        c.infer(&Value::map([("prompt", "open the fridge".into())])),
    )
    .await
    .unwrap_err();
    assert!(
        err.to_string().contains("matches no skill instruction"),
        "{err}"
    );
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_clients_have_independent_runs_and_preemption_cancels() {
    let (bank, [knife, place]) = two_skill_bank(
        ScriptedConfig {
            done_after: Some(3),
            ..cfg()
        },
        cfg(),
    )
    .await;
    let server = serve(bank, ServerConfig::default()).await;
    let mut a = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let mut b = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let step = |r: &grasp_openpi::Reply| r.rest.get("step").and_then(Value::as_i64).unwrap();
    // Interleaved: each connection counts its own steps of the same skill.
    let knife_obs = observation("pick_knife");
    let (a1, b1) = tokio::join!(a.infer(&knife_obs), b.infer(&knife_obs));
    assert_eq!((step(&a1.unwrap()), step(&b1.unwrap())), (1, 1));
    let a2 = a.infer(&observation("pick_knife")).await.unwrap();
    let a3 = a.infer(&observation("pick_knife")).await.unwrap();
    assert_eq!(
        (step(&a2), a3.done, a3.done_reason.as_deref()),
        (2, true, Some("step_limit"))
    );
    let b2 = b.infer(&observation("pick_knife")).await.unwrap();
    assert_eq!((step(&b2), b2.done), (2, false));
    // b switches skill: its pick_knife run is cancelled (a's finished by itself).
    assert_eq!(knife.cancels.load(Ordering::Relaxed), 0);
    let b3 = b.infer(&observation("place_left")).await.unwrap();
    assert_eq!((b3.skill.as_deref(), step(&b3)), (Some("place_left"), 1));
    assert_eq!(knife.cancels.load(Ordering::Relaxed), 1);
    // `restart` starts the same skill over.
    let mut obs = observation("place_left");
    obs.insert("restart", Value::Bool(true));
    let b4 = b.infer(&obs).await.unwrap();
    assert_eq!(step(&b4), 1);
    assert_eq!(place.cancels.load(Ordering::Relaxed), 1);
    assert_eq!(knife.starts.load(Ordering::Relaxed), 2);
    // A client leaving mid-run cancels its run.
    drop(b);
    within(5, "cancel on disconnect", async {
        while place.cancels.load(Ordering::Relaxed) < 2 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await;
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bank_restart_while_a_client_runs() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let config = ServerConfig {
        addr: format!("127.0.0.1:{port}").parse().unwrap(),
        ..ServerConfig::default()
    };
    let start = || async {
        let (bank, _) = two_skill_bank(cfg(), cfg()).await;
        Server::bind(std::sync::Arc::new(bank), config.clone())
            .await
            .unwrap()
            .spawn()
    };
    let server = start().await;
    let cc = ClientConfig {
        connect_timeout: Duration::from_secs(2),
        ..ClientConfig::default()
    };
    let mut c = Client::connect(&format!("127.0.0.1:{port}"), cc)
        .await
        .unwrap();
    let r = c.infer(&observation("pick_knife")).await.unwrap();
    assert_eq!(r.rest.get("step"), Some(&Value::Int(1)));
    within(15, "shutdown", server.shutdown()).await.unwrap();

    // Bank down: a clear connection error, quickly.
    let err = within(
        10,
        "call to a stopped bank",
        c.infer(&observation("pick_knife")),
    )
    .await
    .unwrap_err();
    assert!(err.is_disconnect(), "{err}");
    assert!(
        err.to_string().contains(&format!("127.0.0.1:{port}")),
        "{err}"
    );

    // Bank back: the client reconnects by itself; the run starts over.
    let server = start().await;
    let r = within(
        10,
        "call after restart",
        c.infer(&observation("pick_knife")),
    )
    .await
    .unwrap();
    assert_eq!(r.rest.get("step"), Some(&Value::Int(1)));
    // A restart between two calls is also bridged (connection dropped, resent once).
    within(15, "shutdown", server.shutdown()).await.unwrap();
    let server = start().await;
    let r = within(
        10,
        "call across restart",
        c.infer(&observation("pick_knife")),
    )
    .await
    .unwrap();
    assert_eq!(r.rest.get("step"), Some(&Value::Int(1)));
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_and_idle_peers_are_dropped() {
    let (bank, _) = two_skill_bank(cfg(), cfg()).await;
    let config = ServerConfig {
        handshake_timeout: Duration::from_millis(300),
        idle_timeout: Some(Duration::from_millis(300)),
        ..ServerConfig::default()
    };
    let server = serve(bank, config).await;
    // A TCP peer that never sends its request head.
    let mut tcp = tokio::net::TcpStream::connect(server.local_addr())
        .await
        .unwrap();
    let mut buf = [0u8; 64];
    let n = within(5, "handshake timeout", tcp.read(&mut buf))
        .await
        .unwrap_or(0);
    assert_eq!(n, 0, "closed without an answer");
    // A websocket peer that sends nothing after the metadata.
    let raw = within(5, "idle timeout", raw_exchange(&url(&server), vec![])).await;
    assert!(raw.replies.is_empty());
    let (mut ws, _) = tokio_tungstenite::connect_async(url(&server))
        .await
        .unwrap();
    use futures_util::StreamExt;
    let mut closed = None;
    within(5, "idle close", async {
        while let Some(Ok(m)) = ws.next().await {
            if let Message::Close(f) = m {
                closed = f.map(|f| (u16::from(f.code), f.reason.to_string()));
                break;
            }
        }
    })
    .await;
    assert_eq!(closed, Some((1000, "idle timeout".to_owned())));
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn healthz_and_api_key() {
    let (bank, _) = two_skill_bank(cfg(), cfg()).await;
    let config = ServerConfig {
        api_key: Some("s3cret".into()),
        ..ServerConfig::default()
    };
    let server = serve(bank, config).await;
    let mut tcp = tokio::net::TcpStream::connect(server.local_addr())
        .await
        .unwrap();
    tcp.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n")
        .await
        .unwrap();
    let mut resp = String::new();
    within(5, "healthz", tcp.read_to_string(&mut resp))
        .await
        .unwrap();
    assert!(resp.starts_with("HTTP/1.1 200 OK"), "{resp}");
    assert!(resp.ends_with("\r\n\r\nOK\n"), "{resp}");

    let err = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap_err();
    assert!(err.to_string().contains("401"), "{err}");
    let keyed = ClientConfig {
        api_key: Some("s3cret".into()),
        ..ClientConfig::default()
    };
    let mut c = Client::connect(&url(&server), keyed).await.unwrap();
    assert!(c.infer(&observation("pick_knife")).await.is_ok());
    server.shutdown().await.unwrap();

    // Not loopback without a key: refused before binding anything.
    let (bank, _) = two_skill_bank(cfg(), cfg()).await;
    let open = ServerConfig {
        addr: "0.0.0.0:0".parse().unwrap(),
        ..ServerConfig::default()
    };
    let e = Server::bind(std::sync::Arc::new(bank), open)
        .await
        .err()
        .unwrap();
    assert!(matches!(e, ServerError::ApiKeyRequired { .. }), "{e}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pings_are_answered_during_a_long_call() {
    use futures_util::{SinkExt, StreamExt};
    let delay = ScriptedConfig {
        delay: Duration::from_millis(600),
        ..cfg()
    };
    let (bank, _) = two_skill_bank(delay, cfg()).await;
    let server = serve(bank, ServerConfig::default()).await;
    let (mut ws, _) = tokio_tungstenite::connect_async(url(&server))
        .await
        .unwrap();
    assert!(matches!(ws.next().await, Some(Ok(Message::Binary(_)))));
    ws.send(Message::binary(encode(&observation("pick_knife")).unwrap()))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    ws.send(Message::Ping(b"alive?".to_vec().into()))
        .await
        .unwrap();
    // The pong must come while the backend is still busy, before the reply.
    let first = within(5, "pong", async {
        loop {
            match ws.next().await {
                Some(Ok(Message::Pong(p))) => break ("pong", p.to_vec()),
                Some(Ok(Message::Binary(_))) => break ("reply", vec![]),
                Some(Ok(_)) => continue,
                other => panic!("{other:?}"),
            }
        }
    })
    .await;
    assert_eq!(first, ("pong", b"alive?".to_vec()));
    let reply = within(5, "reply", ws.next()).await;
    assert!(matches!(reply, Some(Ok(Message::Binary(_)))), "{reply:?}");
    server.shutdown().await.unwrap();
}

/// A request's `robot_seconds` is the clock of the time limit: a robot slower than real
/// time (a simulator) is not cut short by wall time, and its own time ends the run.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_time_limit_counts_the_robots_time_when_it_is_sent() {
    let (spec, b, _stats) = scripted(
        "pick_knife",
        "Pick up the knife",
        ScriptedConfig {
            delay: Duration::from_millis(150),
            ..cfg()
        },
    );
    let spec = with_limits(spec, 100, 0.5);
    let bank = Bank::builder().skill(spec, b).build().await.unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let mut c = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap();
    let at = |t: f64| {
        let mut o = observation("pick_knife");
        o.insert("robot_seconds", Value::Float(t));
        o
    };
    // Six calls of 150 ms: 0.9 s of wall time, past the 0.5 s limit, but only 0.1 s of
    // the robot's.
    for i in 0..6 {
        let r = within(5, "call", c.infer(&at(0.02 * i as f64)))
            .await
            .unwrap();
        assert!(!r.done, "call {i}: {:?}", r.done_reason);
    }
    let r = within(5, "late call", c.infer(&at(0.5))).await.unwrap();
    assert!(r.done);
    assert_eq!(r.done_reason.as_deref(), Some("time_limit"));
    assert_eq!(r.actions.shape(), &[0, 6]);
    // A time past any duration ends the run too (the bank does not fall over).
    let r = within(5, "call at 1e30 s", c.infer(&at(1e30)))
        .await
        .unwrap();
    assert_eq!(r.done_reason.as_deref(), Some("time_limit"));
    // A bad value is refused, naming the key.
    let mut bad = observation("pick_knife");
    bad.insert("robot_seconds", Value::Float(-1.0));
    let e = within(5, "bad call", c.infer(&bad)).await.unwrap_err();
    assert!(e.to_string().contains("robot_seconds"), "{e}");
    server.shutdown().await.unwrap();
}
