//! The field checks every reader shares: numbers that must be finite, scores in
//! [0, 1], non-negative integers, boxes with `x1 <= x2` and `y1 <= y2`, string
//! lists. Each names the line, the frame and the field it rejects, and words what it
//! found as the JSON reader always has: a check reads a [`View`], the value of a
//! record field ([`Raw`]) or of a `serde_json::Value` (the REACT dumps and the
//! header), so the messages are one code whatever the source.

use super::record::{BoxRecord, FrameRecord, Raw};
use super::{InputError, Location};
use crate::model::BBox;
use serde_json::Value;

/// A value to check: a number as serde_json holds it, a string with its text, or the
/// kind of anything else.
#[derive(Debug, Clone, Copy)]
pub(super) enum View<'a> {
    Absent,
    Null,
    Bool,
    U64(u64),
    I64(i64),
    F64(f64),
    Str(&'a str),
    Array,
    Object,
}

impl<'a> View<'a> {
    /// A field of `rec`.
    #[inline]
    pub(super) fn of(rec: &'a FrameRecord, r: Raw) -> View<'a> {
        match r {
            Raw::Absent => View::Absent,
            Raw::Null => View::Null,
            Raw::Bool(_) => View::Bool,
            Raw::U64(u) => View::U64(u),
            Raw::I64(i) => View::I64(i),
            Raw::F64(x) => View::F64(x),
            Raw::Str(t) => View::Str(rec.str(t)),
            Raw::Array => View::Array,
            Raw::Object => View::Object,
        }
    }

    /// A JSON value (`None`: absent).
    pub(super) fn json(v: Option<&'a Value>) -> View<'a> {
        match v {
            None => View::Absent,
            Some(Value::Null) => View::Null,
            Some(Value::Bool(_)) => View::Bool,
            Some(Value::Number(n)) => match (n.as_u64(), n.as_i64()) {
                (Some(u), _) => View::U64(u),
                (None, Some(i)) => View::I64(i),
                _ => View::F64(n.as_f64().unwrap_or(f64::NAN)),
            },
            Some(Value::String(s)) => View::Str(s),
            Some(Value::Array(_)) => View::Array,
            Some(Value::Object(_)) => View::Object,
        }
    }

    /// "a string", "an array", ... as messages name what they found.
    pub(super) fn kind(self) -> &'static str {
        match self {
            View::Absent | View::Null => "null",
            View::Bool => "a boolean",
            View::U64(_) | View::I64(_) | View::F64(_) => "a number",
            View::Str(_) => "a string",
            View::Array => "an array",
            View::Object => "an object",
        }
    }

    /// The number as serde_json prints it (`-1`, `1.5`), for messages.
    fn number(self) -> Option<serde_json::Number> {
        match self {
            View::U64(u) => Some(u.into()),
            View::I64(i) => Some(i.into()),
            View::F64(x) => serde_json::Number::from_f64(x),
            _ => None,
        }
    }
}

/// The kind of a record field, as [`View::kind`] words it.
pub(super) fn kind(r: Raw) -> &'static str {
    match r {
        Raw::Absent | Raw::Null => "null",
        Raw::Bool(_) => "a boolean",
        Raw::U64(_) | Raw::I64(_) | Raw::F64(_) => "a number",
        Raw::Str(_) => "a string",
        Raw::Array => "an array",
        Raw::Object => "an object",
    }
}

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

/// A finite number.
pub(super) fn finite(v: View, at: &Location, field: &str) -> Result<f64, InputError> {
    let x = match v {
        View::U64(u) => u as f64,
        View::I64(i) => i as f64,
        View::F64(x) => x,
        // serde_json rejects NaN and Infinity literals; writers that emit them as
        // strings ("NaN") get a precise message here.
        View::Str(s) if s.parse::<f64>().is_ok() => {
            return Err(invalid(at, field, format!("{s:?} is not a finite number")))
        }
        View::Null | View::Absent => {
            return Err(invalid(at, field, "null (a NaN or missing value?)"))
        }
        other => {
            return Err(invalid(
                at,
                field,
                format!("expected a number, found {}", other.kind()),
            ))
        }
    };
    if x.is_finite() {
        Ok(x)
    } else {
        Err(invalid(at, field, "not a finite number"))
    }
}

/// A score in [0, 1].
pub(super) fn score01(v: View, at: &Location, field: &str) -> Result<f64, InputError> {
    let x = finite(v, at, field)?;
    if !(0.0..=1.0).contains(&x) {
        return Err(invalid(at, field, format!("score {x} outside [0, 1]")));
    }
    Ok(x)
}

/// A non-negative integer, also written as a float with no fraction (below 9e15).
pub(super) fn uint(v: View, at: &Location, field: &str) -> Result<u64, InputError> {
    if let Some(u) = uint_of(v) {
        return Ok(u);
    }
    Err(invalid(
        at,
        field,
        match v.number() {
            Some(n) => format!("expected a non-negative integer, found {n}"),
            None => format!("expected a non-negative integer, found {}", v.kind()),
        },
    ))
}

/// [`uint`] without the message.
#[inline]
pub(super) fn uint_of(v: View) -> Option<u64> {
    match v {
        View::U64(u) => Some(u),
        View::F64(f) if f.fract() == 0.0 && (0.0..9.0e15).contains(&f) => Some(f as u64),
        _ => None,
    }
}

/// An array of the header or a REACT dump.
pub(super) fn array<'v>(
    v: &'v Value,
    at: &Location,
    field: &str,
) -> Result<&'v Vec<Value>, InputError> {
    v.as_array().ok_or_else(|| {
        invalid(
            at,
            field,
            format!("expected an array, found {}", View::json(Some(v)).kind()),
        )
    })
}

/// An object's checked box.
#[inline]
pub(super) fn bbox(
    rec: &FrameRecord,
    b: &BoxRecord,
    at: &Location,
    field: &dyn Fn() -> String,
) -> Result<BBox, InputError> {
    if b.raw != Raw::Array {
        return Err(invalid(
            at,
            field(),
            format!("expected an array, found {}", kind(b.raw)),
        ));
    }
    if b.len != 4 {
        return Err(invalid(
            at,
            field(),
            format!("expected [x1, y1, x2, y2], found {} numbers", b.len),
        ));
    }
    let mut c = [0.0; 4];
    for (i, x) in b.corners.iter().enumerate() {
        c[i] = match *x {
            // The usual corner, without the general path.
            Raw::F64(x) => x,
            Raw::U64(u) => u as f64,
            x => finite(View::of(rec, x), at, &format!("{}[{i}]", field()))?,
        };
    }
    check_box(BBox::from(c), at, field)
}

/// `x1 <= x2` and `y1 <= y2`.
pub(super) fn check_box(
    b: BBox,
    at: &Location,
    field: &dyn Fn() -> String,
) -> Result<BBox, InputError> {
    if b.x2 < b.x1 {
        return Err(invalid(at, field(), "x2 < x1"));
    }
    if b.y2 < b.y1 {
        return Err(invalid(at, field(), "y2 < y1"));
    }
    Ok(b)
}

/// A list of names (of the header or a REACT dump).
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

/// Whether a REACT class or predicate name is the background entry.
pub(super) fn is_background(name: &str) -> bool {
    matches!(name, "__background__" | "background" | "__bg__")
}

/// Whether `s` is empty once trimmed (`str::trim`'s white space), answered at its
/// first byte for the usual name.
#[inline]
pub(super) fn blank(s: &str) -> bool {
    match s.as_bytes().first() {
        None => true,
        // Printable ASCII is never white space.
        Some(&b) if (0x21..0x7f).contains(&b) => false,
        Some(_) => s.trim().is_empty(),
    }
}
