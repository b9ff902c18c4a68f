//! The field checks every reader shares: numbers that must be finite, scores in
//! [0, 1], non-negative integers, boxes with `x1 <= x2` and `y1 <= y2`, string
//! lists. Each names the line, the frame and the field it rejects.

use super::{InputError, Location};
use crate::model::BBox;
use serde_json::Value;

/// Builds an `Invalid` error.
pub(super) fn invalid(
    at: &Location,
    field: impl Into<String>,
    message: impl Into<String>,
) -> InputError {
    InputError::Invalid {
        at: at.clone(),
        field: field.into(),
        message: message.into(),
    }
}

pub(super) fn finite(v: &Value, at: &Location, field: &str) -> Result<f64, InputError> {
    match v {
        Value::Number(n) => {
            let x = n
                .as_f64()
                .ok_or_else(|| invalid(at, field, "not a number"))?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(invalid(at, field, "not a finite number"))
            }
        }
        // serde_json rejects NaN and Infinity literals; writers that emit them as
        // strings ("NaN") get a precise message here.
        Value::String(s) if s.parse::<f64>().is_ok() => {
            Err(invalid(at, field, format!("{s:?} is not a finite number")))
        }
        Value::Null => Err(invalid(at, field, "null (a NaN or missing value?)")),
        other => Err(invalid(
            at,
            field,
            format!("expected a number, found {}", kind(other)),
        )),
    }
}

pub(super) fn score01(v: &Value, at: &Location, field: &str) -> Result<f64, InputError> {
    let x = finite(v, at, field)?;
    if !(0.0..=1.0).contains(&x) {
        return Err(invalid(at, field, format!("score {x} outside [0, 1]")));
    }
    Ok(x)
}

pub(super) fn uint(v: &Value, at: &Location, field: &str) -> Result<u64, InputError> {
    match v {
        Value::Number(n) => uint_of(n).ok_or_else(|| {
            invalid(
                at,
                field,
                format!("expected a non-negative integer, found {n}"),
            )
        }),
        other => Err(invalid(
            at,
            field,
            format!("expected a non-negative integer, found {}", kind(other)),
        )),
    }
}

/// A non-negative integer, also written as a float with no fraction (below 9e15).
pub(super) fn uint_of(n: &serde_json::Number) -> Option<u64> {
    n.as_u64().or_else(|| {
        n.as_f64()
            .filter(|f| f.fract() == 0.0 && *f >= 0.0 && *f < 9.0e15)
            .map(|f| f as u64)
    })
}

pub(super) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

pub(super) fn array<'v>(
    v: &'v Value,
    at: &Location,
    field: &str,
) -> Result<&'v Vec<Value>, InputError> {
    v.as_array()
        .ok_or_else(|| invalid(at, field, format!("expected an array, found {}", kind(v))))
}

pub(super) fn bbox(v: &Value, at: &Location, field: &str) -> Result<BBox, InputError> {
    let a = array(v, at, field)?;
    if a.len() != 4 {
        return Err(invalid(
            at,
            field,
            format!("expected [x1, y1, x2, y2], found {} numbers", a.len()),
        ));
    }
    let mut c = [0.0; 4];
    for (i, x) in a.iter().enumerate() {
        c[i] = finite(x, at, &format!("{field}[{i}]"))?;
    }
    check_box(BBox::from(c), at, field)
}

pub(super) fn check_box(b: BBox, at: &Location, field: &str) -> Result<BBox, InputError> {
    if b.x2 < b.x1 {
        return Err(invalid(at, field, "x2 < x1"));
    }
    if b.y2 < b.y1 {
        return Err(invalid(at, field, "y2 < y1"));
    }
    Ok(b)
}

pub(super) fn string_list(
    v: &Value,
    at: &Location,
    field: &str,
) -> Result<Vec<String>, InputError> {
    array(v, at, field)?
        .iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_str()
                .map(str::to_owned)
                .ok_or_else(|| invalid(at, format!("{field}[{i}]"), "expected a string"))
        })
        .collect()
}

pub(super) fn is_background(name: &str) -> bool {
    matches!(name, "__background__" | "background" | "__bg__")
}
