//! Tracker parameters.
//!
//! Ports the constructor arguments of `OCSort.__init__` (noahcao/OC_SORT,
//! `trackers/ocsort_tracker/ocsort.py`) plus the hard-coded lower score bound (0.1) of the BYTE
//! split, exposed here as [`OcSortConfig::min_conf`].

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Similarity used by the BYTE and OCR association stages (`ASSO_FUNCS` in `ocsort.py`).
///
/// The first (OCM) association always uses plain IoU whatever this is set to, as in the
/// reference `associate()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AssoFunc {
    /// `iou_batch`: plain intersection over union.
    #[default]
    Iou,
    /// `giou_batch`: generalized IoU rescaled to (0, 1).
    Giou,
    /// `diou_batch`: distance IoU rescaled to (0, 1).
    Diou,
    /// `ciou_batch`: complete IoU rescaled to (0, 1).
    Ciou,
    /// `ct_dist`: centre distance, `max - d / max(d)` over the whole matrix.
    CtDist,
}

/// OC-SORT parameters. `Default` gives the reference evaluation settings
/// (`det_thresh 0.6, max_age 30, min_hits 3, iou_threshold 0.3, delta_t 3, asso iou,
/// inertia 0.2, use_byte false, min_conf 0.1`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OcSortConfig {
    /// Detections with `score > det_thresh` (strict) are "high" and may start tracks.
    pub det_thresh: f64,
    /// A track is deleted once `time_since_update > max_age`.
    pub max_age: u32,
    /// Consecutive hits needed before a track is output (except during the first
    /// `min_hits` frames of the sequence).
    pub min_hits: u32,
    /// IoU (or `asso_func` similarity) threshold for accepting a match.
    pub iou_threshold: f64,
    /// How many frames back the observation used for the velocity direction is looked up.
    pub delta_t: usize,
    /// Similarity of the BYTE and OCR stages.
    pub asso_func: AssoFunc,
    /// Weight of the velocity-direction consistency (OCM) term.
    pub inertia: f64,
    /// Run the BYTE second association on low-score detections.
    pub use_byte: bool,
    /// Low-score detections are those with `min_conf < score < det_thresh` (both strict);
    /// everything at or below `min_conf` is ignored. The reference hard-codes 0.1.
    pub min_conf: f64,
}

impl Default for OcSortConfig {
    fn default() -> Self {
        Self {
            det_thresh: 0.6,
            max_age: 30,
            min_hits: 3,
            iou_threshold: 0.3,
            delta_t: 3,
            asso_func: AssoFunc::Iou,
            inertia: 0.2,
            use_byte: false,
            min_conf: 0.1,
        }
    }
}

/// The largest [`OcSortConfig::delta_t`]: 1,000 frames (each track keeps that many
/// observations).
pub const MAX_DELTA_T: usize = 1000;
/// The largest [`OcSortConfig::max_age`]: 10,000 frames (a lost track is aged once per
/// frame, also across the gaps of a sequence).
pub const MAX_MAX_AGE: u32 = 10_000;
/// The largest [`OcSortConfig::min_hits`]: 10,000 frames.
pub const MAX_MIN_HITS: u32 = 10_000;

/// An invalid [`OcSortConfig`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A floating-point parameter is NaN or infinite.
    #[error("config field `{field}` must be finite, got {value}")]
    NotFinite {
        /// Name of the field.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A size-like parameter is above its upper bound.
    #[error("config field `{field}` = {value} is above its upper bound {max}")]
    TooLarge {
        /// Name of the field.
        field: &'static str,
        /// The offending value.
        value: u64,
        /// The bound.
        max: u64,
    },
}

impl OcSortConfig {
    /// Checks that every floating-point parameter is finite and that `delta_t`, `max_age`
    /// and `min_hits` are within [`MAX_DELTA_T`], [`MAX_MAX_AGE`] and [`MAX_MIN_HITS`]. Other
    /// values (even odd ones such as `min_conf > det_thresh`) are accepted, as the reference
    /// accepts them.
    ///
    /// # Errors
    ///
    /// [`ConfigError::TooLarge`] when `delta_t`, `max_age` or `min_hits` is above its bound;
    /// [`ConfigError::NotFinite`] when `det_thresh`, `iou_threshold`, `inertia` or `min_conf` is NaN or
    /// infinite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, value, max) in [
            ("delta_t", self.delta_t as u64, MAX_DELTA_T as u64),
            ("max_age", u64::from(self.max_age), u64::from(MAX_MAX_AGE)),
            (
                "min_hits",
                u64::from(self.min_hits),
                u64::from(MAX_MIN_HITS),
            ),
        ] {
            if value > max {
                return Err(ConfigError::TooLarge { field, value, max });
            }
        }
        for (field, value) in [
            ("det_thresh", self.det_thresh),
            ("iou_threshold", self.iou_threshold),
            ("inertia", self.inertia),
            ("min_conf", self.min_conf),
        ] {
            if !value.is_finite() {
                return Err(ConfigError::NotFinite { field, value });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_reference_settings() {
        let c = OcSortConfig::default();
        assert_eq!(c.det_thresh, 0.6);
        assert_eq!(c.max_age, 30);
        assert_eq!(c.min_hits, 3);
        assert_eq!(c.iou_threshold, 0.3);
        assert_eq!(c.delta_t, 3);
        assert_eq!(c.asso_func, AssoFunc::Iou);
        assert_eq!(c.inertia, 0.2);
        assert!(!c.use_byte);
        assert_eq!(c.min_conf, 0.1);
        assert!(c.validate().is_ok());
    }

    #[test]
    fn serde_round_trip_and_partial_input() {
        let c = OcSortConfig {
            asso_func: AssoFunc::CtDist,
            use_byte: true,
            ..OcSortConfig::default()
        };
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains("\"ct_dist\""));
        assert_eq!(serde_json::from_str::<OcSortConfig>(&json).unwrap(), c);
        let partial: OcSortConfig = serde_json::from_str(r#"{"det_thresh": 0.4}"#).unwrap();
        assert_eq!(partial.det_thresh, 0.4);
        assert_eq!(partial.max_age, 30);
        assert!(serde_json::from_str::<OcSortConfig>(r#"{"nope": 1}"#).is_err());
    }

    #[test]
    fn size_like_parameters_have_upper_bounds() {
        let with = |f: &dyn Fn(&mut OcSortConfig)| {
            let mut c = OcSortConfig::default();
            f(&mut c);
            c.validate().map_err(|e| e.to_string())
        };
        let e = with(&|c| c.delta_t = 4_000_000_000).unwrap_err();
        assert!(e.contains("delta_t") && e.contains("1000"), "{e}");
        let e = with(&|c| c.max_age = u32::MAX).unwrap_err();
        assert!(e.contains("max_age") && e.contains("10000"), "{e}");
        let e = with(&|c| c.min_hits = 10_001).unwrap_err();
        assert!(e.contains("min_hits") && e.contains("10000"), "{e}");
        assert!(with(&|c| {
            c.delta_t = 1000;
            c.max_age = 10_000;
            c.min_hits = 10_000;
        })
        .is_ok());
    }
}
