//! The toy robot end to end: its binary against a bank serving `skills.toml` in
//! this process, and its dependencies among grasp's crates (`grasp-orchestrator` alone).

use grasp_bank::{Bank, Registry};
use grasp_openpi::{Server, ServerConfig};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Command, Output};
use std::sync::Arc;

const MANIFEST_DIR: &str = env!("CARGO_MANIFEST_DIR");

/// Serves the example's skills (scripted backends) on a free loopback port, on a
/// runtime of its own, and runs the robot's binary against it with `args` after
/// the URL.
fn run_against_bank(args: &[&str]) -> Output {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let handle = rt.block_on(async {
        let registry = Registry::load(&Path::new(MANIFEST_DIR).join("skills.toml")).unwrap();
        let bank = Arc::new(Bank::builder().registry(registry).build().await.unwrap());
        let config = ServerConfig {
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            ..ServerConfig::default()
        };
        Server::bind(bank, config).await.unwrap().spawn()
    });
    let url = format!("ws://{}", handle.local_addr());
    let out = Command::new(env!("CARGO_BIN_EXE_example-robot"))
        .arg(&url)
        .args(args)
        .output()
        .unwrap();
    drop(handle);
    out
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn the_robot_reproduces_its_task_through_the_bank() {
    let o = run_against_bank(&[]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(
            "1. holding(hand_1, knife_2): right_of(knife_2, plate_3) -> left_of(knife_2, plate_3)\n   done [pick_knife ok, place_left ok]"
        ),
        "{stdout}"
    );
    // the orchestrator told the robot which instance each skill acts on
    assert!(
        stdout.contains("robot: pick_knife on knife_2 (node 2)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("robot: place_left on knife_2 (node 2)"),
        "{stdout}"
    );
    assert!(stdout.contains("1/1 actions done"), "{stdout}");
    assert!(stdout.contains("the knife is at 0.10"), "{stdout}");
}

#[test]
fn a_task_the_bank_has_no_skill_for_fails_and_a_bad_command_line_exits_2() {
    // a report-like stream line: the knife to the right of the plate (no place_right)
    let dir = std::env::temp_dir().join(format!("example-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let line = serde_json::json!({
        "version": 1,
        "trigger": {"subject": "hand_1", "predicate": "holding", "object": "knife_2"},
        "start_frame": 0, "end_frame": 30, "emitted_frame": 40, "confidence": 1.0,
        "pre": [{"subject": "knife_2", "predicate": "left_of", "object": "plate_3"}],
        "add": [{"subject": "knife_2", "predicate": "right_of", "object": "plate_3"}],
        "del": [{"subject": "knife_2", "predicate": "left_of", "object": "plate_3"}],
        "objects": {
            "hand_1": {"id": 1, "class": "hand", "kind": "agent"},
            "knife_2": {"id": 2, "class": "knife", "kind": "movable"},
            "plate_3": {"id": 3, "class": "plate", "kind": "static"}
        }
    });
    let path = dir.join("action.json");
    std::fs::write(&path, line.to_string()).unwrap();
    let o = run_against_bank(&[path.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("no skill: no skill brings about right_of(knife_2, plate_3)"),
        "{stdout}"
    );
    assert!(stdout.contains("0/1 actions done"), "{stdout}");
    let o = Command::new(env!("CARGO_BIN_EXE_example-robot"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("usage: example-robot <bank-url>"));
}

/// The promise of docs/phase2.md and ARCHITECTURE.md: a robot depends on `grasp-orchestrator` alone. Among the
/// workspace's crates (grasp's), the example's normal dependencies are exactly
/// `grasp-orchestrator`; the bank it is tested against, and the wire's server that serves
/// it, are dev-dependencies.
#[test]
fn the_robot_depends_on_grasp_run_alone() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .arg("--manifest-path")
        .arg(Path::new(MANIFEST_DIR).join("Cargo.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let packages = meta["packages"].as_array().unwrap();
    // --no-deps: the packages are the workspace's members
    let members: Vec<&str> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert!(members.contains(&"grasp-orchestrator") && members.contains(&"grasp-bank"));
    let robot = packages
        .iter()
        .find(|p| p["name"] == "example-robot")
        .expect("example-robot is a workspace member");
    let deps = robot["dependencies"].as_array().unwrap();
    let grasp = |kind: Option<&str>| -> Vec<&str> {
        let mut v: Vec<&str> = deps
            .iter()
            .filter(|d| d["kind"].as_str() == kind)
            .map(|d| d["name"].as_str().unwrap())
            .filter(|n| members.contains(n) || n.starts_with("grasp"))
            .collect();
        v.sort_unstable();
        v
    };
    assert_eq!(grasp(None), ["grasp-orchestrator"]);
    assert_eq!(grasp(Some("dev")), ["grasp-bank", "grasp-openpi"]);
}
