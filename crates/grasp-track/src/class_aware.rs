//! Class-aware tracking.
//!
//! The reference tracker is class-agnostic. [`ClassAwareOcSort`] follows boxmot's
//! `per_class` mode (`BaseTracker.per_class_decorator`): one independent OC-SORT state per
//! class, all advanced every frame with the same frame number, ids drawn from one shared
//! counter so they are unique across classes. The class-agnostic default keeps each
//! track's majority label downstream, in the continuous scene graph
//! (`grasp_core::Vote`).

use std::collections::BTreeMap;

use crate::config::{ConfigError, OcSortConfig};
use crate::tracker::{OcSort, TrackMatch};
use crate::{Detection, MultiObjectTracker, Track};

/// One [`OcSort`] per class (`Detection::class`; `None` is a class of its own).
///
/// Output order: classes in increasing order (`None` first), each in its tracker's order.
#[derive(Debug, Clone)]
pub struct ClassAwareOcSort {
    cfg: OcSortConfig,
    per_class: BTreeMap<Option<u32>, OcSort>,
    frame_count: u64,
    next_id: u64,
    groups: BTreeMap<Option<u32>, Vec<usize>>,
    buf: Vec<Track>,
    matches: Vec<TrackMatch>,
}

impl ClassAwareOcSort {
    /// A class-aware tracker; every class uses the same parameters.
    ///
    /// # Errors
    ///
    /// [`ConfigError`] when `cfg` fails [`OcSortConfig::validate`].
    pub fn new(cfg: OcSortConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            per_class: BTreeMap::new(),
            frame_count: 0,
            next_id: 0,
            groups: BTreeMap::new(),
            buf: Vec::new(),
            matches: Vec::new(),
        })
    }

    /// Frames processed so far.
    pub fn frame_count(&self) -> u64 {
        self.frame_count
    }

    /// Classes seen so far.
    pub fn classes(&self) -> impl Iterator<Item = Option<u32>> + '_ {
        self.per_class.keys().copied()
    }

    /// Tracklets matched or created in the last frame, over all classes.
    pub fn frame_matches(&self) -> &[TrackMatch] {
        &self.matches
    }

    /// Processes `frames` frames without detections, as [`OcSort::skip_empty`]: frame by
    /// frame while any class has a live tracklet, then the rest at once.
    pub fn skip_empty(&mut self, frames: u64) {
        let mut out = Vec::new();
        let mut left = frames;
        while left > 0 && self.per_class.values().any(|t| !t.is_idle()) {
            self.update_into(&[], &mut out);
            left -= 1;
        }
        self.frame_count += left;
        self.matches.clear();
    }

    /// Processes one frame; `det_index` of the output refers to `dets`.
    pub fn update(&mut self, dets: &[Detection]) -> Vec<Track> {
        let mut out = Vec::new();
        self.update_into(dets, &mut out);
        out
    }

    /// As [`ClassAwareOcSort::update`], writing into `out` (cleared first).
    pub fn update_into(&mut self, dets: &[Detection], out: &mut Vec<Track>) {
        out.clear();
        self.matches.clear();
        self.frame_count += 1;
        for g in self.groups.values_mut() {
            g.clear();
        }
        for (i, d) in dets.iter().enumerate() {
            self.groups.entry(d.class).or_default().push(i);
        }
        for (&class, idx) in &self.groups {
            if !idx.is_empty() && !self.per_class.contains_key(&class) {
                // Same parameters, already validated.
                if let Ok(t) = OcSort::new(self.cfg.clone()) {
                    self.per_class.insert(class, t);
                }
            }
        }
        for (class, trk) in self.per_class.iter_mut() {
            let idx = self.groups.get(class).map(Vec::as_slice).unwrap_or(&[]);
            trk.step(
                dets,
                Some(idx),
                self.frame_count,
                &mut self.next_id,
                &mut self.buf,
            );
            out.extend_from_slice(&self.buf);
            self.matches.extend_from_slice(trk.frame_matches());
        }
    }
}

impl MultiObjectTracker for ClassAwareOcSort {
    fn update_into(&mut self, dets: &[Detection], out: &mut Vec<Track>) {
        ClassAwareOcSort::update_into(self, dets, out);
    }

    fn skip_empty(&mut self, frames: u64) {
        ClassAwareOcSort::skip_empty(self, frames);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::Vote;

    #[test]
    fn label_vote_from_frame_matches() {
        let mut t = OcSort::new(OcSortConfig::default()).unwrap();
        // The labels of the detections matched to each track, voted per track id.
        let mut by_id: BTreeMap<u64, Vote<u32>> = BTreeMap::new();
        for f in 0..5 {
            let class = if f == 2 { 9 } else { 4 };
            let dets = [Detection {
                bbox: [f as f64, 0.0, f as f64 + 30.0, 60.0],
                score: 0.9,
                class: Some(class),
            }];
            t.update(&dets);
            for m in t.frame_matches() {
                if let Some(label) = dets.get(m.det_index).and_then(|d| d.class) {
                    by_id.entry(m.id).or_default().add(label);
                }
            }
        }
        assert_eq!(by_id[&1].majority(), Some(4));
        assert_eq!(by_id[&1].counts(), &[(4, 4), (9, 1)]);
    }

    fn det(x: f64, class: u32) -> Detection {
        Detection {
            bbox: [x, 0.0, x + 20.0, 40.0],
            score: 0.9,
            class: Some(class),
        }
    }

    #[test]
    fn class_aware_ids_unique_and_classes_separate() {
        let mut t = ClassAwareOcSort::new(OcSortConfig::default()).unwrap();
        // Two overlapping objects of different classes at the same place.
        let dets = [det(0.0, 1), det(0.0, 2), det(100.0, 1)];
        let mut ids = Vec::new();
        for _ in 0..5 {
            let out = t.update(&dets);
            assert_eq!(out.len(), 3);
            for tr in &out {
                let d = &dets[tr.det_index.unwrap()];
                assert_eq!(tr.class, d.class);
            }
            let mut frame_ids: Vec<u64> = out.iter().map(|t| t.id).collect();
            frame_ids.sort();
            frame_ids.dedup();
            assert_eq!(frame_ids.len(), 3);
            ids = frame_ids;
        }
        assert_eq!(ids, vec![1, 2, 3]);
        assert_eq!(t.classes().count(), 2);
        // A class with no detection this frame still ages.
        let out = t.update(&dets[..1]);
        assert_eq!(out.len(), 1);
    }
}
