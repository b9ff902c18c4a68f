//! Hostile peers and operators: blank API keys, sockets that never send a request,
//! every session slot taken, and the texts of errors and events. Real sockets are
//! on 127.0.0.1 only; every step is bounded in count and time.

mod common;

use std::sync::Arc;
use std::time::Duration;

use common::*;
use grasp_bank::{Backend, BackendError, Bank, ScriptedBackend, ScriptedConfig};
use grasp_openpi::{Client, ClientConfig, NdArray, Server, ServerConfig, ServerError};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

async fn one_skill_bank(config: ScriptedConfig) -> Bank {
    let (spec, b, _) = scripted("pick_knife", "Pick up the knife from the table", config);
    Bank::builder().skill(spec, b).build().await.unwrap()
}

/// Rust `Debug` output that must never reach a user.
fn assert_no_debug_text(text: &str) {
    for bad in ["Some(", "None", "Error {", " { ", "Ok(", "Err("] {
        assert!(!text.contains(bad), "debug text {bad:?} in: {text}");
    }
}

/// Sends a raw HTTP request and reads the whole answer.
async fn http(addr: std::net::SocketAddr, request: &str) -> String {
    let mut tcp = TcpStream::connect(addr).await.unwrap();
    tcp.write_all(request.as_bytes()).await.unwrap();
    let mut resp = Vec::new();
    within(5, request, tcp.read_to_end(&mut resp))
        .await
        .unwrap();
    String::from_utf8_lossy(&resp).into_owned()
}

const HEALTHZ: &str = "GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n";

// ---- bug 1: empty or blank API keys ----------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_blank_api_key_is_refused_like_a_missing_one() {
    // 192.0.2.1 (TEST-NET-1) is not loopback and not an address of this machine: the
    // bind must be refused before anything is tried, and nothing can ever listen.
    for key in ["", "   ", "\t"] {
        let bank = one_skill_bank(ScriptedConfig::default()).await;
        let open = ServerConfig {
            addr: "192.0.2.1:0".parse().unwrap(),
            api_key: Some(key.into()),
            ..ServerConfig::default()
        };
        let e = Server::bind(Arc::new(bank), open).await.err().unwrap();
        assert!(
            matches!(e, ServerError::ApiKeyRequired { .. }),
            "key {key:?}: {e}"
        );
        assert!(e.to_string().contains("non-blank API key"), "{e}");
    }
    // On loopback a blank key is no key: clients get in without one.
    let bank = one_skill_bank(ScriptedConfig::default()).await;
    let server = serve(
        bank,
        ServerConfig {
            api_key: Some(" ".into()),
            ..ServerConfig::default()
        },
    )
    .await;
    let mut c = within(
        5,
        "connect",
        Client::connect(&url(&server), ClientConfig::default()),
    )
    .await
    .unwrap();
    assert!(c.infer(&observation("pick_knife")).await.is_ok());
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_empty_key_header_never_gets_in() {
    let bank = one_skill_bank(ScriptedConfig::default()).await;
    let server = serve(
        bank,
        ServerConfig {
            api_key: Some("s3cret".into()),
            ..ServerConfig::default()
        },
    )
    .await;
    let upgrade = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
        Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
    for h in [
        "x-api-key:\r\n",
        "x-api-key:   \r\n",
        "Authorization: Bearer \r\n",
        "Authorization: Api-Key\r\n",
    ] {
        let r = http(server.local_addr(), &format!("{upgrade}{h}\r\n")).await;
        assert!(r.starts_with("HTTP/1.1 401"), "{h:?}: {r}");
    }
    server.shutdown().await.unwrap();
}

// ---- bug 3: idle sockets cannot starve /healthz or real clients --------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_pre_handshake_sockets_cannot_starve_health_or_clients() {
    let bank = one_skill_bank(ScriptedConfig::default()).await;
    let server = serve(bank, ServerConfig::default()).await;
    let addr = server.local_addr();
    assert!(addr.ip().is_loopback());
    // 100 sockets (more than the 64 connections) that never send a byte, within a
    // 10 s handshake timeout.
    let mut idle = Vec::new();
    for _ in 0..100 {
        idle.push(TcpStream::connect(addr).await.unwrap());
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    let r = http(addr, HEALTHZ).await;
    assert!(r.starts_with("HTTP/1.1 200 OK"), "{r}");
    let mut c = within(
        3,
        "client among idle sockets",
        Client::connect(&url(&server), ClientConfig::default()),
    )
    .await
    .unwrap();
    assert!(within(3, "call", c.infer(&observation("pick_knife")))
        .await
        .is_ok());
    // The oldest idle sockets were dropped to make room.
    let mut buf = [0u8; 16];
    let n = within(3, "oldest idle closed", idle[0].read(&mut buf))
        .await
        .unwrap_or(0);
    assert_eq!(n, 0);
    drop(idle);
    server.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn healthz_is_answered_when_every_session_slot_is_taken() {
    let bank = one_skill_bank(ScriptedConfig::default()).await;
    let server = serve(
        bank,
        ServerConfig {
            max_connections: 2,
            ..ServerConfig::default()
        },
    )
    .await;
    let mut held = Vec::new();
    for _ in 0..2 {
        held.push(
            Client::connect(&url(&server), ClientConfig::default())
                .await
                .unwrap(),
        );
    }
    let r = http(server.local_addr(), HEALTHZ).await;
    assert!(r.starts_with("HTTP/1.1 200 OK"), "{r}");
    // A third websocket client gets a 503 naming the bound.
    let e = Client::connect(&url(&server), ClientConfig::default())
        .await
        .unwrap_err();
    assert!(e.to_string().contains("503"), "{e}");
    let upgrade = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
        Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n";
    let r = http(server.local_addr(), upgrade).await;
    assert!(
        r.starts_with("HTTP/1.1 503") && r.contains("at most 2"),
        "{r}"
    );
    // A slot freed is a slot usable.
    held.pop().unwrap().close().await;
    let mut c = within(5, "freed slot", async {
        loop {
            match Client::connect(&url(&server), ClientConfig::default()).await {
                Ok(c) => break c,
                Err(_) => tokio::time::sleep(Duration::from_millis(20)).await,
            }
        }
    })
    .await;
    assert!(c.infer(&observation("pick_knife")).await.is_ok());
    server.shutdown().await.unwrap();
}

#[test]
fn error_and_event_texts_hold_no_debug_text() {
    use grasp_bank::{BankError, CallError, MatchError, RegistryError};
    use grasp_openpi::{ClientError, CodecError, ServerEvent};
    let peer: std::net::SocketAddr = "127.0.0.1:5000".parse().unwrap();
    let backend = || BackendError::Config {
        field: "horizon".into(),
        message: "must be at most 10000".into(),
    };
    let texts: Vec<String> = vec![
        RegistryError::Duplicate { name: "a".into() }.to_string(),
        RegistryError::DuplicateInstruction {
            first: "a".into(),
            second: "b".into(),
            instruction: "Pick".into(),
        }
        .to_string(),
        RegistryError::Empty.to_string(),
        BankError::Backend {
            skill: "a".into(),
            source: backend(),
        }
        .to_string(),
        BankError::UnknownKind {
            skill: "a".into(),
            kind: "sim".into(),
            known: vec!["openpi".into()],
        }
        .to_string(),
        CallError::Backend {
            skill: "a".into(),
            backend: ScriptedBackend::new(ScriptedConfig::default()).describe(),
            source: backend(),
        }
        .to_string(),
        CallError::Codec(CodecError::BadNdArray("x".into())).to_string(),
        ClientError::Codec(CodecError::Truncated(3)).to_string(),
        MatchError::Missing {
            known: vec!["a".into()],
        }
        .to_string(),
        NdArray::new(grasp_openpi::DType::F32, vec![2, 3], vec![0u8; 5])
            .unwrap_err()
            .to_string(),
        ScriptedBackend::new(ScriptedConfig {
            dim: Some(4),
            ..ScriptedConfig::default()
        })
        .describe(),
        ServerEvent::Connected { peer }.to_string(),
        ServerEvent::Http {
            peer,
            status: 0,
            detail: "handshake timed out".into(),
        }
        .to_string(),
        ServerEvent::CallFailed {
            peer,
            message: "x".into(),
        }
        .to_string(),
        ServerEvent::Disconnected {
            peer,
            reason: "client closed".into(),
        }
        .to_string(),
    ];
    for t in &texts {
        assert_no_debug_text(t);
    }
    assert_eq!(
        texts[11], "127.0.0.1:5000: connected",
        "events read as a log line"
    );
}
