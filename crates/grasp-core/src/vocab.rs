//! String interners for class labels and predicates.
//!
//! Predicates are folded by their PDDL name ([`grasp_domain::name::pred_name`]):
//! `next to` and `next_to` are one predicate from the reader on, as they are one
//! PDDL predicate in the domain and one relation to the orchestrator. Without the
//! fold the graph kept two relations that the domain then wrote as one, and an
//! action could add and delete the same atom. Class labels are not folded: two
//! labels are two classes, and the domain gives them distinct types.

use std::collections::HashMap;

/// The key that makes names one in a folding [`Interner`], and each key's id.
type Fold = (fn(&str) -> String, HashMap<String, u32>);

/// Maps names to dense `u32` ids and back. Ids are given in order of first sight.
#[derive(Debug, Clone, Default)]
pub struct Interner {
    names: Vec<String>,
    /// Every spelling seen, to its id.
    ids: HashMap<String, u32>,
    /// When set, names with one key share an id: the key of each id, to the id.
    fold: Option<Fold>,
}

impl Interner {
    /// An empty interner.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty interner in which names with one `key` are one name: the id of the
    /// first spelling seen, whose [`name`](Self::name) it keeps.
    pub fn folding(key: fn(&str) -> String) -> Self {
        Self {
            fold: Some((key, HashMap::new())),
            ..Self::default()
        }
    }

    /// The id of `name`, adding it if it is new.
    pub fn intern(&mut self, name: &str) -> u32 {
        // A spelling seen before costs one lookup and no key: the readers' hot path.
        if let Some(&id) = self.ids.get(name) {
            return id;
        }
        let next = self.names.len() as u32;
        let id = match &mut self.fold {
            Some((key, by_key)) => *by_key.entry(key(name)).or_insert(next),
            None => next,
        };
        if id == next {
            self.names.push(name.to_owned());
        }
        self.ids.insert(name.to_owned(), id);
        id
    }

    /// The id of `name` if it is known (under its own spelling or, in a folding
    /// interner, under another with its key).
    pub fn get(&self, name: &str) -> Option<u32> {
        self.ids.get(name).copied().or_else(|| {
            let (key, by_key) = self.fold.as_ref()?;
            by_key.get(&key(name)).copied()
        })
    }

    /// The name of `id`. Panics on an id this interner never gave out.
    pub fn name(&self, id: u32) -> &str {
        &self.names[id as usize]
    }

    /// How many names are interned.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether no name is interned yet.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// All names, indexed by id.
    pub fn names(&self) -> &[String] {
        &self.names
    }
}

/// The vocabulary of one stream: its object classes and relation predicates.
#[derive(Debug, Clone)]
pub struct Vocab {
    /// Object class labels.
    pub classes: Interner,
    /// Relation predicates, folded by their PDDL name (see the module docs).
    pub predicates: Interner,
}

impl Default for Vocab {
    fn default() -> Self {
        Self {
            classes: Interner::new(),
            predicates: Interner::folding(grasp_domain::name::pred_name),
        }
    }
}

impl Vocab {
    /// The name of class `id`.
    pub fn class_name(&self, id: u32) -> &str {
        self.classes.name(id)
    }
    /// The name of predicate `id`.
    pub fn predicate_name(&self, id: u32) -> &str {
        self.predicates.name(id)
    }
}

/// Whether a name is the background class of a scene-graph vocabulary (`__background__`,
/// `background`, `__bg__` or `bg`, in any case, spaces around ignored): the name in a
/// model's metadata or a scene-graph ground truth that is no class or predicate. (The
/// REACT dump readers of [`crate::input`] accept the first three, as the dumps spell them.)
pub fn is_background(name: &str) -> bool {
    matches!(
        name.trim().to_ascii_lowercase().as_str(),
        "__background__" | "background" | "__bg__" | "bg"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interns_in_order_of_first_sight() {
        let mut i = Interner::new();
        assert_eq!(i.intern("cup"), 0);
        assert_eq!(i.intern("hand"), 1);
        assert_eq!(i.intern("cup"), 0);
        assert_eq!(i.name(1), "hand");
        assert_eq!(i.get("plate"), None);
        assert_eq!(i.len(), 2);
    }

    #[test]
    fn predicates_that_are_one_pddl_name_are_one_predicate() {
        let mut v = Vocab::default();
        let next = v.predicates.intern("next to");
        assert_eq!(v.predicates.intern("next_to"), next);
        assert_eq!(v.predicates.intern("Next To"), next);
        assert_eq!(v.predicates.get("NEXT_TO"), Some(next));
        assert_ne!(v.predicates.intern("on"), next);
        assert_eq!(v.predicates.len(), 2);
        assert_eq!(
            v.predicate_name(next),
            "next to",
            "the first spelling is kept"
        );
        // Classes stay apart: the domain gives them distinct types.
        assert_ne!(
            v.classes.intern("wine glass"),
            v.classes.intern("wine_glass")
        );
    }
}
