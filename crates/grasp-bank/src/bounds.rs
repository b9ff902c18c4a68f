//! The bank's bounds on what a registry, a backend or a peer may make it hold.
//!
//! Every bound is checked before the memory or time it guards is spent, and a value
//! over it is an error whose text names the bound (docs/limits.md lists them all). The
//! bounds of an action chunk are the wire's ([`grasp_openpi::bounds`], re-exported
//! here); the sizes of the wire (largest message, request head, nesting) and the
//! connection and timeout settings are [`grasp_openpi::ServerConfig`]'s and
//! [`grasp_openpi::codec`]'s; the time bound here belongs to skills and backends.

pub use grasp_openpi::bounds::{check_chunk, MAX_ACTION_DIM, MAX_CHUNK_ELEMENTS, MAX_HORIZON};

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
}
