//! The bounds of an action chunk, the one thing a policy sends back on the wire.
//!
//! Every bound is checked before the memory it guards is spent, and a chunk over it
//! is an error whose text names the bound (grasp-bank's README lists all the bounds
//! of the bank and the wire). The sizes of the wire itself (largest message, request
//! head, nesting) and the connection and timeout settings are
//! [`crate::ServerConfig`]'s, the HTTP head reader's and [`crate::codec`]'s.
//!
//! The messages speak of "the bank's bound": the bank is the policy server these
//! bounds were written for, and its clients match on the words.

/// Widest action chunk: a skill's `action_dim`, a scripted backend's `dim`, the
/// columns of any backend's reply. Robot arms have 6 to 32 joints.
pub const MAX_ACTION_DIM: usize = 4096;

/// Longest action chunk (rows): a scripted backend's `horizon`, the rows of any
/// backend's reply. openpi policies use 10 to 50.
pub const MAX_HORIZON: usize = 10_000;

/// Most elements in one action chunk (`horizon x dim`): 1 Mi f32, 4 MiB per reply.
pub const MAX_CHUNK_ELEMENTS: usize = 1 << 20;

/// Checks a `[horizon, dim]` chunk against [`MAX_HORIZON`], [`MAX_ACTION_DIM`] and
/// [`MAX_CHUNK_ELEMENTS`].
///
/// # Errors
///
/// The text names the bound that was passed.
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
