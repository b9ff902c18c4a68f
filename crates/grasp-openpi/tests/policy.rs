//! The server with a policy of its own (no bank): metadata on connect, one reply per
//! request in order, the session's error text then close 1011, requests that are not
//! a msgpack map refused by the server, and the session ended when the client leaves,
//! also in the middle of a call.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use grasp_openpi::{
    encode, Client, ClientConfig, ClientError, NdArray, Policy, PolicySession, Server,
    ServerConfig, ServerHandle, Value,
};

/// Counts its calls per connection; `fail` fails, `wait` never answers.
struct Counter {
    metadata: Value,
    ended: Arc<AtomicUsize>,
}

struct CounterSession {
    calls: i64,
    ended: Arc<AtomicUsize>,
}

#[derive(Debug)]
struct Refused(String);

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "refused: {}", self.0)
    }
}

impl Policy for Counter {
    type Session = CounterSession;

    fn metadata(&self) -> &Value {
        &self.metadata
    }

    fn connect(self: &Arc<Self>) -> CounterSession {
        CounterSession {
            calls: 0,
            ended: self.ended.clone(),
        }
    }
}

impl PolicySession for CounterSession {
    type Error = Refused;

    async fn call(&mut self, request: Value) -> Result<Value, Refused> {
        self.calls += 1;
        if let Some(why) = request.get("fail").and_then(Value::as_str) {
            return Err(Refused(why.to_owned()));
        }
        if request.get("wait").is_some() {
            std::future::pending::<()>().await;
        }
        Ok(Value::map([
            ("actions", NdArray::filled_f32(1, 2, 0.5).into()),
            ("calls", Value::from(self.calls)),
        ]))
    }

    async fn end(&mut self) {
        self.ended.fetch_add(1, Ordering::SeqCst);
    }
}

async fn serve() -> (ServerHandle, Arc<AtomicUsize>) {
    let ended = Arc::new(AtomicUsize::new(0));
    let policy = Arc::new(Counter {
        metadata: Value::map([("server", Value::from("counter"))]),
        ended: ended.clone(),
    });
    let config = ServerConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        ..ServerConfig::default()
    };
    let h = Server::bind(policy, config).await.unwrap().spawn();
    (h, ended)
}

fn no_reconnect() -> ClientConfig {
    ClientConfig {
        auto_reconnect: false,
        ..ClientConfig::default()
    }
}

async fn ended_soon(ended: &AtomicUsize, n: usize) {
    for _ in 0..200 {
        if ended.load(Ordering::SeqCst) == n {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("{} sessions ended, not {n}", ended.load(Ordering::SeqCst));
}

#[tokio::test]
async fn a_policy_of_its_own_is_served() {
    let (h, ended) = serve().await;
    let url = format!("ws://{}", h.local_addr());
    let mut c = Client::connect(&url, no_reconnect()).await.unwrap();
    assert_eq!(c.metadata().get("server"), Some(&Value::from("counter")));
    for n in 1..=3 {
        let r = c.infer(&Value::map([("x", Value::Int(1))])).await.unwrap();
        assert_eq!(r.actions.shape(), &[1, 2]);
        assert_eq!(r.rest.get("calls"), Some(&Value::Int(n)));
    }
    // The session's error: its text, then close 1011.
    let e = c
        .infer(&Value::map([("fail", Value::from("no"))]))
        .await
        .unwrap_err();
    assert!(
        matches!(&e, ClientError::Server(t) if t == "refused: no"),
        "{e}"
    );
    ended_soon(&ended, 1).await;
    // A new connection is a new session.
    let mut c = Client::connect(&url, no_reconnect()).await.unwrap();
    let r = c.infer(&Value::map([("x", Value::Nil)])).await.unwrap();
    assert_eq!(r.rest.get("calls"), Some(&Value::Int(1)));
    c.close().await;
    ended_soon(&ended, 2).await;
    h.shutdown().await.unwrap();
}

#[tokio::test]
async fn the_server_refuses_what_is_not_a_map_and_ends_sessions_left_mid_call() {
    let (h, ended) = serve().await;
    let url = format!("ws://{}", h.local_addr());
    let mut c = Client::connect(&url, no_reconnect()).await.unwrap();
    let e = c
        .infer_bytes(encode(&Value::Int(3)).unwrap().into())
        .await
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("the observation must be a msgpack map, got int"),
        "{e}"
    );
    let mut c = Client::connect(&url, no_reconnect()).await.unwrap();
    let e = c
        .infer_bytes(vec![0xc1].into())
        .await
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cannot decode the observation: msgpack: invalid marker byte 0xc1 at byte 0"),
        "{e}"
    );
    ended_soon(&ended, 2).await;
    // A client that leaves while its call computes: the call is dropped, the
    // session ended.
    let mut c = Client::connect(
        &url,
        ClientConfig {
            call_timeout: Some(Duration::from_millis(200)),
            ..no_reconnect()
        },
    )
    .await
    .unwrap();
    let e = c
        .infer(&Value::map([("wait", Value::Bool(true))]))
        .await
        .unwrap_err();
    assert!(matches!(e, ClientError::Timeout { .. }), "{e}");
    drop(c);
    ended_soon(&ended, 3).await;
    h.shutdown().await.unwrap();
}

/// Issue 25: every robot that went away was logged as a "WebSocket protocol error".
/// A clean close and a peer that leaves without one are disconnects; a frame that
/// breaks the protocol stays a websocket error.
#[tokio::test]
async fn a_peer_that_leaves_is_a_disconnect_and_a_broken_frame_a_protocol_error() {
    use grasp_openpi::ServerEvent;
    use std::sync::Mutex;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let reasons: Arc<Mutex<Vec<String>>> = Arc::default();
    let log = reasons.clone();
    let ended = Arc::new(AtomicUsize::new(0));
    let policy = Arc::new(Counter {
        metadata: Value::map([("server", Value::from("counter"))]),
        ended: ended.clone(),
    });
    let config = ServerConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        ..ServerConfig::default()
    };
    let h = Server::bind(policy, config)
        .await
        .unwrap()
        .on_event(Arc::new(move |e| {
            if let ServerEvent::Disconnected { reason, .. } = e {
                log.lock().unwrap().push(reason.clone());
            }
        }))
        .spawn();
    let url = format!("ws://{}", h.local_addr());
    // A clean close.
    let c = Client::connect(&url, no_reconnect()).await.unwrap();
    c.close().await;
    ended_soon(&ended, 1).await;
    // Gone without a close (the process ended).
    let c = Client::connect(&url, no_reconnect()).await.unwrap();
    drop(c);
    ended_soon(&ended, 2).await;
    // A client frame without a mask: a real protocol error.
    let mut s = tokio::net::TcpStream::connect(h.local_addr())
        .await
        .unwrap();
    s.write_all(
        b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
          Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
    )
    .await
    .unwrap();
    let mut buf = vec![0u8; 4096];
    let n = s.read(&mut buf).await.unwrap();
    assert!(
        buf[..n].starts_with(b"HTTP/1.1 101"),
        "{:?}",
        String::from_utf8_lossy(&buf[..n])
    );
    s.write_all(&[0x82, 0x01, 0x00]).await.unwrap();
    ended_soon(&ended, 3).await;
    let reasons = reasons.lock().unwrap().clone();
    assert_eq!(reasons[0], "client closed", "{reasons:?}");
    assert_eq!(
        reasons[1], "the client left without a websocket close",
        "{reasons:?}"
    );
    assert!(
        reasons[2].starts_with("websocket error: WebSocket protocol error: "),
        "{reasons:?}"
    );
    h.shutdown().await.unwrap();
}
