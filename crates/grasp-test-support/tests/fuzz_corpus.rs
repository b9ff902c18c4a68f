//! Replays the committed corpus of every fuzz target (`fuzz/corpus/<target>/`, minimised by
//! `cargo fuzz cmin`) through the target's checks in its crate's hidden `fuzzing` module,
//! on the stable toolchain, so that `cargo test` keeps what the fuzzers found covered
//! without nightly. One test per target of `fuzz/Cargo.toml`.

use grasp_test_support::replay_corpus;

#[test]
fn registry_toml_corpus_replays() {
    replay_corpus("registry_toml", grasp_bank::fuzzing::registry_toml);
}

#[test]
fn frames_corpus_replays() {
    replay_corpus("frames", grasp_core::fuzzing::frames);
}

#[test]
fn codec_corpus_replays() {
    replay_corpus("codec", grasp_openpi::fuzzing::codec);
}

#[test]
fn http_head_corpus_replays() {
    replay_corpus("http_head", |data| {
        grasp_openpi::fuzzing::http_head(data);
    });
}

#[test]
fn informative_corpus_replays() {
    replay_corpus("informative", grasp_perceive::fuzzing::informative);
}

#[test]
fn meta_corpus_replays() {
    replay_corpus("meta", grasp_perceive::fuzzing::meta);
}

#[test]
fn pddl_corpus_replays() {
    replay_corpus("pddl", grasp_plan::fuzzing::pddl);
}

#[test]
fn served_frames_corpus_replays() {
    replay_corpus("served_frames", grasp_serve::fuzzing::served_frames);
}

#[test]
fn det_corpus_replays() {
    replay_corpus("det", grasp_track::fuzzing::det);
}

#[test]
fn timeline_corpus_replays() {
    replay_corpus("timeline", grasp_view::fuzzing::timeline);
}

/// Every target of the fuzz workspace has its replay above and its corpus.
#[test]
fn every_fuzz_target_replays() {
    let manifest = grasp_test_support::workspace().join("fuzz/Cargo.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let this = include_str!("fuzz_corpus.rs");
    let mut n = 0;
    for line in text.lines() {
        if let Some(name) = line
            .strip_prefix("name = \"")
            .and_then(|r| r.strip_suffix('"'))
        {
            if name == "grasp-fuzz" {
                continue;
            }
            n += 1;
            assert!(
                this.contains(&format!("replay_corpus(\"{name}\"")),
                "fuzz target {name} of {} has no replay in this file",
                manifest.display()
            );
        }
    }
    assert!(n > 0, "no [[bin]] target in {}", manifest.display());
}
