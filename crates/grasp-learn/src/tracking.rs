//! OC-SORT as the learner's [`Tracker`]: persistent node ids for streams that come
//! without them (paper III-B: "a Multi-Object Tracking algorithm is used to
//! associate a tracking ID to each object").
//!
//! Settings suited to scene graphs (the defaults of [`TrackingConfig`]):
//! class-agnostic, so a detector's label flicker (fork / spoon) does not split an
//! object into two nodes (the continuous graph keeps each node's majority label);
//! `max_age` 60 frames so an object occluded by the hand for two seconds keeps its
//! id; `det_thresh` 0.5 so that a true object seen at a modest score still starts a
//! track; BYTE on, so low-score detections of a known object keep it alive.
//! Everything else is the reference default.

use crate::learner::Tracker;
use grasp_core::{Frame, NodeId};
use grasp_track::{
    ClassAwareOcSort, ConfigError, Detection, MultiObjectTracker, OcSort, OcSortConfig, Track,
};
use serde::{Deserialize, Serialize};

/// Tracker parameters for `grasp learn`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackingConfig {
    /// One tracker per class instead of one for all.
    pub class_aware: bool,
    pub ocsort: OcSortConfig,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            class_aware: false,
            ocsort: OcSortConfig {
                det_thresh: 0.5,
                max_age: 60,
                use_byte: true,
                ..OcSortConfig::default()
            },
        }
    }
}

/// OC-SORT over the frames' detections.
pub struct OcSortTracker {
    inner: Box<dyn MultiObjectTracker>,
    dets: Vec<Detection>,
    tracks: Vec<Track>,
}

impl OcSortTracker {
    pub fn new(cfg: &TrackingConfig) -> Result<Self, ConfigError> {
        let inner: Box<dyn MultiObjectTracker> = if cfg.class_aware {
            Box::new(ClassAwareOcSort::new(cfg.ocsort.clone())?)
        } else {
            Box::new(OcSort::new(cfg.ocsort.clone())?)
        };
        Ok(Self {
            inner,
            dets: Vec::new(),
            tracks: Vec::new(),
        })
    }
}

impl Tracker for OcSortTracker {
    /// Gives each detection the id of the track it was matched to; detections that
    /// no output track claims this frame (unconfirmed new tracks) are dropped.
    fn assign(&mut self, frame: &mut Frame) {
        self.dets.clear();
        self.dets.extend(frame.objects.iter().map(|o| Detection {
            bbox: o.bbox.to_array(),
            score: o.score,
            class: Some(o.class),
        }));
        self.inner.update_into(&self.dets, &mut self.tracks);
        let mut ids: Vec<Option<NodeId>> = vec![None; frame.objects.len()];
        for t in &self.tracks {
            if let Some(i) = t.det_index {
                ids[i] = Some(t.id);
            }
        }
        for (o, id) in frame.objects.iter_mut().zip(&ids) {
            o.id = *id;
        }
        frame.retain_objects(|o| o.id.is_some());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::{BBox, Object};

    fn frame(k: u64, boxes: &[[f64; 4]]) -> Frame {
        Frame {
            index: k,
            t: k as f64 / 30.0,
            objects: boxes
                .iter()
                .enumerate()
                .map(|(i, b)| Object {
                    id: None,
                    class: i as u32 % 2,
                    bbox: BBox::from(*b),
                    score: 0.9,
                })
                .collect(),
            relations: vec![],
        }
    }

    #[test]
    fn ids_persist_while_objects_move_and_labels_flicker() {
        let mut t = OcSortTracker::new(&TrackingConfig::default()).unwrap();
        let mut first = None;
        for k in 0..40u64 {
            let dx = k as f64 * 2.0;
            let mut f = frame(
                k,
                &[
                    [10.0 + dx, 10.0, 50.0 + dx, 50.0],
                    [200.0, 200.0, 260.0, 260.0],
                ],
            );
            // the label of object 0 flickers every third frame
            if k % 3 == 0 {
                f.objects[0].class = 7;
            }
            t.assign(&mut f);
            let ids: Vec<_> = f.objects.iter().map(|o| o.id.unwrap()).collect();
            assert_eq!(ids.len(), 2, "frame {k}");
            assert_ne!(ids[0], ids[1]);
            match &first {
                None => first = Some(ids),
                Some(f0) => assert_eq!(&ids, f0, "frame {k}"),
            }
        }
    }
}
