//! The OC-SORT tracker: `KalmanBoxTracker` and `OCSort.update` of noahcao/OC_SORT
//! (`trackers/ocsort_tracker/ocsort.py`).

use std::collections::VecDeque;

use crate::association::{
    associate, linear_assignment, nan_max, similarity_matrix, speed_direction, Association,
    AssociationWorkspace, LapWorkspace, OcmTracks,
};
use crate::config::{ConfigError, OcSortConfig};
use crate::kalman::{bbox_to_z, x_to_bbox, KalmanBoxFilter};
use crate::{Detection, MultiObjectTracker, Track};

/// The reference's "no observation" placeholder `[-1, -1, -1, -1, -1]`.
const PLACEHOLDER: [f64; 5] = [-1.0; 5];

/// Sum of the 5-vector, left to right as numpy does for such a short array. The reference
/// tests `sum() >= 0` / `sum() < 0` to mean "has an observation", so a real box whose
/// coordinates and score sum to a negative value counts as unobserved; this is kept.
#[inline]
fn obs_sum(o: &[f64; 5]) -> f64 {
    o.iter().sum()
}

/// One tracklet: `KalmanBoxTracker` (`ocsort.py`).
#[derive(Debug, Clone)]
struct Tracklet {
    kf: KalmanBoxFilter,
    /// 0-based id (`KalmanBoxTracker.count` at creation).
    id: u64,
    time_since_update: u32,
    hit_streak: u32,
    age: u64,
    /// `[x1, y1, x2, y2, score]` or the placeholder.
    last_observation: [f64; 5],
    /// The tail of the `observations` dict (age -> box): only keys within `delta_t` of the
    /// current age and the newest one can ever be read, so older ones are dropped.
    observations: VecDeque<(u64, [f64; 5])>,
    /// Direction `(dy, dx)` of the motion over `delta_t` observations, if any.
    velocity: Option<[f64; 2]>,
    /// Score of the last matched detection (boxmot's `conf`).
    conf: f64,
    class: Option<u32>,
    /// Input index of the detection matched in the current frame (boxmot's `det_ind`).
    det_index: Option<usize>,
}

impl Tracklet {
    fn new(det: &[f64; 5], class: Option<u32>, det_index: usize, id: u64, delta_t: usize) -> Self {
        let bbox = [det[0], det[1], det[2], det[3]];
        Self {
            kf: KalmanBoxFilter::new(&bbox_to_z(&bbox)),
            id,
            time_since_update: 0,
            hit_streak: 0,
            age: 0,
            last_observation: PLACEHOLDER,
            observations: VecDeque::with_capacity(delta_t + 2),
            velocity: None,
            conf: det[4],
            class,
            det_index: Some(det_index),
        }
    }

    /// `observations[age - dt]` for the first `dt = k, k-1, ..., 1` present (the oldest key
    /// inside the window).
    fn obs_in_window(&self, k: usize) -> Option<&[f64; 5]> {
        // Keys are increasing, so the first key inside [age - k, age - 1] is the answer.
        let age = self.age;
        self.observations
            .iter()
            .find(|(key, _)| *key < age && *key + (k as u64) >= age)
            .map(|(_, b)| b)
    }

    /// `k_previous_obs(observations, age, k)`.
    fn k_previous_obs(&self, k: usize) -> [f64; 5] {
        match self.obs_in_window(k) {
            Some(b) => *b,
            None => self
                .observations
                .back()
                .map(|(_, b)| *b)
                .unwrap_or(PLACEHOLDER),
        }
    }

    /// `KalmanBoxTracker.predict`: clamp a shrinking area velocity, predict, age.
    fn predict(&mut self) -> [f64; 4] {
        let x = self.kf.state_mut();
        if x[6] + x[2] <= 0.0 {
            x[6] *= 0.0;
        }
        self.kf.predict();
        self.age += 1;
        if self.time_since_update > 0 {
            self.hit_streak = 0;
        }
        self.time_since_update += 1;
        x_to_bbox(self.kf.state())
    }

    /// `KalmanBoxTracker.update(bbox)` with a detection.
    fn update(&mut self, det: &[f64; 5], class: Option<u32>, det_index: usize, delta_t: usize) {
        self.det_index = Some(det_index);
        self.conf = det[4];
        self.class = class;
        if obs_sum(&self.last_observation) >= 0.0 {
            let prev = *self
                .obs_in_window(delta_t)
                .unwrap_or(&self.last_observation);
            self.velocity = Some(speed_direction(&prev, det));
        }
        self.last_observation = *det;
        // Keys older than age - delta_t can never be looked up again (except as the newest).
        let age = self.age;
        while let Some(&(key, _)) = self.observations.front() {
            if key + (delta_t as u64) < age {
                self.observations.pop_front();
            } else {
                break;
            }
        }
        self.observations.push_back((age, *det));
        self.time_since_update = 0;
        self.hit_streak += 1;
        let bbox = [det[0], det[1], det[2], det[3]];
        self.kf.update(Some(&bbox_to_z(&bbox)));
    }

    /// `KalmanBoxTracker.update(None)`.
    fn miss(&mut self) {
        self.det_index = None;
        self.kf.update(None);
    }

    /// Output box: the KF state if never re-observed, else the last observation.
    fn output_box(&self) -> [f64; 4] {
        if obs_sum(&self.last_observation) < 0.0 {
            x_to_bbox(self.kf.state())
        } else {
            let o = &self.last_observation;
            [o[0], o[1], o[2], o[3]]
        }
    }
}

/// A tracker matched or created in the current frame, with the input detection it took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrackMatch {
    /// Track id, 1-based.
    pub id: u64,
    /// Index of the detection in the slice given to `update`.
    pub det_index: usize,
}

/// Buffers reused from frame to frame, so that the steady state allocates nothing.
#[derive(Debug, Clone, Default)]
struct Scratch {
    high: Vec<usize>,
    low: Vec<usize>,
    high_boxes: Vec<[f64; 4]>,
    high_scores: Vec<f64>,
    trk_boxes: Vec<[f64; 4]>,
    velocities: Vec<[f64; 2]>,
    prev_obs: Vec<[f64; 5]>,
    assoc: Association,
    ws: AssociationWorkspace,
    left_a: Vec<[f64; 4]>,
    left_b: Vec<[f64; 4]>,
    sim: Vec<f64>,
    cost: Vec<f64>,
    lap: LapWorkspace,
    pairs: Vec<(usize, usize)>,
    removed: Vec<usize>,
    removed2: Vec<usize>,
    keep: Vec<bool>,
}

/// The class-agnostic OC-SORT tracker (`OCSort` of `ocsort.py`).
///
/// Call [`OcSort::update`] once per frame, in order, including frames without detections.
#[derive(Debug, Clone)]
pub struct OcSort {
    cfg: OcSortConfig,
    trackers: Vec<Tracklet>,
    frame_count: u64,
    next_id: u64,
    matches: Vec<TrackMatch>,
    s: Scratch,
}

impl OcSort {
    /// A tracker with the given parameters (ids restart at 1, like `KalmanBoxTracker.count = 0`
    /// in `OCSort.__init__`).
    ///
    /// # Errors
    ///
    /// [`ConfigError`] when `cfg` fails [`OcSortConfig::validate`].
    pub fn new(cfg: OcSortConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            trackers: Vec::new(),
            frame_count: 0,
            next_id: 0,
            matches: Vec::new(),
            s: Scratch::default(),
        })
    }

    /// The parameters.
    pub fn config(&self) -> &OcSortConfig {
        &self.cfg
    }

    /// Frames processed so far.
    pub fn frame_count(&self) -> u64 {
        self.frame_count
    }

    /// Number of live tracklets (output or not).
    pub fn num_tracklets(&self) -> usize {
        self.trackers.len()
    }

    /// Every tracklet matched or created in the last frame, with its detection, whether it was
    /// output or not (e.g. to vote labels over all matched detections).
    pub fn frame_matches(&self) -> &[TrackMatch] {
        &self.matches
    }

    /// Processes one frame and returns its output tracks, in the reference's order (reverse
    /// creation order of the tracklets).
    pub fn update(&mut self, dets: &[Detection]) -> Vec<Track> {
        let mut out = Vec::new();
        self.update_into(dets, &mut out);
        out
    }

    /// As [`OcSort::update`], writing into `out` (cleared first) to reuse its allocation.
    pub fn update_into(&mut self, dets: &[Detection], out: &mut Vec<Track>) {
        self.frame_count += 1;
        let mut next_id = self.next_id;
        self.step(dets, None, self.frame_count, &mut next_id, out);
        self.next_id = next_id;
    }

    /// Processes `frames` frames without detections: each ages the live tracklets (none is
    /// output in such a frame); once none is left, an empty frame only advances the frame
    /// count, so the rest of the gap is skipped at once.
    pub fn skip_empty(&mut self, frames: u64) {
        let mut out = Vec::new();
        let mut left = frames;
        while left > 0 && !self.trackers.is_empty() {
            self.update_into(&[], &mut out);
            left -= 1;
        }
        self.frame_count += left;
        self.matches.clear();
    }

    /// Whether no tracklet is alive.
    pub(crate) fn is_idle(&self) -> bool {
        self.trackers.is_empty()
    }

    /// One `OCSort.update` over `dets` (or the subset `select` of it), with the frame number
    /// and the id counter supplied by the caller so that several trackers can share them.
    pub(crate) fn step(
        &mut self,
        dets: &[Detection],
        select: Option<&[usize]>,
        frame_count: u64,
        next_id: &mut u64,
        out: &mut Vec<Track>,
    ) {
        out.clear();
        self.matches.clear();
        self.frame_count = frame_count;
        let cfg = &self.cfg;
        let s = &mut self.s;
        let delta_t = cfg.delta_t;
        let thr = cfg.iou_threshold;

        // 1. Split by score: high (> det_thresh), low (min_conf < score < det_thresh).
        s.high.clear();
        s.low.clear();
        let mut classify = |i: usize| {
            let sc = dets[i].score;
            if sc > cfg.det_thresh {
                s.high.push(i);
            } else if sc > cfg.min_conf && sc < cfg.det_thresh {
                s.low.push(i);
            }
        };
        match select {
            Some(idx) => idx.iter().copied().for_each(&mut classify),
            None => (0..dets.len()).for_each(&mut classify),
        }
        let det5 = |i: usize| {
            let d = &dets[i];
            [d.bbox[0], d.bbox[1], d.bbox[2], d.bbox[3], d.score]
        };

        // 2. Predict; drop tracklets whose prediction is not finite.
        s.trk_boxes.clear();
        s.keep.clear();
        for trk in self.trackers.iter_mut() {
            let pos = trk.predict();
            s.keep.push(pos.iter().all(|v| v.is_finite()));
            s.trk_boxes.push(pos);
        }
        if s.keep.iter().any(|k| !k) {
            let mut i = 0;
            self.trackers.retain(|_| {
                i += 1;
                s.keep[i - 1]
            });
            let mut i = 0;
            s.trk_boxes.retain(|_| {
                i += 1;
                s.keep[i - 1]
            });
        }
        s.velocities.clear();
        s.prev_obs.clear();
        for trk in &self.trackers {
            s.velocities.push(trk.velocity.unwrap_or([0.0, 0.0]));
            s.prev_obs.push(trk.k_previous_obs(delta_t));
        }

        // 3. First association: IoU + observation-centric momentum.
        s.high_boxes.clear();
        s.high_scores.clear();
        for &i in &s.high {
            s.high_boxes.push(dets[i].bbox);
            s.high_scores.push(dets[i].score);
        }
        associate(
            &s.high_boxes,
            &s.high_scores,
            OcmTracks {
                boxes: &s.trk_boxes,
                velocities: &s.velocities,
                previous_obs: &s.prev_obs,
            },
            thr,
            cfg.inertia,
            &mut s.ws,
            &mut s.assoc,
        );
        let a = &mut s.assoc;
        for &(d, t) in &a.matches {
            let di = s.high[d];
            self.trackers[t].update(&det5(di), dets[di].class, di, delta_t);
        }

        // 4. BYTE: low-score detections against the predicted boxes of unmatched tracks.
        if cfg.use_byte && !s.low.is_empty() && !a.unmatched_trks.is_empty() {
            s.left_a.clear();
            s.left_a.extend(s.low.iter().map(|&i| dets[i].bbox));
            s.left_b.clear();
            s.left_b
                .extend(a.unmatched_trks.iter().map(|&t| s.trk_boxes[t]));
            similarity_matrix(cfg.asso_func, &s.left_a, &s.left_b, &mut s.sim);
            if nan_max(&s.sim) > thr {
                let nc = s.left_b.len();
                s.cost.clear();
                s.cost.extend(s.sim.iter().map(|v| -v));
                linear_assignment(s.left_a.len(), nc, &s.cost, &mut s.lap, &mut s.pairs);
                s.removed.clear();
                for &(d, j) in &s.pairs {
                    if s.sim[d * nc + j] < thr {
                        continue;
                    }
                    let t = a.unmatched_trks[j];
                    let di = s.low[d];
                    self.trackers[t].update(&det5(di), dets[di].class, di, delta_t);
                    s.removed.push(t);
                }
                setdiff_sorted(&mut a.unmatched_trks, &mut s.removed);
            }
        }

        // 5. OCR: unmatched high detections against the last observations of unmatched tracks.
        if !a.unmatched_dets.is_empty() && !a.unmatched_trks.is_empty() {
            s.left_a.clear();
            s.left_a
                .extend(a.unmatched_dets.iter().map(|&d| s.high_boxes[d]));
            s.left_b.clear();
            s.left_b.extend(a.unmatched_trks.iter().map(|&t| {
                let o = &self.trackers[t].last_observation;
                [o[0], o[1], o[2], o[3]]
            }));
            similarity_matrix(cfg.asso_func, &s.left_a, &s.left_b, &mut s.sim);
            if nan_max(&s.sim) > thr {
                let nc = s.left_b.len();
                s.cost.clear();
                s.cost.extend(s.sim.iter().map(|v| -v));
                linear_assignment(s.left_a.len(), nc, &s.cost, &mut s.lap, &mut s.pairs);
                s.removed.clear();
                s.removed2.clear();
                for &(m0, m1) in &s.pairs {
                    if s.sim[m0 * nc + m1] < thr {
                        continue;
                    }
                    let d = a.unmatched_dets[m0];
                    let t = a.unmatched_trks[m1];
                    let di = s.high[d];
                    self.trackers[t].update(&det5(di), dets[di].class, di, delta_t);
                    s.removed.push(d);
                    s.removed2.push(t);
                }
                setdiff_sorted(&mut a.unmatched_dets, &mut s.removed);
                setdiff_sorted(&mut a.unmatched_trks, &mut s.removed2);
            }
        }

        // 6. Misses.
        for &t in &a.unmatched_trks {
            self.trackers[t].miss();
        }

        // 7. New tracklets, in `unmatched_dets` order.
        for &d in &a.unmatched_dets {
            let di = s.high[d];
            self.trackers.push(Tracklet::new(
                &det5(di),
                dets[di].class,
                di,
                *next_id,
                delta_t,
            ));
            *next_id += 1;
        }

        // 8. Output in reverse list order, then drop dead tracklets.
        let warmup = frame_count <= u64::from(cfg.min_hits);
        for trk in self.trackers.iter().rev() {
            if trk.time_since_update < 1 && (trk.hit_streak >= cfg.min_hits || warmup) {
                out.push(Track {
                    id: trk.id + 1,
                    bbox: trk.output_box(),
                    score: trk.conf,
                    class: trk.class,
                    det_index: trk.det_index,
                });
            }
        }
        for trk in &self.trackers {
            if let (0, Some(di)) = (trk.time_since_update, trk.det_index) {
                self.matches.push(TrackMatch {
                    id: trk.id + 1,
                    det_index: di,
                });
            }
        }
        let max_age = cfg.max_age;
        self.trackers.retain(|t| t.time_since_update <= max_age);
    }
}

impl MultiObjectTracker for OcSort {
    fn update_into(&mut self, dets: &[Detection], out: &mut Vec<Track>) {
        OcSort::update_into(self, dets, out);
    }

    fn skip_empty(&mut self, frames: u64) {
        OcSort::skip_empty(self, frames);
    }
}

/// `np.setdiff1d(list, removed)`: sorted unique elements of `list` not in `removed`.
fn setdiff_sorted(list: &mut Vec<usize>, removed: &mut [usize]) {
    removed.sort_unstable();
    list.retain(|x| removed.binary_search(x).is_err());
    list.sort_unstable();
    list.dedup();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(x: f64, y: f64, score: f64) -> Detection {
        Detection::new([x, y, x + 40.0, y + 80.0], score)
    }

    #[test]
    fn warmup_output_order_and_det_index() {
        let mut t = OcSort::new(OcSortConfig::default()).unwrap();
        let dets = [
            det(0.0, 0.0, 0.9),
            det(500.0, 0.0, 0.8),
            det(900.0, 0.0, 0.3),
        ];
        let out = t.update(&dets);
        // Frame 1 <= min_hits: new tracks are output at once, in reverse creation order, with
        // their KF state box (≈ the detection); the low-score detection starts nothing.
        assert_eq!(out.iter().map(|t| t.id).collect::<Vec<_>>(), vec![2, 1]);
        assert_eq!(out[0].det_index, Some(1));
        assert_eq!(out[1].det_index, Some(0));
        for tr in &out {
            let d = &dets[tr.det_index.unwrap()];
            for k in 0..4 {
                assert!((tr.bbox[k] - d.bbox[k]).abs() < 1e-3);
            }
            assert_eq!(tr.score, d.score);
        }
        assert_eq!(t.num_tracklets(), 2);
    }

    #[test]
    fn late_track_needs_min_hits_and_dies_after_max_age() {
        let cfg = OcSortConfig::default();
        let mut t = OcSort::new(cfg.clone()).unwrap();
        for _ in 0..4 {
            t.update(&[det(0.0, 0.0, 0.9)]);
        }
        // Frame 5: a new object. The creating detection is not a hit, so it is first output
        // three frames later (frame 8).
        let mut first_seen = None;
        for f in 5..=9 {
            let x = (f - 5) as f64 * 2.0;
            let out = t.update(&[det(0.0, 0.0, 0.9), det(600.0 + x, 0.0, 0.9)]);
            if first_seen.is_none() && out.iter().any(|tr| tr.id == 2) {
                first_seen = Some(f);
            }
            assert!(out.iter().any(|tr| tr.id == 1));
        }
        assert_eq!(first_seen, Some(8));
        // The new object's matched detection is index 1 of each frame.
        assert!(t.frame_matches().contains(&TrackMatch {
            id: 2,
            det_index: 1
        }));
        // Empty frames: tracks are kept while time_since_update <= max_age.
        for _ in 0..cfg.max_age {
            assert!(t.update(&[]).is_empty());
        }
        assert_eq!(t.num_tracklets(), 2);
        t.update(&[]);
        assert_eq!(t.num_tracklets(), 0);
    }

    #[test]
    fn score_split_is_strict() {
        let mut t = OcSort::new(OcSortConfig::default()).unwrap();
        // Exactly det_thresh: neither high nor low.
        assert!(t.update(&[det(0.0, 0.0, 0.6)]).is_empty());
        assert_eq!(t.num_tracklets(), 0);
    }

    #[test]
    fn byte_recovers_low_score_detection() {
        let run = |use_byte: bool| {
            let cfg = OcSortConfig {
                use_byte,
                ..OcSortConfig::default()
            };
            let mut t = OcSort::new(cfg).unwrap();
            for f in 0..6 {
                t.update(&[det(f as f64 * 3.0, 0.0, 0.9)]);
            }
            // The object's score drops below det_thresh.
            t.update(&[det(18.0, 0.0, 0.4)])
        };
        assert!(run(false).is_empty());
        let out = run(true);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].id, 1);
        assert_eq!(out[0].score, 0.4);
    }

    #[test]
    fn rejects_non_finite_config() {
        let cfg = OcSortConfig {
            iou_threshold: f64::NAN,
            ..OcSortConfig::default()
        };
        assert!(matches!(
            OcSort::new(cfg),
            Err(ConfigError::NotFinite {
                field: "iou_threshold",
                ..
            })
        ));
    }
}
