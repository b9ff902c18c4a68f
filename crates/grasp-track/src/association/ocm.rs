//! The first association round of OC-SORT: IoU plus observation-centric momentum (OCM).
//!
//! Ports `associate` and `_filter_matches` of `trackers/ocsort_tracker/association.py`
//! (noahcao/OC_SORT).

use super::kernels::{TrackBoxes, TrackTerms};
use super::simd::{iou_row, ocm_cost_row};
use super::{linear_assignment, LapWorkspace};

/// Result of one association round: matched `(det, track)` pairs and the unmatched indices, in
/// the reference's order (which decides the order in which new ids are handed out).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Association {
    /// Accepted `(det, track)` pairs.
    pub matches: Vec<(usize, usize)>,
    /// Unmatched detections: sorted indices never assigned, then assigned-but-rejected ones in
    /// assignment order (`_filter_matches`).
    pub unmatched_dets: Vec<usize>,
    /// Unmatched tracks, same construction.
    pub unmatched_trks: Vec<usize>,
}

/// Track-side inputs of [`associate`], one entry per track.
#[derive(Debug, Clone, Copy)]
pub struct OcmTracks<'a> {
    /// Predicted boxes.
    pub boxes: &'a [[f64; 4]],
    /// Velocity directions `(dy, dx)`, `(0, 0)` for tracks without one.
    pub velocities: &'a [[f64; 2]],
    /// `k_previous_obs` boxes with score; a negative score marks the placeholder.
    pub previous_obs: &'a [[f64; 5]],
}

/// Reusable buffers of [`associate`].
#[derive(Debug, Clone, Default)]
pub struct AssociationWorkspace {
    iou: Vec<f64>,
    cost: Vec<f64>,
    pairs: Vec<(usize, usize)>,
    det_matched: Vec<bool>,
    trk_matched: Vec<bool>,
    row_count: Vec<u32>,
    col_count: Vec<u32>,
    trk_boxes: TrackBoxes,
    trk_terms: TrackTerms,
    lap: LapWorkspace,
}

/// `associate` (`association.py`): the first association round with observation-centric
/// momentum.
///
/// The cost is `-(IoU + OCM)`, where the OCM term of detection `d` and track `t` is
/// `valid_t * ((π/2 - |acos(clip(v_t · u_dt))|) / π) * inertia * score_d`, with `v_t` the
/// track's velocity direction and `u_dt` the unit vector from the centre of the track's
/// `k_previous_obs` box to the centre of the detection. Plain IoU is always used here.
///
/// Quirk kept from the reference: when the thresholded IoU matrix is a partial one-to-one map
/// (every row and every column has at most one entry above the threshold, and at least one
/// exists), those pairs are taken directly and the OCM term is ignored.
#[allow(clippy::too_many_arguments)]
pub fn associate(
    det_boxes: &[[f64; 4]],
    det_scores: &[f64],
    tracks: OcmTracks<'_>,
    iou_threshold: f64,
    inertia: f64,
    ws: &mut AssociationWorkspace,
    out: &mut Association,
) {
    let nd = det_boxes.len();
    let nt = tracks.boxes.len();
    out.matches.clear();
    out.unmatched_dets.clear();
    out.unmatched_trks.clear();
    if nt == 0 {
        out.unmatched_dets.extend(0..nd);
        return;
    }
    if nd == 0 {
        out.unmatched_trks.extend(0..nt);
        return;
    }

    // IoU matrix and, on the fly, the per-row / per-column counts of entries above the
    // threshold for the one-to-one shortcut test (a.sum(1).max() == 1 and a.sum(0).max() == 1).
    // `iou_row` writes every entry of its row, so the matrix is only resized, not zeroed
    // (zeroing it was a tenth of the tracker's time at 50 objects).
    let iou_m = &mut ws.iou;
    iou_m.resize(nd * nt, 0.0);
    ws.trk_boxes.fill(tracks.boxes);
    ws.row_count.clear();
    ws.col_count.clear();
    ws.col_count.resize(nt, 0);
    for (d, det) in det_boxes.iter().enumerate() {
        let row = &mut iou_m[d * nt..(d + 1) * nt];
        let c = iou_row(det, &ws.trk_boxes, iou_threshold, row, &mut ws.col_count);
        ws.row_count.push(c);
    }
    let row_max = ws.row_count.iter().copied().max().unwrap_or(0);
    let col_max = ws.col_count.iter().copied().max().unwrap_or(0);
    let pairs = &mut ws.pairs;
    pairs.clear();
    if row_max == 1 && col_max == 1 {
        // np.argwhere order: row-major.
        for d in 0..nd {
            if ws.row_count[d] == 0 {
                continue;
            }
            let row = &iou_m[d * nt..(d + 1) * nt];
            if let Some(t) = row.iter().position(|&v| v > iou_threshold) {
                pairs.push((d, t));
            }
        }
    } else {
        // Every entry is written by `ocm_cost_row`: resized, not zeroed.
        let cost = &mut ws.cost;
        cost.resize(nd * nt, 0.0);
        // A track without a real previous observation gets valid = 0; one without velocity
        // has v = (0, 0), hence cos = 0 and a zero angle term, exactly as in the reference.
        ws.trk_terms.fill(tracks.velocities, tracks.previous_obs);
        for (d, b) in det_boxes.iter().enumerate() {
            ocm_cost_row(
                [(b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0],
                det_scores[d],
                inertia,
                &ws.trk_terms,
                &iou_m[d * nt..(d + 1) * nt],
                &mut cost[d * nt..(d + 1) * nt],
            );
        }
        linear_assignment(nd, nt, cost, &mut ws.lap, pairs);
    }
    filter_matches(
        pairs,
        iou_m,
        nt,
        nd,
        iou_threshold,
        (&mut ws.det_matched, &mut ws.trk_matched),
        out,
    );
}

/// `_filter_matches`: reject assigned pairs below the threshold, building the unmatched lists
/// in the reference order.
fn filter_matches(
    pairs: &[(usize, usize)],
    iou_m: &[f64],
    nt: usize,
    nd: usize,
    iou_threshold: f64,
    (dm, tm): (&mut Vec<bool>, &mut Vec<bool>),
    out: &mut Association,
) {
    dm.clear();
    dm.resize(nd, false);
    tm.clear();
    tm.resize(nt, false);
    for &(d, t) in pairs {
        dm[d] = true;
        tm[t] = true;
    }
    out.unmatched_dets.extend((0..nd).filter(|&d| !dm[d]));
    out.unmatched_trks.extend((0..nt).filter(|&t| !tm[t]));
    for &(d, t) in pairs {
        if iou_m[d * nt + t] < iou_threshold {
            out.unmatched_dets.push(d);
            out.unmatched_trks.push(t);
        } else {
            out.matches.push((d, t));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: [f64; 4] = [0.0, 0.0, 10.0, 10.0];

    #[test]
    fn associate_shortcut_and_filter_order() {
        let mut ws = AssociationWorkspace::default();
        let mut out = Association::default();
        let trks = [A, [100.0, 0.0, 110.0, 10.0]];
        let vel = [[0.0, 0.0]; 2];
        let prev = [[-1.0; 5]; 2];
        let tracks = OcmTracks {
            boxes: &trks,
            velocities: &vel,
            previous_obs: &prev,
        };
        // det 0 far from everything, det 1 on track 0: one-to-one shortcut.
        let dets = [[500.0, 500.0, 510.0, 510.0], [1.0, 0.0, 11.0, 10.0]];
        associate(&dets, &[0.9, 0.9], tracks, 0.3, 0.2, &mut ws, &mut out);
        assert_eq!(out.matches, vec![(1, 0)]);
        assert_eq!(out.unmatched_dets, vec![0]);
        assert_eq!(out.unmatched_trks, vec![1]);

        // Det 0 overlaps both tracks above threshold: LAP; the zero-IoU pair it assigns is
        // rejected and appended after the never-assigned ones.
        let trks = [A, [2.0, 0.0, 12.0, 10.0]];
        let tracks = OcmTracks {
            boxes: &trks,
            velocities: &vel,
            previous_obs: &prev,
        };
        let dets = [[1.0, 0.0, 11.0, 10.0], [500.0, 500.0, 510.0, 510.0]];
        associate(&dets, &[0.9, 0.9], tracks, 0.3, 0.2, &mut ws, &mut out);
        assert_eq!(out.matches.len(), 1);
        assert_eq!(out.unmatched_dets, vec![1]);
        assert_eq!(out.unmatched_trks.len(), 1);

        // No tracks.
        associate(
            &dets,
            &[0.9, 0.9],
            OcmTracks {
                boxes: &[],
                velocities: &[],
                previous_obs: &[],
            },
            0.3,
            0.2,
            &mut ws,
            &mut out,
        );
        assert_eq!(out.unmatched_dets, vec![0, 1]);
    }

    /// The OCM term prefers the detection lying in the direction of the track's motion.
    #[test]
    fn associate_momentum_breaks_near_ties() {
        let mut ws = AssociationWorkspace::default();
        let mut out = Association::default();
        // Two tracks at the same place, moving right and left; two detections shifted right
        // and left by the same amount (equal IoUs).
        let t = [10.0, 0.0, 20.0, 10.0];
        let trks = [t, t];
        let vel = [[0.0, 1.0], [0.0, -1.0]];
        let prev = [[10.0, 0.0, 20.0, 10.0, 0.9]; 2];
        let tracks = OcmTracks {
            boxes: &trks,
            velocities: &vel,
            previous_obs: &prev,
        };
        let dets = [[8.0, 0.0, 18.0, 10.0], [12.0, 0.0, 22.0, 10.0]];
        associate(&dets, &[0.9, 0.9], tracks, 0.3, 0.2, &mut ws, &mut out);
        assert_eq!(out.matches, vec![(0, 1), (1, 0)]);
    }
}
