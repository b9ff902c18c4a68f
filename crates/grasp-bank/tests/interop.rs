//! openpi's Python client (openpi-client's `WebsocketClientPolicy`, from the venv)
//! against the Rust bank: metadata, a 224x224x3 u8 image + 6-float state + `skill`
//! in, a [50, 6] float32 chunk out; prompt matching; done; the error path.

mod common;

use common::*;
use grasp_bank::{Bank, ScriptedConfig};
use grasp_openpi::ServerConfig;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn python_openpi_client_talks_to_the_bank() {
    if !grasp_test_support::tools_wanted("openpi-client in .venv (GRASP_PYTHON)") {
        return;
    }
    let py = python();
    let (knife, kb, _) = scripted(
        "pick_knife",
        "Pick up the knife from the table",
        ScriptedConfig {
            echo_state: true,
            ..ScriptedConfig::default()
        },
    );
    let (mut right, rb, _) = scripted(
        "place_right",
        "Place the object to the right of the plate",
        ScriptedConfig {
            done_after: Some(2),
            done_reason: "effects_seen".into(),
            ..ScriptedConfig::default()
        },
    );
    right.effects = vec![grasp_bank::Literal::parse("right_of(?o, ?p)").unwrap()];
    right.parameters = vec![
        grasp_bank::TypedName::new("?o", "movable"),
        grasp_bank::TypedName::new("?p", "plate"),
    ];
    let mut knife = knife;
    knife.parameters = vec![
        grasp_bank::TypedName::new("?h", "hand"),
        grasp_bank::TypedName::new("?o", "knife"),
    ];
    knife.effects = vec![grasp_bank::Literal::parse("holding(?h, ?o)").unwrap()];
    let bank = Bank::builder()
        .skill(knife, kb)
        .skill(right, rb)
        .build()
        .await
        .unwrap();
    let server = serve(bank, ServerConfig::default()).await;
    let port = server.local_addr().port().to_string();

    let out = within(
        60,
        "python client",
        tokio::process::Command::new(&py)
            .arg(script("interop_client.py"))
            .arg(&port)
            .kill_on_drop(true)
            .output(),
    )
    .await
    .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "python client failed:\n{stderr}");
    let line = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value =
        serde_json::from_str(line.trim()).unwrap_or_else(|e| panic!("{e}: {line}"));

    assert_eq!(v["server"], "grasp-bank");
    assert_eq!(
        v["skills"],
        serde_json::json!(["pick_knife", "place_right"])
    );
    assert_eq!(v["first_instruction"], "Pick up the knife from the table");
    assert_eq!(v["first_effects"], serde_json::json!(["(holding ?h ?o)"]));
    assert_eq!(v["shape"], serde_json::json!([50, 6]));
    assert_eq!(v["dtype"], "<f4");
    let row: Vec<f64> = serde_json::from_value(v["first_row"].clone()).unwrap();
    let want = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5];
    assert!(
        row.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6),
        "{row:?}"
    );
    assert_eq!(v["done"], false);
    assert_eq!(v["done_reason"], serde_json::Value::Null);
    assert_eq!(v["skill"], "pick_knife");
    assert_eq!(v["step"], 1);
    assert_eq!(v["timing_keys"], serde_json::json!(["infer_ms"]));
    assert_eq!(v["prompt_skill"], "place_right");
    assert_eq!(v["prompt_done"], serde_json::json!([false, null]));
    assert_eq!(
        v["prompt_done2"],
        serde_json::json!([true, "effects_seen", 2])
    );
    let unknown = v["unknown"].as_str().unwrap();
    assert!(
        unknown.contains("unknown skill \"pick_cup\"")
            && unknown.contains("pick_knife, place_right"),
        "{unknown}"
    );
    server.shutdown().await.unwrap();
}
