//! Replays the committed corpus of the fuzz target (`fuzz/corpus/<target>`, minimised by
//! `cargo fuzz cmin`) through the target's checks (`grasp_bank::fuzzing`), on the stable
//! toolchain, so that `cargo test` keeps what the fuzzers found covered without nightly.
//! The wire's targets (`codec`, `http_head`) replay in grasp-openpi.

use std::path::Path;

/// Runs `check` on every file of `fuzz/corpus/<target>`, in name order; fails naming the
/// first file whose checks panic, or when the corpus is missing or empty.
fn replay(target: &str, check: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut n = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        let data = std::fs::read(&path).unwrap();
        if std::panic::catch_unwind(|| check(&data)).is_err() {
            panic!("corpus file {} fails the checks", path.display());
        }
        n += 1;
    }
    assert!(n > 0, "no corpus in {}", dir.display());
}

#[test]
fn registry_toml_corpus_replays() {
    replay("registry_toml", grasp_bank::fuzzing::registry_toml);
}
