//! The skill registry's TOML reader never panics; for a registry it accepts, the
//! built-in backends read their options without panicking (times that overflow a
//! `Duration` and the like), and each skill's metadata encodes and reads back.
#![no_main]

use grasp_bank::{decode, encode, OpenpiConfig, Registry, ScriptedConfig, SkillSpec};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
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
});
