//! Hostile numbers and names: huge widths, horizons and times in a registry or a
//! backend's options, a backend replying a huge chunk, duplicate instructions, and
//! Rust debug text in the errors a client gets. Servers listen on 127.0.0.1 only.

mod common;

use std::sync::Arc;

use common::*;
use grasp_bank::{
    Backend, BackendError, Bank, BoxFuture, Registry, ScriptedBackend, ScriptedConfig, Session,
    SkillSpec, Step,
};
use grasp_openpi::{encode, Client, ClientConfig, NdArray, ServerConfig, Value};
use tokio_tungstenite::tungstenite::Message;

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

// ---- bug 2: bounded sizes --------------------------------------------------------

const BASE: &str =
    "[[skill]]\nname = \"pick_knife\"\ninstruction = \"Pick up the knife\"\nbackend = \"scripted\"\n";

#[test]
fn huge_action_dim_and_max_seconds_are_registry_errors() {
    let e = Registry::from_toml_str(&format!("{BASE}action_dim = 100000000000\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("skill \"pick_knife\": action_dim:") && e.contains("4096"),
        "{e}"
    );
    let e = Registry::from_toml_str(&format!("[defaults]\naction_dim = 100000000000\n{BASE}"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("defaults.action_dim") && e.contains("4096"),
        "{e}"
    );
    // A time limit Duration cannot hold would panic at the first call.
    let e = Registry::from_toml_str(&format!("{BASE}limits = {{ max_seconds = 1e300 }}\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("skill \"pick_knife\": limits.max_seconds:") && e.contains("86400"),
        "{e}"
    );
    // The same bounds hold for specs built in code.
    let mut s = SkillSpec::new("a", "b");
    s.action_dim = 1 << 40;
    let e = Registry::new(vec![s]).unwrap_err().to_string();
    assert!(e.contains("action_dim") && e.contains("4096"), "{e}");
}

async fn build_err(toml_text: &str) -> String {
    let r = Registry::from_toml_str(toml_text).unwrap();
    match Bank::builder().registry(r).build().await {
        Ok(_) => panic!("built a bank from {toml_text}"),
        Err(e) => e.to_string(),
    }
}

#[tokio::test]
async fn huge_scripted_chunks_are_refused_at_load_time() {
    let with = |opts: &str| {
        BASE.replace(
            "\"scripted\"",
            &format!("{{ kind = \"scripted\", {opts} }}"),
        )
    };
    let e = build_err(&with("horizon = 100000000000")).await;
    assert!(
        e.contains("pick_knife") && e.contains("backend.horizon") && e.contains("10000"),
        "{e}"
    );
    let e = build_err(&with("dim = 100000000000")).await;
    assert!(
        e.contains("pick_knife") && e.contains("backend.dim") && e.contains("4096"),
        "{e}"
    );
    // Each within its bound, but the chunk is too big.
    let e = build_err(&with("horizon = 10000, dim = 4096")).await;
    assert!(e.contains("pick_knife") && e.contains("1048576"), "{e}");
    let e = build_err(&with("delay_ms = 1e300")).await;
    assert!(e.contains("backend.delay_ms"), "{e}");
    // The width may come from the skill's action_dim.
    let e = build_err(&format!("{}action_dim = 4096\n", with("horizon = 1000"))).await;
    assert!(e.contains("1048576"), "{e}");
}

#[tokio::test]
async fn an_openpi_timeout_duration_cannot_hold_is_refused() {
    let text = BASE.replace(
        "\"scripted\"",
        "{ kind = \"openpi\", url = \"ws://127.0.0.1:1\", connect_timeout_s = 1e300 }",
    );
    let e = build_err(&text).await;
    assert!(
        e.contains("pick_knife") && e.contains("backend.connect_timeout_s"),
        "{e}"
    );
}

/// A backend whose reply carries a chunk of any shape.
struct Huge(Vec<usize>);
struct HugeRun(Vec<usize>);

impl Backend for Huge {
    fn start<'a>(
        &'a self,
        _skill: &'a SkillSpec,
    ) -> BoxFuture<'a, Result<Box<dyn Session>, BackendError>> {
        let shape = self.0.clone();
        Box::pin(async move { Ok(Box::new(HugeRun(shape)) as Box<dyn Session>) })
    }
    fn describe(&self) -> String {
        "huge".into()
    }
}

impl Session for HugeRun {
    fn infer<'a>(&'a mut self, _obs: &'a Value) -> BoxFuture<'a, Result<Step, BackendError>> {
        let n: usize = self.0.iter().product();
        let a = NdArray::new(grasp_openpi::DType::U8, self.0.clone(), vec![0u8; n]).unwrap();
        Box::pin(async move { Ok(Step::actions(a)) })
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_backend_reply_over_the_chunk_bounds_fails_the_call_only() {
    for (shape, bound) in [
        (vec![20_000, 1], "10000"),
        (vec![1, 5000], "4096"),
        (vec![2000, 1000], "1048576"),
    ] {
        let bank = Bank::builder()
            .skill(
                SkillSpec::new("big", "Reply big"),
                Arc::new(Huge(shape.clone())),
            )
            .skill(
                SkillSpec::new("ok", "Reply fine"),
                Arc::new(Huge(vec![2, 6])),
            )
            .build()
            .await
            .unwrap();
        let server = serve(bank, ServerConfig::default()).await;
        let req = Message::binary(encode(&Value::map([("skill", "big".into())])).unwrap());
        let raw = within(10, "big reply", raw_exchange(&url(&server), vec![req])).await;
        assert_eq!(
            (raw.replies.len(), raw.texts.len()),
            (0, 1),
            "{shape:?}: replied instead of failing"
        );
        assert!(raw.texts[0].contains(bound), "{shape:?}: {}", raw.texts[0]);
        assert_no_debug_text(&raw.texts[0]);
        assert_eq!(raw.close_code, Some(1011));
        let mut c = Client::connect(&url(&server), ClientConfig::default())
            .await
            .unwrap();
        let ok = Value::map([("skill", "ok".into())]);
        assert!(c.infer(&ok).await.is_ok(), "still serving");
        server.shutdown().await.unwrap();
    }
}

/// Before the fix this aborted the whole process (a 2.4 TB allocation).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_code_built_huge_scripted_backend_cannot_take_the_server_down() {
    let huge = ScriptedConfig {
        horizon: 100_000_000_000,
        ..ScriptedConfig::default()
    };
    let spec = SkillSpec::new("big", "Reply big");
    match Bank::builder()
        .skill(spec, Arc::new(ScriptedBackend::new(huge)))
        .build()
        .await
    {
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains("big") && e.contains("10000"), "{e}");
        }
        Ok(bank) => {
            // Refused when the run starts at the latest.
            let server = serve(bank, ServerConfig::default()).await;
            let req = Message::binary(encode(&Value::map([("skill", "big".into())])).unwrap());
            let raw = within(10, "huge", raw_exchange(&url(&server), vec![req])).await;
            assert_eq!(raw.texts.len(), 1, "{raw:?}");
            assert!(raw.texts[0].contains("10000"), "{}", raw.texts[0]);
            server.shutdown().await.unwrap();
        }
    }
}

// ---- bug 4: duplicate instructions -------------------------------------------------

#[tokio::test]
async fn duplicate_instructions_are_registry_errors() {
    let two = format!(
        "{BASE}{}",
        BASE.replace("pick_knife", "grab_knife")
            .replace("Pick up the knife", "  pick up the KNIFE. ")
    );
    let e = Registry::from_toml_str(&two).unwrap_err().to_string();
    assert!(
        e.contains("\"pick_knife\"") && e.contains("\"grab_knife\"") && e.contains("instruction"),
        "{e}"
    );
    let a = SkillSpec::new("a", "Pick up the knife");
    let b = SkillSpec::new("b", "Pick up the knife");
    let e = Registry::new(vec![a.clone(), b.clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"a\"") && e.contains("\"b\""), "{e}");
    let r = Bank::builder()
        .skill(a, Arc::new(ScriptedBackend::new(ScriptedConfig::default())))
        .skill(b, Arc::new(ScriptedBackend::new(ScriptedConfig::default())))
        .build()
        .await;
    let e = match r {
        Ok(_) => panic!("built a bank with duplicate instructions"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("\"a\"") && e.contains("\"b\""), "{e}");
}

// ---- bug 5: no Rust debug text in messages ----------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn backend_errors_reach_the_client_without_debug_text() {
    let failing = ScriptedConfig {
        fail_at: Some(1),
        ..ScriptedConfig::default()
    };
    for dim in [None, Some(4)] {
        let bank = one_skill_bank(ScriptedConfig {
            dim,
            ..failing.clone()
        })
        .await;
        let server = serve(bank, ServerConfig::default()).await;
        let req = Message::binary(encode(&observation("pick_knife")).unwrap());
        let raw = within(10, "failing", raw_exchange(&url(&server), vec![req])).await;
        assert_eq!(raw.texts.len(), 1, "{raw:?}");
        assert!(
            raw.texts[0].contains("scripted failure"),
            "{}",
            raw.texts[0]
        );
        assert_no_debug_text(&raw.texts[0]);
        server.shutdown().await.unwrap();
    }
}
