//! OC-SORT (Cao et al., "Observation-Centric SORT", CVPR 2023): a faithful Rust port of the
//! reference tracker noahcao/OC_SORT (`trackers/ocsort_tracker/`: `ocsort.py`,
//! `association.py`, `kalmanfilter.py`).
//!
//! The port reproduces the reference output exactly (it is checked row for row against boxmot's
//! `OcSort`, which matches the reference on the golden sequences), including its quirks: the
//! placeholder "no observation" tests, the one-to-one shortcut that skips the assignment solver,
//! the double update of a re-found frame after the observation-centric re-update (ORU), and the
//! order in which new ids are handed out.
//!
//! * [`OcSort`]: the class-agnostic tracker, [`OcSort::update`] once per frame.
//! * [`ClassAwareOcSort`]: one tracker per class, ids unique across classes.
//! * [`association`]: the (rescaled) IoU family used by the reference.
//! * [`kalman`]: the 7-state constant-velocity filter with freeze/unfreeze ORU.
//! * [`mot`]: MOTChallenge `det.txt` reading and track writing.
//! * [`OcSortConfig`], [`AssoFunc`]: the reference's parameters, validated.
//!
//! The library never prints and never exits the process.

pub mod association;
mod class_aware;
mod config;
#[doc(hidden)]
pub mod fuzzing;
pub mod kalman;
pub mod mot;
mod tracker;

pub use class_aware::ClassAwareOcSort;
pub use config::{AssoFunc, ConfigError, OcSortConfig, MAX_DELTA_T, MAX_MAX_AGE, MAX_MIN_HITS};
pub use tracker::{OcSort, TrackMatch};

/// One input detection of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Box corners `[x1, y1, x2, y2]` in pixels.
    pub bbox: [f64; 4],
    /// Detector confidence.
    pub score: f64,
    /// Optional class label. The class-agnostic [`OcSort`] only carries it through.
    pub class: Option<u32>,
}

impl Detection {
    /// A detection without class.
    pub fn new(bbox: [f64; 4], score: f64) -> Self {
        Self {
            bbox,
            score,
            class: None,
        }
    }

    /// A detection from a top-left corner, width and height.
    pub fn from_xywh(x: f64, y: f64, w: f64, h: f64, score: f64, class: Option<u32>) -> Self {
        Self {
            bbox: [x, y, x + w, y + h],
            score,
            class,
        }
    }
}

/// One output track of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Track id, 1-based (the reference's `id + 1`).
    pub id: u64,
    /// Box `[x1, y1, x2, y2]`: the last observation, or the filter state for a track that has
    /// not been re-observed since its creation (reference `OCSort.update`, output loop).
    pub bbox: [f64; 4],
    /// Score of the detection last matched to the track.
    pub score: f64,
    /// Class of the detection last matched to the track.
    pub class: Option<u32>,
    /// Index, in the slice given to `update`, of the detection matched to this track in this
    /// frame. Always `Some` for tracks output by [`OcSort`] (a track is only output in a frame
    /// where it was matched or created).
    pub det_index: Option<usize>,
}

/// Anything that turns the detections of one frame into tracks, so that
/// [`mot::run_sequence`] can drive either tracker.
pub trait MultiObjectTracker {
    /// Processes one frame and writes its output tracks into `out` (cleared first).
    fn update_into(&mut self, dets: &[Detection], out: &mut Vec<Track>);

    /// Processes `frames` frames without detections (the gaps of a sequence). Such frames
    /// output nothing; they age the live tracks as [`update_into`](Self::update_into) with
    /// no detection would. The trackers of this crate stop iterating once no track is
    /// left, so a gap costs at most `max_age + 1` updates, whatever its length.
    fn skip_empty(&mut self, frames: u64) {
        let mut out = Vec::new();
        for _ in 0..frames {
            self.update_into(&[], &mut out);
        }
    }
}
