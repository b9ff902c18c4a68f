//! Class and predicate names from a model's metadata.
//!
//! REACT exports store `obj_classes` and `rel_classes` as JSON lists (Scene-Graph-
//! Benchmark's `tools/export`); `rel_classes` has the background at 0, and labels in
//! the outputs are 1-based. Ultralytics exports store `names` as a Python dict literal,
//! `{0: 'person', 1: 'bicycle'}`, and `imgsz` as `[640, 640]`.

use grasp_core::vocab::is_background;
use thiserror::Error;

/// A metadata value that could not be read.
#[derive(Debug, Error, PartialEq)]
#[error("metadata {key:?}: {what}")]
pub struct MetaError {
    /// The metadata key.
    pub key: String,
    /// What was wrong.
    pub what: String,
}

fn err(key: &str, what: impl Into<String>) -> MetaError {
    MetaError {
        key: key.to_owned(),
        what: what.into(),
    }
}

/// A JSON list of strings (`obj_classes`, `rel_classes`).
///
/// # Errors
///
/// [`MetaError`] naming `key` when the value is not a JSON list of names or is empty.
pub fn json_names(key: &str, value: &str) -> Result<Vec<String>, MetaError> {
    let v: Vec<String> = serde_json::from_str(value)
        .map_err(|e| err(key, format!("expected a JSON list of names: {e}")))?;
    if v.is_empty() {
        return Err(err(key, "the list of names is empty"));
    }
    Ok(v)
}

/// Names indexed by the model's 1-based labels: the list as is when it starts with the
/// background, else the list shifted by one (label 1 is its first name).
#[derive(Debug, Clone, PartialEq)]
pub struct Labels {
    names: Vec<String>,
    offset: usize,
}

impl Labels {
    /// From the metadata list of `key` (`obj_classes`, `rel_classes`).
    ///
    /// # Errors
    ///
    /// When a background name (`__background__`, `background`, `__bg__`, `bg`) stands
    /// anywhere but first: label `i` would then name no class, and the labels after it
    /// would be off by one.
    pub fn one_based(key: &str, names: Vec<String>) -> Result<Self, MetaError> {
        if let Some((i, n)) = names
            .iter()
            .enumerate()
            .skip(1)
            .find(|(_, n)| is_background(n))
        {
            return Err(err(
                key,
                format!(
                    "{n:?} at index {i} is a background name; only the first name may be the background (index 0, the label 0 of the model's outputs)"
                ),
            ));
        }
        let offset = if names.first().is_some_and(|n| is_background(n)) {
            0
        } else {
            1
        };
        Ok(Self { names, offset })
    }

    /// The name of label `label`, or None when it is the background or out of range.
    pub fn get(&self, label: usize) -> Option<&str> {
        let i = label.checked_sub(self.offset)?;
        let n = self.names.get(i)?;
        (!is_background(n)).then_some(n.as_str())
    }

    /// The number of labels the model can output, background included (C + 1).
    pub fn with_background(&self) -> usize {
        self.names.len() + self.offset
    }

    /// The position of label `label` among [`names`](Self::names), or None when it is
    /// the background or out of range.
    pub fn index(&self, label: usize) -> Option<usize> {
        let i = label.checked_sub(self.offset)?;
        if i >= self.names.len() || is_background(&self.names[i]) {
            return None;
        }
        // Only the first name may be the background (checked by `one_based`).
        Some(i - usize::from(is_background(&self.names[0])))
    }

    /// The real names (background left out), in label order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.names
            .iter()
            .filter(|n| !is_background(n))
            .map(String::as_str)
    }
}

/// Ultralytics `names`: a Python dict literal from class index to name, or a JSON
/// object or list. Returns the names in index order; indices must be 0..n.
///
/// # Errors
///
/// [`MetaError`] naming `names` when the value is none of those forms, is empty, or its
/// indices are not 0..n.
pub fn ultralytics_names(value: &str) -> Result<Vec<String>, MetaError> {
    const KEY: &str = "names";
    if let Ok(list) = serde_json::from_str::<Vec<String>>(value) {
        if list.is_empty() {
            return Err(err(KEY, "no names"));
        }
        return Ok(list);
    }
    let s = value.trim();
    let body = s
        .strip_prefix('{')
        .and_then(|b| b.strip_suffix('}'))
        .ok_or_else(|| {
            err(
                KEY,
                format!("expected {{0: 'name', ...}}, found {}", clip(s)),
            )
        })?;
    let mut out: Vec<(usize, String)> = Vec::new();
    let mut rest = body.trim_start();
    while !rest.is_empty() {
        // Key: an integer, possibly quoted.
        let (key, after) = take_token(rest).ok_or_else(|| err(KEY, "expected an index"))?;
        let index: usize = key
            .parse()
            .map_err(|_| err(KEY, format!("index {key:?} is not a non-negative integer")))?;
        let after = after
            .trim_start()
            .strip_prefix(':')
            .ok_or_else(|| err(KEY, format!("expected ':' after index {index}")))?;
        let (name, after) = take_token(after.trim_start())
            .ok_or_else(|| err(KEY, format!("expected a quoted name for index {index}")))?;
        out.push((index, name));
        rest = after.trim_start();
        if let Some(r) = rest.strip_prefix(',') {
            rest = r.trim_start();
        } else if !rest.is_empty() {
            return Err(err(KEY, format!("expected ',' after index {index}")));
        }
    }
    out.sort_by_key(|(i, _)| *i);
    for (n, (i, _)) in out.iter().enumerate() {
        if *i != n {
            return Err(err(
                KEY,
                format!("indices are not 0..{}: {i} at {n}", out.len()),
            ));
        }
    }
    if out.is_empty() {
        return Err(err(KEY, "no names"));
    }
    Ok(out.into_iter().map(|(_, n)| n).collect())
}

/// A quoted string ('...' or "...", with backslash escapes) or a bare token up to
/// ':' / ','; the token and the rest.
fn take_token(s: &str) -> Option<(String, &str)> {
    let mut chars = s.char_indices();
    let (_, first) = chars.next()?;
    if first == '\'' || first == '"' {
        let mut out = String::new();
        let mut escaped = false;
        for (i, c) in chars {
            if escaped {
                out.push(c);
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == first {
                return Some((out, &s[i + 1..]));
            } else {
                out.push(c);
            }
        }
        None
    } else {
        let end = s.find([':', ',']).unwrap_or(s.len());
        let tok = s[..end].trim();
        (!tok.is_empty()).then(|| (tok.to_owned(), &s[end..]))
    }
}

fn clip(s: &str) -> String {
    let mut t: String = s.chars().take(40).collect();
    if t.len() < s.len() {
        t.push_str("...");
    }
    format!("{t:?}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn react_lists_are_one_based() {
        let rel = Labels::one_based(
            "rel_classes",
            json_names("rel_classes", r#"["__background__", "on", "holding"]"#).unwrap(),
        )
        .unwrap();
        assert_eq!(
            (rel.get(0), rel.get(1), rel.get(2), rel.get(3)),
            (None, Some("on"), Some("holding"), None)
        );
        assert_eq!(rel.with_background(), 3);
        assert_eq!(
            (rel.index(0), rel.index(1), rel.index(2), rel.index(3)),
            (None, Some(0), Some(1), None)
        );
        let obj = Labels::one_based(
            "obj_classes",
            json_names("obj_classes", r#"["hand", "cup"]"#).unwrap(),
        )
        .unwrap();
        assert_eq!(
            (obj.index(0), obj.index(1), obj.index(2)),
            (None, Some(0), Some(1))
        );
        assert_eq!(
            (obj.get(0), obj.get(1), obj.get(2), obj.get(3)),
            (None, Some("hand"), Some("cup"), None)
        );
        assert_eq!(obj.names().collect::<Vec<_>>(), ["hand", "cup"]);
    }

    #[test]
    fn bad_lists_name_the_key() {
        let e = json_names("obj_classes", "hand, cup").unwrap_err();
        assert_eq!(e.key, "obj_classes");
        assert!(e.to_string().contains("JSON list"), "{e}");
        assert!(json_names("rel_classes", "[]").is_err());
        assert!(json_names("rel_classes", "[1, 2]").is_err());
    }

    #[test]
    fn a_second_background_name_is_refused() {
        // Issue 25 row 3: `bg` at 2 made label 2 a predicate of no name, and the
        // decoder indexed past the predicate list (a panic).
        let names = json_names("rel_classes", r#"["__background__", "holding", "bg"]"#).unwrap();
        let e = Labels::one_based("rel_classes", names).unwrap_err();
        assert_eq!(e.key, "rel_classes");
        assert!(
            e.to_string()
                .contains("\"bg\" at index 2 is a background name"),
            "{e}"
        );
        let names = json_names("obj_classes", r#"["hand", "Background"]"#).unwrap();
        assert!(Labels::one_based("obj_classes", names).is_err());
    }

    #[test]
    fn ultralytics_names_parse_python_dicts() {
        let n = ultralytics_names(
            "{0: 'person', 1: \"hand\", 2: 'cup', 3: 'dining table', 4: 'it\\'s'}",
        )
        .unwrap();
        assert_eq!(n, ["person", "hand", "cup", "dining table", "it's"]);
        assert_eq!(ultralytics_names("{1: 'b', 0: 'a'}").unwrap(), ["a", "b"]);
        assert_eq!(ultralytics_names(r#"["a", "b"]"#).unwrap(), ["a", "b"]);
        assert!(ultralytics_names("{0: 'a', 2: 'c'}")
            .unwrap_err()
            .what
            .contains("0..2"));
        assert!(ultralytics_names("{0: 'a' 1: 'b'}").is_err());
        assert!(ultralytics_names("{0: 'a").is_err());
        assert!(ultralytics_names("person").is_err());
        assert!(ultralytics_names("{}").is_err());
        // Found by the fuzzer: an empty JSON list was a detector of no class.
        assert_eq!(ultralytics_names("[]").unwrap_err().what, "no names");
    }
}
