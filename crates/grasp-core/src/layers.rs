//! The predicate-to-layer table (paper III-A).
//!
//! The paper assigns each whole triplet to a layer with a fine-tuned language model.
//! grasp ships the same decision as data: a default layer per predicate plus
//! overrides per triplet pattern, loaded from TOML (`data/layers.toml` is the
//! default). A predicate is therefore not tied to one layer: `cup on table` is
//! topological while `person on computer` is functional.

use crate::model::Layer;
use serde::Deserialize;
use std::collections::HashMap;
use thiserror::Error;

/// The default table, embedded in the binary.
pub const DEFAULT_LAYERS_TOML: &str = include_str!("../data/layers.toml");

/// Why a layer table cannot be loaded.
#[derive(Debug, Error)]
pub enum LayerTableError {
    /// The TOML does not parse or has unknown keys.
    #[error("layer table: {0}")]
    Toml(#[from] toml::de::Error),
    /// A predicate maps to an unknown layer name.
    #[error("layer table: predicate {predicate:?}: unknown layer {layer:?} (expected functional, topological, part_whole or attributive)")]
    UnknownLayer {
        /// The predicate.
        predicate: String,
        /// The unknown layer name.
        layer: String,
    },
    /// A triplet override names an unknown layer.
    #[error("layer table: override {index}: unknown layer {layer:?}")]
    UnknownOverrideLayer {
        /// Position of the override in the table.
        index: usize,
        /// The unknown layer name.
        layer: String,
    },
    /// The `unknown_layer` default names no layer.
    #[error("layer table: unknown_layer {0:?}: expected a layer name or \"none\"")]
    UnknownDefault(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
    #[serde(default)]
    unknown_layer: Option<String>,
    #[serde(default)]
    predicates: HashMap<String, String>,
    #[serde(default, rename = "override")]
    overrides: Vec<RawOverride>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOverride {
    #[serde(default = "star")]
    subject: String,
    predicate: String,
    #[serde(default = "star")]
    object: String,
    layer: String,
}

fn star() -> String {
    "*".to_owned()
}

/// One triplet pattern and the layer it forces. `None` in `subject`/`object` matches
/// any class.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Subject class, `None` for any.
    pub subject: Option<String>,
    /// The predicate, normalised like the table's keys.
    pub predicate: String,
    /// Object class, `None` for any.
    pub object: Option<String>,
    /// The layer the triplet goes to.
    pub layer: Layer,
}

/// Decides the layer of a `<subject class, predicate, object class>` triplet.
#[derive(Debug, Clone)]
pub struct LayerTable {
    predicates: HashMap<String, Layer>,
    overrides: Vec<Override>,
    unknown: Option<Layer>,
}

/// Lower-cases and turns `_` and `-` into spaces, so that `next_to`, `next-to` and
/// `next to` name one predicate.
pub fn normalize(name: &str) -> String {
    let mut s = String::with_capacity(name.len());
    for c in name.trim().chars() {
        match c {
            '_' | '-' => s.push(' '),
            c => s.extend(c.to_lowercase()),
        }
    }
    s
}

impl LayerTable {
    /// Parses a table in the TOML layout of `data/layers.toml`.
    ///
    /// # Errors
    ///
    /// [`LayerTableError::Toml`] when `text` is not TOML of that layout;
    /// [`LayerTableError::UnknownLayer`], [`LayerTableError::UnknownOverrideLayer`] or
    /// [`LayerTableError::UnknownDefault`] when a predicate, an override or `unknown_layer` names
    /// no layer.
    pub fn from_toml(text: &str) -> Result<Self, LayerTableError> {
        let raw: RawTable = toml::from_str(text)?;
        let unknown = match raw.unknown_layer.as_deref() {
            None => Some(Layer::Topological),
            Some("none") => None,
            Some(s) => {
                Some(Layer::parse(s).ok_or_else(|| LayerTableError::UnknownDefault(s.into()))?)
            }
        };
        let mut predicates = HashMap::new();
        for (p, l) in raw.predicates {
            let layer = Layer::parse(&l).ok_or_else(|| LayerTableError::UnknownLayer {
                predicate: p.clone(),
                layer: l.clone(),
            })?;
            predicates.insert(normalize(&p), layer);
        }
        let mut overrides = Vec::new();
        for (index, o) in raw.overrides.into_iter().enumerate() {
            let layer = Layer::parse(&o.layer).ok_or(LayerTableError::UnknownOverrideLayer {
                index,
                layer: o.layer.clone(),
            })?;
            let pat = |s: String| if s == "*" { None } else { Some(normalize(&s)) };
            overrides.push(Override {
                subject: pat(o.subject),
                predicate: normalize(&o.predicate),
                object: pat(o.object),
                layer,
            });
        }
        Ok(Self {
            predicates,
            overrides,
            unknown,
        })
    }

    /// The table shipped with grasp (IndoorVG-style predicates and the QSR ones).
    pub fn default_table() -> Self {
        Self::from_toml(DEFAULT_LAYERS_TOML).expect("the shipped layer table parses")
    }

    /// The layer of a triplet, or `None` when the predicate is unknown and the table
    /// drops unknown predicates.
    pub fn layer_of(
        &self,
        subject_class: &str,
        predicate: &str,
        object_class: &str,
    ) -> Option<Layer> {
        let p = normalize(predicate);
        if !self.overrides.is_empty() {
            let (s, o) = (normalize(subject_class), normalize(object_class));
            for ov in &self.overrides {
                if ov.predicate == p
                    && ov.subject.as_ref().is_none_or(|x| *x == s)
                    && ov.object.as_ref().is_none_or(|x| *x == o)
                {
                    return Some(ov.layer);
                }
            }
        }
        self.predicates.get(&p).copied().or(self.unknown)
    }
}

impl Default for LayerTable {
    fn default() -> Self {
        Self::default_table()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_table_covers_indoorvg_predicates() {
        let t = LayerTable::default_table();
        for p in [
            "on",
            "in",
            "near",
            "next to",
            "above",
            "under",
            "behind",
            "in front of",
        ] {
            assert_eq!(
                t.layer_of("cup", p, "table"),
                Some(Layer::Topological),
                "{p}"
            );
        }
        for p in [
            "holding",
            "carrying",
            "using",
            "eating",
            "drinking",
            "touching",
            "sitting on",
            "standing on",
            "looking at",
        ] {
            assert_eq!(
                t.layer_of("person", p, "cup"),
                Some(Layer::Functional),
                "{p}"
            );
        }
        assert_eq!(
            t.layer_of("person", "wearing", "shirt"),
            Some(Layer::Attributive)
        );
        for p in ["part of", "has", "with", "attached to"] {
            assert_eq!(
                t.layer_of("hand", p, "person"),
                Some(Layer::PartWhole),
                "{p}"
            );
        }
    }

    #[test]
    fn triplet_overrides_win_over_the_predicate_default() {
        let t = LayerTable::default_table();
        assert_eq!(
            t.layer_of("person", "on", "computer"),
            Some(Layer::Functional)
        );
        assert_eq!(t.layer_of("cup", "on", "table"), Some(Layer::Topological));
    }

    #[test]
    fn names_are_normalized() {
        let t = LayerTable::default_table();
        assert_eq!(
            t.layer_of("cup", "next_to", "plate"),
            Some(Layer::Topological)
        );
        assert_eq!(
            t.layer_of("knife", "Left-Of", "plate"),
            Some(Layer::Topological)
        );
    }

    #[test]
    fn unknown_predicates_follow_unknown_layer() {
        let t = LayerTable::from_toml(
            "unknown_layer = \"none\"\n[predicates]\nholding = \"functional\"\n",
        )
        .unwrap();
        assert_eq!(t.layer_of("a", "flying over", "b"), None);
        let t = LayerTable::from_toml("[predicates]\n").unwrap();
        assert_eq!(
            t.layer_of("a", "flying over", "b"),
            Some(Layer::Topological)
        );
    }

    #[test]
    fn bad_layer_names_are_errors() {
        let e = LayerTable::from_toml("[predicates]\non = \"spatial\"\n").unwrap_err();
        assert!(e.to_string().contains("spatial"), "{e}");
        let e =
            LayerTable::from_toml("[[override]]\npredicate = \"on\"\nlayer = \"x\"\n").unwrap_err();
        assert!(e.to_string().contains("override 0"), "{e}");
    }
}
