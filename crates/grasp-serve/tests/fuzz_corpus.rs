//! Replays the committed corpus of the `served_frames` fuzz target
//! (`fuzz/corpus/served_frames`, minimised by `cargo fuzz cmin`) through the target's checks,
//! on the stable toolchain, so that `cargo test` keeps what the fuzzer found covered without
//! nightly.

use std::path::Path;

#[test]
fn served_frames_corpus_replays() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/served_frames");
    let mut n = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        let data = std::fs::read(&path).unwrap();
        if std::panic::catch_unwind(|| grasp_serve::fuzzing::served_frames(&data)).is_err() {
            panic!("corpus file {} fails the checks", path.display());
        }
        n += 1;
    }
    assert!(n > 0, "no corpus in {}", dir.display());
}
