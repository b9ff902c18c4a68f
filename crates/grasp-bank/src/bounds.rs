//! The bank's bounds on what a registry, a backend or a peer may make it hold.
//!
//! Every bound is checked before the memory or time it guards is spent, and a value
//! over it is an error whose text names the bound (the README lists them all). The
//! sizes of the wire (largest message, request head, nesting) and the connection and
//! timeout settings are [`crate::ServerConfig`]'s and [`crate::codec`]'s; the ones
//! here belong to skills and action chunks.

/// Widest action chunk: a skill's `action_dim`, a scripted backend's `dim`, the
/// columns of any backend's reply. Robot arms have 6 to 32 joints.
pub const MAX_ACTION_DIM: usize = 4096;

/// Longest action chunk (rows): a scripted backend's `horizon`, the rows of any
/// backend's reply. openpi policies use 10 to 50.
pub const MAX_HORIZON: usize = 10_000;

/// Most elements in one action chunk (`horizon x dim`): 1 Mi f32, 4 MiB per reply.
pub const MAX_CHUNK_ELEMENTS: usize = 1 << 20;

/// Longest time limit or backend timeout, in seconds: one day. Also keeps every
/// value inside what a `Duration` can hold.
pub const MAX_SECONDS: f64 = 86_400.0;

/// A number for a message: as written for everyday sizes, in exponent form
/// (`1e300`) for huge or tiny ones, never hundreds of digits.
pub(crate) fn number_text(x: f64) -> String {
    if x != 0.0 && !(1e-6..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Checks a `[horizon, dim]` chunk against [`MAX_HORIZON`], [`MAX_ACTION_DIM`] and
/// [`MAX_CHUNK_ELEMENTS`]; the error names the bound that was passed.
pub fn check_chunk(horizon: usize, dim: usize) -> Result<(), String> {
    if horizon > MAX_HORIZON {
        return Err(format!(
            "an action chunk of {horizon} rows is over the bank's bound of {MAX_HORIZON} rows (horizon)"
        ));
    }
    if dim > MAX_ACTION_DIM {
        return Err(format!(
            "an action chunk of {dim} columns is over the bank's bound of {MAX_ACTION_DIM} columns (action_dim)"
        ));
    }
    if horizon * dim > MAX_CHUNK_ELEMENTS {
        return Err(format!(
            "an action chunk of {horizon} x {dim} = {} elements is over the bank's bound of {MAX_CHUNK_ELEMENTS} elements (horizon x dim)",
            horizon * dim
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers() {
        assert_eq!(number_text(-1.0), "-1");
        assert_eq!(number_text(60.5), "60.5");
        assert_eq!(number_text(1e300), "1e300");
        assert_eq!(number_text(0.0), "0");
    }

    #[test]
    fn chunks() {
        assert!(check_chunk(50, 6).is_ok());
        assert!(check_chunk(MAX_HORIZON, 100).is_ok());
        assert!(check_chunk(0, 0).is_ok());
        assert!(check_chunk(MAX_HORIZON + 1, 1)
            .unwrap_err()
            .contains("10000 rows"));
        assert!(check_chunk(1, MAX_ACTION_DIM + 1)
            .unwrap_err()
            .contains("4096 columns"));
        assert!(check_chunk(1000, 4096)
            .unwrap_err()
            .contains("1048576 elements"));
        // Both within their bound: the product cannot overflow.
        assert!(check_chunk(MAX_HORIZON, MAX_ACTION_DIM).is_err());
    }
}
