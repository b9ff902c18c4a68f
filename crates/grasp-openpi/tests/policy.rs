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
