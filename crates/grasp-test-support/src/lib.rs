//! Helpers shared by grasp's tests (a dev-dependency only, never part of a build).
//!
//! - [`tools_wanted`]: the one switch for the tests that need a tool outside the Rust
//!   toolchain (the Python of `.venv` and `.venv-lerobot` with Fast Downward, VAL,
//!   openpi-client, LeRobot and the onnxruntime wheel; ffmpeg; node with playwright-core
//!   and Chromium). Plain `cargo test` on a fresh clone passes with only a Rust toolchain;
//!   `scripts/test` sets [`TOOLS_VAR`] and then such a test fails, never skips, when its
//!   tool is missing.
//! - [`replay_corpus`]: runs a fuzz target's committed corpus (`fuzz/corpus/<target>/` at
//!   the top of the repository) through the target's checks on the stable toolchain
//!   (`tests/fuzz_corpus.rs` of this crate does it for every target).

use std::io::Write;
use std::path::{Path, PathBuf};

/// The environment variable that asks for the tests that need outside tools: `1` runs
/// them, unset (or `0`) leaves them out. `scripts/test` sets it to `1`.
pub const TOOLS_VAR: &str = "GRASP_TEST_TOOLS";

/// Whether a test that needs `needs` (the outside tools, in a few words) runs: `true`
/// when [`TOOLS_VAR`] is `1`; otherwise it prints a one-line note on stderr naming the
/// variable and returns `false`, and the test returns early:
///
/// ```no_run
/// if !grasp_test_support::tools_wanted("Fast Downward and VAL (.venv)") {
///     return;
/// }
/// ```
///
/// Once asked for, the test looks its tools up itself and fails when one is missing.
///
/// # Panics
///
/// When [`TOOLS_VAR`] has a value other than `0` or `1`, so that a typo does not leave the
/// tests out unseen.
pub fn tools_wanted(needs: &str) -> bool {
    match std::env::var_os(TOOLS_VAR) {
        Some(v) if v == "1" => true,
        None => not_run(needs),
        Some(v) if v == "0" || v.is_empty() => not_run(needs),
        Some(v) => panic!("{TOOLS_VAR}={} is neither 1 nor 0", v.to_string_lossy()),
    }
}

fn not_run(needs: &str) -> bool {
    let thread = std::thread::current();
    let test = thread.name().unwrap_or("this test");
    // Straight to the process's stderr, not through `eprintln!`, which the test harness
    // captures and shows only for a failing test: the note is for every run.
    let _ = writeln!(
        std::io::stderr(),
        "note: {test} not run: it needs {needs}; set {TOOLS_VAR}=1 to run it (scripts/test does)"
    );
    false
}

/// The top of the repository (the main workspace's folder).
pub fn workspace() -> PathBuf {
    // crates/grasp-test-support, two levels down.
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    crate_dir
        .ancestors()
        .nth(2)
        .unwrap_or(crate_dir)
        .to_path_buf()
}

/// The committed corpus of fuzz target `target`: `fuzz/corpus/<target>/` at the top of the
/// repository (the one cargo-fuzz workspace, `fuzz/`).
pub fn corpus_dir(target: &str) -> PathBuf {
    workspace().join("fuzz/corpus").join(target)
}

/// Runs `check` (the target's function in its crate's hidden `fuzzing` module) on every
/// file of [`corpus_dir`]`(target)`, in name order.
///
/// # Panics
///
/// Naming the first file whose checks panic, or when the corpus is missing or empty.
pub fn replay_corpus(target: &str, check: impl Fn(&[u8]) + std::panic::RefUnwindSafe) {
    let dir = corpus_dir(target);
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    assert!(!entries.is_empty(), "no corpus in {}", dir.display());
    for path in entries {
        let data = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if std::panic::catch_unwind(|| check(&data)).is_err() {
            panic!(
                "corpus file {} fails the checks of fuzz target {target}",
                path.display()
            );
        }
    }
}
