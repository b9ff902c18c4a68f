//! A backend replying NaN or infinite actions: whatever the backend, the bank refuses
//! the chunk with an error naming the skill, the backend and the first bad element, and
//! keeps serving. Servers listen on 127.0.0.1 only.

mod common;

use std::sync::Arc;

use common::*;
use grasp_bank::{
    Backend, BackendError, Bank, BoxFuture, NdArray, Session, SkillSpec, Step, Value,
};
use grasp_openpi::{encode, Client, ClientConfig, ServerConfig};
use tokio_tungstenite::tungstenite::Message;

/// A backend whose every reply is this chunk.
struct Fixed(NdArray);
struct FixedRun(NdArray);

impl Backend for Fixed {
    fn start<'a>(
        &'a self,
        _skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        let a = self.0.clone();
        Box::pin(async move { Ok(Box::new(FixedRun(a)) as Box<dyn Session>) })
    }
    fn describe(&self) -> String {
        "fixed chunk".into()
    }
}

impl Session for FixedRun {
    fn infer<'a>(&'a mut self, _obs: &'a Value) -> BoxFuture<'a, Result<Step, BackendError>> {
        let a = self.0.clone();
        Box::pin(async move { Ok(Step::actions(a)) })
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_non_finite_chunk_from_a_backend_fails_the_call_only() {
    let mut f32s = vec![0.5f32; 12];
    let mut cases: Vec<(NdArray, &str)> = Vec::new();
    for (x, text) in [
        (f32::NAN, "NaN"),
        (f32::INFINITY, "inf"),
        (f32::NEG_INFINITY, "-inf"),
    ] {
        f32s[7] = x;
        cases.push((NdArray::from_slice(vec![2, 6], &f32s).unwrap(), text));
    }
    // f64 beyond f32's range is infinite in the f32 chunk sent to the robot.
    let mut f64s = vec![0.5f64; 12];
    f64s[7] = 1e300;
    cases.push((NdArray::from_slice(vec![2, 6], &f64s).unwrap(), "inf"));
    for (chunk, text) in cases {
        let bank = Bank::builder()
            .skill(
                SkillSpec::new("pick_knife", "Pick up the knife"),
                Arc::new(Fixed(chunk)),
            )
            .skill(
                SkillSpec::new("ok", "Reply fine"),
                Arc::new(Fixed(NdArray::filled_f32(2, 6, 0.5))),
            )
            .build()
            .await
            .unwrap();
        let server = serve(bank, ServerConfig::default()).await;
        let req = Message::binary(encode(&Value::map([("skill", "pick_knife".into())])).unwrap());
        let raw = within(10, "reply", raw_exchange(&url(&server), vec![req])).await;
        assert_eq!(
            (raw.replies.len(), raw.texts.len()),
            (0, 1),
            "{text}: the chunk was forwarded"
        );
        assert_eq!(
            raw.texts[0],
            format!(
                "skill \"pick_knife\" (fixed chunk): policy failed: actions[1, 1] is {text}: an action chunk must be finite"
            )
        );
        assert_eq!(raw.close_code, Some(1011));
        let mut c = Client::connect(&url(&server), ClientConfig::default())
            .await
            .unwrap();
        let ok = Value::map([("skill", "ok".into())]);
        assert!(c.infer(&ok).await.is_ok(), "still serving");
        server.shutdown().await.unwrap();
    }
}
