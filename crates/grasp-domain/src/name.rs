//! Naming rules: how the names of a demonstration (class labels such as
//! `wine glass`, predicates such as `next to`) become PDDL names.
//!
//! Every crate names things through these functions, so a name written by the
//! learner is the name the planner, the orchestrator and the scorers look for.

/// The PDDL identifier of any name: lower case, `[a-z0-9_-]` only, starting with a
/// letter, never a PDDL keyword. `next to` becomes `next_to`, `3d thing`
/// `x_3d_thing`, `not` `not_`.
pub fn ident(name: &str) -> String {
    let mut s: String = name
        .trim()
        .chars()
        .map(|c| {
            let c = c.to_ascii_lowercase();
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !s.starts_with(|c: char| c.is_ascii_alphabetic()) {
        s.insert_str(0, "x_");
    }
    const RESERVED: [&str; 14] = [
        "and", "or", "not", "imply", "exists", "forall", "when", "either", "define", "domain",
        "problem", "increase", "decrease", "assign",
    ];
    if RESERVED.contains(&s.as_str()) {
        s.push('_');
    }
    s
}

/// The PDDL name of a relation predicate (`next to` -> `next_to`): [`ident`].
pub fn pred_name(predicate: &str) -> String {
    ident(predicate)
}

/// The PDDL name of an object: `<class>_<id>` with the class as an [`ident`], or
/// `node_<id>` when the class is unknown.
pub fn object_name(class: Option<&str>, id: u64) -> String {
    match class {
        Some(c) => format!("{}_{id}", ident(c)),
        None => format!("node_{id}"),
    }
}

/// The PDDL type of a class: its [`ident`], with `_class` appended when that would
/// collide with the ontology's own types (`object`, `agent`, `movable`, `static`).
pub fn class_type(class: &str) -> String {
    let t = ident(class);
    if matches!(t.as_str(), "object" | "agent" | "movable" | "static") {
        format!("{t}_class")
    } else {
        t
    }
}

/// The PDDL type of each class label of one domain, all distinct.
///
/// [`class_type`] alone maps `wine glass` and `wine_glass` to the same name; a domain
/// with both would declare a type twice. Here a label already written as its own
/// identifier keeps the plain name and the others get `_v2`, `_v3`, ... (a suffix
/// that no object name `<class>_<id>` ends with). Deterministic: the result depends
/// on the set of labels only, not on their order.
pub fn class_types<'a>(
    labels: impl IntoIterator<Item = &'a str>,
) -> std::collections::BTreeMap<String, String> {
    let mut labels: Vec<&str> = labels.into_iter().collect();
    labels.sort_by_key(|l| (class_type(l) != *l, *l));
    labels.dedup();
    let mut taken = std::collections::BTreeSet::new();
    let mut out = std::collections::BTreeMap::new();
    for l in labels {
        let base = class_type(l);
        let mut name = base.clone();
        let mut n = 2;
        while !taken.insert(name.clone()) {
            name = format!("{base}_v{n}");
            n += 1;
        }
        out.insert(l.to_owned(), name);
    }
    out
}

/// Whether `s` is a PDDL name as grasp writes them: a letter, then letters, digits,
/// `_` and `-`.
pub fn is_symbol(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic())
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_pddl_safe() {
        assert_eq!(ident("next to"), "next_to");
        assert_eq!(ident("Left-Of"), "left-of");
        assert_eq!(ident("3d thing"), "x_3d_thing");
        assert_eq!(ident("not"), "not_");
        assert_eq!(ident("café"), "caf_");
        assert!(is_symbol(&ident("  wine glass ")));
    }

    #[test]
    fn class_types_are_distinct() {
        let t = class_types([
            "wine glass",
            "wine_glass",
            "Wine-Glass",
            "cup",
            "wine glass",
        ]);
        assert_eq!(t["wine_glass"], "wine_glass");
        assert_eq!(t["wine glass"], "wine_glass_v2");
        assert_eq!(t["cup"], "cup");
        let names: std::collections::BTreeSet<_> = t.values().collect();
        assert_eq!(names.len(), t.len());
        assert_eq!(
            class_types(["wine_glass", "wine glass"]),
            class_types(["wine glass", "wine_glass"])
        );
    }

    #[test]
    fn object_and_type_names() {
        assert_eq!(object_name(Some("wine glass"), 4), "wine_glass_4");
        assert_eq!(object_name(None, 7), "node_7");
        assert_eq!(class_type("Movable"), "movable_class");
        assert_eq!(class_type("cup"), "cup");
    }
}
