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

/// An action chunk over one of the bounds ([`check_chunk`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChunkError {
    /// More rows than [`MAX_HORIZON`].
    #[error("an action chunk of {horizon} rows is over the bank's bound of {MAX_HORIZON} rows (horizon)")]
    Rows {
        /// The chunk's rows.
        horizon: usize,
    },
    /// More columns than [`MAX_ACTION_DIM`].
    #[error("an action chunk of {dim} columns is over the bank's bound of {MAX_ACTION_DIM} columns (action_dim)")]
    Columns {
        /// The chunk's columns.
        dim: usize,
    },
    /// More elements than [`MAX_CHUNK_ELEMENTS`].
    #[error("an action chunk of {horizon} x {dim} = {} elements is over the bank's bound of {MAX_CHUNK_ELEMENTS} elements (horizon x dim)", horizon * dim)]
    Elements {
        /// The chunk's rows.
        horizon: usize,
        /// The chunk's columns.
        dim: usize,
    },
}

/// Checks a `[horizon, dim]` chunk against [`MAX_HORIZON`], [`MAX_ACTION_DIM`] and
/// [`MAX_CHUNK_ELEMENTS`].
///
/// # Errors
///
/// [`ChunkError`]: the bound that was passed, named in its text.
pub fn check_chunk(horizon: usize, dim: usize) -> Result<(), ChunkError> {
    if horizon > MAX_HORIZON {
        return Err(ChunkError::Rows { horizon });
    }
    if dim > MAX_ACTION_DIM {
        return Err(ChunkError::Columns { dim });
    }
    if horizon * dim > MAX_CHUNK_ELEMENTS {
        return Err(ChunkError::Elements { horizon, dim });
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
        assert_eq!(
            check_chunk(MAX_HORIZON + 1, 1).unwrap_err().to_string(),
            "an action chunk of 10001 rows is over the bank's bound of 10000 rows (horizon)"
        );
        assert_eq!(
            check_chunk(1, MAX_ACTION_DIM + 1).unwrap_err().to_string(),
            "an action chunk of 4097 columns is over the bank's bound of 4096 columns (action_dim)"
        );
        assert_eq!(
            check_chunk(1000, 4096).unwrap_err(),
            ChunkError::Elements {
                horizon: 1000,
                dim: 4096
            }
        );
        assert!(check_chunk(1000, 4096)
            .unwrap_err()
            .to_string()
            .contains("4096000 elements is over the bank's bound of 1048576 elements"));
        // Both within their bound: the product cannot overflow.
        assert!(check_chunk(MAX_HORIZON, MAX_ACTION_DIM).is_err());
    }
}
