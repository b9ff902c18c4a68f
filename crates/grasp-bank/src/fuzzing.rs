//! The check of the fuzz target (`fuzz/`), shared with the stable-toolchain replay of its
//! committed corpus (`crates/grasp-test-support/tests/fuzz_corpus.rs`). Not a stable API. The
//! wire's targets (`codec`, `http_head`) are grasp-openpi's.

use grasp_openpi::{decode, encode};

use crate::{OpenpiConfig, Registry, ScriptedConfig, SkillSpec};

/// The skill registry's TOML reader on `data` (skipped unless UTF-8). Panics when a
/// check fails: the reader never panics; for a registry it accepts, the built-in
/// backends read their options without panicking (times that overflow a `Duration`
/// and the like), and each skill's metadata encodes and reads back with the same name
/// and instruction.
pub fn registry_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(registry) = Registry::from_toml_str(text) else {
        return;
    };
    for s in registry.skills() {
        let _ = ScriptedConfig::from_skill(s);
        let _ = OpenpiConfig::from_skill(s);
        let meta = s.to_value();
        let bytes = encode(&meta).expect("metadata encodes");
        let back = SkillSpec::from_value(&decode(&bytes).expect("metadata decodes"))
            .expect("metadata reads back");
        assert_eq!(back.name, s.name);
        assert_eq!(back.instruction, s.instruction);
    }
}
