//! Replays the committed corpora of the `informative` and `meta` fuzz targets
//! (`fuzz/corpus/<target>`, minimised by `cargo fuzz cmin`) through the targets'
//! checks, on the stable toolchain, so that `cargo test` keeps what the fuzzers found
//! covered without nightly.

use std::path::Path;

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
fn informative_corpus_replays() {
    replay("informative", grasp_perceive::fuzzing::informative);
}

#[test]
fn meta_corpus_replays() {
    replay("meta", grasp_perceive::fuzzing::meta);
}
