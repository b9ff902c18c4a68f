//! Shared helpers of the bank's integration tests. Everything listens on 127.0.0.1.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Stdio;
use std::sync::Arc;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use grasp_bank::{Bank, Limits, ScriptedBackend, ScriptedConfig, ScriptedStats, SkillSpec};
use grasp_openpi::{NdArray, Server, ServerConfig, ServerHandle, Value};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, Command};
use tokio_tungstenite::tungstenite::Message;

/// The venv's python (or `GRASP_PYTHON`), checked to have openpi-client. Panics with a
/// clear message otherwise: these tests must fail, not skip, without it.
pub fn python() -> PathBuf {
    let p = std::env::var_os("GRASP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    assert!(
        p.exists(),
        "python not found at {} (set GRASP_PYTHON, or run scripts/setup-python to create .venv with openpi-client)",
        p.display()
    );
    let out = std::process::Command::new(&p)
        .args(["-c", "import openpi_client.websocket_client_policy, openpi_client.msgpack_numpy, websockets, numpy"])
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", p.display()));
    assert!(
        out.status.success(),
        "{} cannot import openpi_client (install it: scripts/setup-python, requirements openpi-client==0.1.2 and typing_extensions): {}",
        p.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    p
}

/// A test script under tests/py/.
pub fn script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/py")
        .join(name)
}

/// A scripted skill and its counters.
pub fn scripted(
    name: &str,
    instruction: &str,
    config: ScriptedConfig,
) -> (SkillSpec, Arc<ScriptedBackend>, Arc<ScriptedStats>) {
    let spec = SkillSpec::new(name, instruction);
    let b = Arc::new(ScriptedBackend::new(config));
    let stats = b.stats();
    (spec, b, stats)
}

/// Spec with limits.
pub fn with_limits(mut s: SkillSpec, max_steps: u32, max_seconds: f64) -> SkillSpec {
    s.limits = Limits {
        max_steps,
        max_seconds,
    };
    s
}

/// Serves a bank on 127.0.0.1:0.
pub async fn serve(bank: Bank, config: ServerConfig) -> ServerHandle {
    let config = ServerConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        ..config
    };
    Server::bind(Arc::new(bank), config).await.unwrap().spawn()
}

pub fn url(h: &ServerHandle) -> String {
    format!("ws://{}", h.local_addr())
}

/// A 224x224x3 u8 image, a 6-float state, and the skill.
pub fn observation(skill: &str) -> Value {
    let img: Vec<u8> = (0..224 * 224 * 3).map(|i| (i % 251) as u8).collect();
    Value::map([
        (
            "observation/image",
            NdArray::new(grasp_openpi::DType::U8, vec![224, 224, 3], img)
                .unwrap()
                .into(),
        ),
        (
            "observation/state",
            NdArray::from_slice(vec![6], &[0.0f32, 0.1, 0.2, 0.3, 0.4, 0.5])
                .unwrap()
                .into(),
        ),
        ("skill", skill.into()),
    ])
}

/// Bounds a test step.
pub async fn within<F: std::future::Future>(secs: u64, what: &str, f: F) -> F::Output {
    tokio::time::timeout(Duration::from_secs(secs), f)
        .await
        .unwrap_or_else(|_| panic!("{what}: not done within {secs} s"))
}

/// What a raw websocket exchange saw after the metadata: frames until the close.
#[derive(Debug)]
pub struct Raw {
    pub replies: Vec<Value>,
    pub texts: Vec<String>,
    pub close_code: Option<u16>,
}

/// Connects with a bare websocket, reads the metadata, sends `frames` one by one
/// (each waits for an answer or the close), and reports what came back.
pub async fn raw_exchange(url: &str, frames: Vec<Message>) -> Raw {
    let (mut ws, _) = tokio_tungstenite::connect_async(url)
        .await
        .expect("connect");
    match ws.next().await {
        Some(Ok(Message::Binary(_))) => {}
        other => panic!("expected metadata, got {other:?}"),
    }
    let mut raw = Raw {
        replies: vec![],
        texts: vec![],
        close_code: None,
    };
    'outer: for f in frames {
        if ws.send(f).await.is_err() {
            break;
        }
        loop {
            match ws.next().await {
                Some(Ok(Message::Binary(b))) => {
                    raw.replies.push(grasp_openpi::decode(&b).unwrap());
                    break;
                }
                Some(Ok(Message::Text(t))) => raw.texts.push(t.to_string()),
                Some(Ok(Message::Close(c))) => {
                    raw.close_code = c.map(|c| u16::from(c.code));
                    break 'outer;
                }
                Some(Ok(_)) => {}
                Some(Err(_)) | None => break 'outer,
            }
        }
    }
    raw
}

/// A python openpi-compatible server (tests/py/openpi_server.py) on a free port.
pub struct PyServer {
    pub child: Child,
    pub port: u16,
}

impl PyServer {
    pub async fn start(args: &[&str]) -> PyServer {
        let mut child = Command::new(python())
            .arg(script("openpi_server.py"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .kill_on_drop(true)
            .spawn()
            .expect("spawn python server");
        let stdout = child.stdout.take().unwrap();
        let mut lines = BufReader::new(stdout).lines();
        let port = within(30, "python server start", async {
            loop {
                let line = lines
                    .next_line()
                    .await
                    .unwrap()
                    .expect("python server exited before listening");
                if let Some(p) = line.strip_prefix("PORT ") {
                    break p.trim().parse::<u16>().unwrap();
                }
            }
        })
        .await;
        PyServer { child, port }
    }

    pub fn url(&self) -> String {
        format!("ws://127.0.0.1:{}", self.port)
    }

    pub async fn stop(mut self) {
        let _ = self.child.kill().await;
    }
}
