//! The ontology's kinds of object (paper V, Discussion).

use serde::{Deserialize, Serialize};
use std::fmt;

/// The kind of an object: agents act; an object is *movable* when some action's
/// effect changes one of its relations, *static* otherwise.
///
/// Ordered agent < movable < static, so the minimum over a class's objects is the
/// class's kind (a class with one movable object is movable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// Acts: a hand, a person.
    Agent,
    /// Moved by some action.
    Movable,
    /// Never moved.
    Static,
}

impl ObjectKind {
    /// All kinds, in order.
    pub const ALL: [ObjectKind; 3] = [ObjectKind::Agent, ObjectKind::Movable, ObjectKind::Static];

    /// The PDDL type of the kind: `agent`, `movable`, `static`.
    pub fn type_name(self) -> &'static str {
        match self {
            ObjectKind::Agent => "agent",
            ObjectKind::Movable => "movable",
            ObjectKind::Static => "static",
        }
    }

    /// The kind whose type is named `name`.
    pub fn from_type_name(name: &str) -> Option<ObjectKind> {
        ObjectKind::ALL.into_iter().find(|k| k.type_name() == name)
    }
}

impl fmt::Display for ObjectKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.type_name())
    }
}
