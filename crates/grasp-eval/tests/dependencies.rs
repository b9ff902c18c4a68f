//! The scorers link the libraries alone: neither grasp-eval nor the Python extension
//! (`python/`, a cargo workspace of its own) depends, directly or not, through normal
//! dependencies (dev and build ones aside), on the policy bank, the server, the
//! orchestrator, the simulator, the experiments, the CLI, tokio or ONNX Runtime.
//! (Issue 24: `import grasp` linked all 15 crates and ONNX Runtime's loader.)

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Whether a package must not be linked into a scorer: the crates of Phase II and of the
/// tools, tokio and everything of its family, and ONNX Runtime's bindings.
fn forbidden(name: &str) -> bool {
    matches!(
        name,
        "grasp-bank"
            | "grasp-serve"
            | "grasp-orchestrator"
            | "grasp-sim"
            | "grasp-sim-robot"
            | "grasp-experiments"
            | "grasp-perceive"
            | "grasp-cli"
            | "ort"
    ) || name.starts_with("tokio")
        || name.starts_with("ort-")
}

/// The names of the packages `package` of the workspace of `manifest` depends on through
/// normal dependencies, directly or not, as `cargo metadata` resolves them (every target
/// platform).
fn normal_dependencies(manifest: &Path, package: &str) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked"])
        .arg("--manifest-path")
        .arg(manifest)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "cargo metadata --manifest-path {}: {}",
        manifest.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let name: BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    let nodes: BTreeMap<&str, &serde_json::Value> = meta["resolve"]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| (n["id"].as_str().unwrap(), n))
        .collect();
    let start = meta["workspace_members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|id| id.as_str().unwrap())
        .find(|id| name[id] == package)
        .unwrap_or_else(|| panic!("{package} is not a member of {}", manifest.display()));
    let mut seen = BTreeSet::new();
    let mut todo = vec![start];
    while let Some(id) = todo.pop() {
        for d in nodes[id]["deps"].as_array().unwrap() {
            let normal = d["dep_kinds"]
                .as_array()
                .unwrap()
                .iter()
                .any(|k| k["kind"].is_null());
            let dep = d["pkg"].as_str().unwrap();
            if normal && seen.insert(dep) {
                todo.push(dep);
            }
        }
    }
    seen.iter().map(|id| name[id].to_owned()).collect()
}

fn check(manifest: &Path, package: &str, expected: &[&str]) {
    let deps = normal_dependencies(manifest, package);
    let bad: Vec<&String> = deps.iter().filter(|d| forbidden(d)).collect();
    assert!(
        bad.is_empty(),
        "{package} depends on {bad:?}: the scorers and the Python extension keep to the libraries"
    );
    for e in expected {
        assert!(deps.contains(*e), "{package} no longer depends on {e}");
    }
}

#[test]
fn grasp_eval_links_no_server_simulator_tokio_or_onnx_runtime() {
    check(
        &root().join("Cargo.toml"),
        "grasp-eval",
        &["grasp-core", "grasp-domain", "grasp-plan"],
    );
}

#[test]
fn the_python_extension_links_the_libraries_only() {
    check(
        &root().join("python/Cargo.toml"),
        "grasp-python",
        &[
            "grasp-core",
            "grasp-domain",
            "grasp-learn",
            "grasp-track",
            "grasp-plan",
            "grasp-eval",
            "pyo3",
        ],
    );
}

/// The check itself sees a forbidden dependency where there is one: the CLI links the
/// server, tokio and ONNX Runtime.
#[test]
fn the_check_sees_the_cli_link_everything() {
    let deps = normal_dependencies(&root().join("Cargo.toml"), "grasp-cli");
    for d in ["grasp-serve", "tokio", "ort", "grasp-eval"] {
        assert!(deps.contains(d), "grasp-cli: {d} missing from {deps:?}");
    }
}
