//! String interners for class labels and predicates.

use std::collections::HashMap;

/// Maps names to dense `u32` ids and back. Ids are given in order of first sight.
#[derive(Debug, Clone, Default)]
pub struct Interner {
    names: Vec<String>,
    ids: HashMap<String, u32>,
}

impl Interner {
    /// An empty interner.
    pub fn new() -> Self {
        Self::default()
    }

    /// The id of `name`, adding it if it is new.
    pub fn intern(&mut self, name: &str) -> u32 {
        if let Some(&id) = self.ids.get(name) {
            return id;
        }
        let id = self.names.len() as u32;
        self.names.push(name.to_owned());
        self.ids.insert(name.to_owned(), id);
        id
    }

    /// The id of `name` if it is known.
    pub fn get(&self, name: &str) -> Option<u32> {
        self.ids.get(name).copied()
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
#[derive(Debug, Clone, Default)]
pub struct Vocab {
    /// Object class labels.
    pub classes: Interner,
    /// Relation predicates.
    pub predicates: Interner,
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
}
