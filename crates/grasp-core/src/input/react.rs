//! What the two REACT dump readers share: frame numbering without ids, the class
//! and predicate name lists, label lookup and row-shaped arrays.

use super::check::{array, finite, invalid, is_background, string_list, uint, View};
use super::{FrameBuilder, InputError, Location};
use serde_json::{Map, Value};

/// A dump's value, to check.
pub(super) fn v(x: &Value) -> View<'_> {
    View::json(Some(x))
}

impl FrameBuilder {
    /// The class names of a REACT dump: its own list, else the header's.
    fn class_list(
        &self,
        obj: &Map<String, Value>,
        at: &Location,
    ) -> Result<Vec<String>, InputError> {
        for key in ["classes", "ind_to_classes", "labels"] {
            if let Some(v) = obj.get(key) {
                return string_list(v, at, key);
            }
        }
        Ok(self.header.classes.clone())
    }

    /// The predicate names of a REACT dump: its own list, else the header's.
    fn predicate_list(
        &self,
        obj: &Map<String, Value>,
        at: &Location,
    ) -> Result<Vec<String>, InputError> {
        for key in ["predicates", "ind_to_predicates", "rel_labels"] {
            if let Some(v) = obj.get(key) {
                return string_list(v, at, key);
            }
        }
        Ok(self.header.predicates.clone())
    }

    /// The name a REACT label gives in `names` (`what`: "class" or "predicate").
    /// Labels are 1-based (background is 0) unless the header says `label_base: 0`;
    /// a list that starts with a background entry is indexed directly.
    pub(super) fn react_name(
        &self,
        names: &[String],
        label: u64,
        what: &str,
        at: &Location,
        field: &str,
    ) -> Result<String, InputError> {
        let idx = if names.first().is_some_and(|c| is_background(c)) {
            label as i64
        } else {
            label as i64 - self.header.label_base.unwrap_or(1) as i64
        };
        if idx < 0 || idx as usize >= names.len() || is_background(&names[idx as usize]) {
            return Err(invalid(
                at,
                field,
                format!(
                    "label {label} names no {what} (the {what} list has {} names)",
                    names.len()
                ),
            ));
        }
        Ok(names[idx as usize].clone())
    }

    /// What both REACT dumps start with: frame number and time, no ids, and the
    /// class and predicate names. `Ok(None)` for a dropped out-of-order frame.
    #[allow(clippy::type_complexity)]
    pub(super) fn react_prologue(
        &mut self,
        obj: &Map<String, Value>,
        at: &mut Location,
    ) -> Result<Option<(u64, f64, Vec<String>, Vec<String>)>, InputError> {
        let frame = View::json(obj.get("frame").or_else(|| obj.get("image_id")));
        let Some((index, t)) = self.frame_index(frame, View::json(obj.get("t")), at, false)? else {
            return Ok(None);
        };
        self.check_ids(0, 1, at)?;
        let classes = self.class_list(obj, at)?;
        let predicates = self.predicate_list(obj, at)?;
        if classes.is_empty() {
            return Err(invalid(
                at,
                "classes",
                "no class names: give \"classes\" in the dump or in a header line",
            ));
        }
        Ok(Some((index, t, classes, predicates)))
    }

    /// The rows of the 2-D array `key` (none when absent), each `width` long
    /// (`0`: any width).
    pub(super) fn rows<'v>(
        &self,
        obj: &'v Map<String, Value>,
        key: &str,
        width: usize,
        at: &Location,
    ) -> Result<Vec<&'v Vec<Value>>, InputError> {
        let Some(v) = obj.get(key) else {
            return Ok(Vec::new());
        };
        array(v, at, key)?
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let r = array(row, at, &format!("{key}[{i}]"))?;
                if width > 0 && r.len() != width {
                    return Err(invalid(
                        at,
                        format!("{key}[{i}]"),
                        format!("expected {width} values, found {}", r.len()),
                    ));
                }
                Ok(r)
            })
            .collect()
    }
}

/// The corners `[x1, y1, x2, y2]` of row `i` of a dump's `boxes` (its first four
/// values), each a finite number. The caller checks the order after any rescaling.
pub(super) fn box_corners(row: &[Value], i: usize, at: &Location) -> Result<[f64; 4], InputError> {
    let mut c = [0.0; 4];
    for (j, x) in row.iter().take(4).enumerate() {
        c[j] = finite(v(x), at, &format!("boxes[{i}][{j}]"))?;
    }
    Ok(c)
}

/// The subject and object box positions of row `i` of the pair array `key`
/// (`row[0]`, `row[1]`), each checked against the `n` boxes of the frame.
pub(super) fn pair_ends(
    row: &[Value],
    key: &str,
    i: usize,
    n: usize,
    at: &Location,
) -> Result<(usize, usize), InputError> {
    let s = uint(v(&row[0]), at, &format!("{key}[{i}][0]"))? as usize;
    let o = uint(v(&row[1]), at, &format!("{key}[{i}][1]"))? as usize;
    for (k, v) in [(0, s), (1, o)] {
        if v >= n {
            return Err(invalid(
                at,
                format!("{key}[{i}][{k}]"),
                format!("box {v} out of range ({n} boxes)"),
            ));
        }
    }
    Ok((s, o))
}
