//! `grasp sim-robot` against servers that misbehave: a policy of the test's own on
//! the openpi wire (grasp-openpi's server), the real binary as the robot.

mod common;
use common::*;
use grasp_openpi::{NdArray, Policy, PolicySession, Server, ServerConfig, ServerEvent, Value};
use std::sync::{Arc, Mutex};

/// Replies to every request with the same chunk; the third says done.
struct Fixed {
    metadata: Value,
    chunk: NdArray,
}

struct FixedSession(NdArray, u32);

impl Policy for Fixed {
    type Session = FixedSession;
    fn metadata(&self) -> &Value {
        &self.metadata
    }
    fn connect(self: &Arc<Self>) -> FixedSession {
        FixedSession(self.chunk.clone(), 0)
    }
}

impl PolicySession for FixedSession {
    type Error = String;
    async fn call(&mut self, _request: Value) -> Result<Value, String> {
        self.1 += 1;
        let done = self.1 == 3;
        let actions = if done {
            NdArray::filled_f32(0, 6, 0.0)
        } else {
            self.0.clone()
        };
        Ok(Value::map([
            ("actions", actions.into()),
            ("done", Value::Bool(done)),
        ]))
    }
}

/// Runs `grasp sim-robot` against a server replying `chunk`; its output and the
/// server's disconnect reasons.
fn against(chunk: NdArray) -> (std::process::Output, Vec<String>) {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let reasons: Arc<Mutex<Vec<String>>> = Arc::default();
    let log = reasons.clone();
    let h = rt.block_on(async {
        let policy = Arc::new(Fixed {
            metadata: Value::map([("server", Value::from("fixed"))]),
            chunk,
        });
        let config = ServerConfig {
            addr: "127.0.0.1:0".parse().unwrap(),
            ..ServerConfig::default()
        };
        Server::bind(policy, config)
            .await
            .unwrap()
            .on_event(Arc::new(move |e| {
                if let ServerEvent::Disconnected { reason, .. } = e {
                    log.lock().unwrap().push(reason.clone());
                }
            }))
            .spawn()
    });
    let o = run(&[
        "sim-robot",
        "--server",
        &format!("ws://{}", h.local_addr()),
        "--no-noise",
    ]);
    rt.block_on(h.shutdown()).unwrap();
    let reasons = reasons.lock().unwrap().clone();
    (o, reasons)
}

/// Issue 25 row 16: `grasp sim-robot` ran NaN chunks and chunks of too few columns
/// and exited 0; now it refuses them, as `grasp-lerobot robot` does, and closes its
/// websocket on the way out (issue 25: it never sent a close).
#[test]
fn sim_robot_refuses_non_finite_and_narrow_chunks() {
    let mut values = vec![300.0f32; 12];
    values[7] = f32::NAN;
    let (o, reasons) = against(NdArray::from_slice(vec![2, 6], &values).unwrap());
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains(
            "episode 1 (seed 0): grasp serve sent a chunk with a non-finite value: actions[1, 1] is NaN"
        ),
        "{}",
        text(&o)
    );
    assert_eq!(reasons, ["client closed"]);
    let (o, _) = against(NdArray::from_slice(vec![3, 2], &[300.0f32; 6]).unwrap());
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains(
            "grasp serve sent actions of 2 values, the robot takes 6 (hand x, hand y, grip, then three unused)"
        ),
        "{}",
        text(&o)
    );
    values[7] = f32::INFINITY;
    let (o, _) = against(NdArray::from_slice(vec![2, 6], &values).unwrap());
    assert!(text(&o).contains("actions[1, 1] is inf"), "{}", text(&o));
}

/// Issue 25: `grasp sim-robot` never sent a websocket close, so every episode showed in
/// the server's log as a connection reset.
#[test]
fn sim_robot_closes_its_websocket_at_the_end() {
    let (o, reasons) = against(NdArray::filled_f32(2, 6, 300.0));
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(reasons, ["client closed"]);
    // Issue 25: "objects end fork loading, ..." said where nothing is.
    assert!(
        text(&o).contains("objects end: fork in the loading area, knife in the loading area, spoon in the loading area"),
        "{}",
        text(&o)
    );
}

/// Issue 25: one action was "1 actions".
#[test]
fn one_action_is_one_action() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let o = run(&["sim", "--out", d, "--seed", "4", "--actions", "1"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains(" frames, 1 true action:"), "{}", text(&o));
    let o = run(&[
        "learn",
        &format!("{d}/frames.jsonl"),
        "--out",
        &format!("{d}/out"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(" frames, 1 action, 1 schema ("),
        "{}",
        text(&o)
    );
}
