//! Box similarities and the assignment step of OC-SORT.
//!
//! Ports `trackers/ocsort_tracker/association.py` of noahcao/OC_SORT: `iou_batch`,
//! `giou_batch`, `diou_batch`, `ciou_batch`, `ct_dist` (each rescaled as the reference does),
//! `speed_direction`, `linear_assignment`, and [`associate`] (the first, observation-centric
//! momentum round; `speed_direction_batch` is folded into it). Matrices are row-major, rows =
//! first argument (detections), columns = second argument (tracks), exactly the reference's
//! `(len(bboxes1), len(bboxes2))` layout. Boxes are `[x1, y1, x2, y2]`.

use crate::config::AssoFunc;

mod kernels;
mod lap;
mod ocm;
mod simd;

pub use lap::LapWorkspace;
pub use ocm::{associate, Association, AssociationWorkspace, OcmTracks};

/// Plain IoU (`iou_batch` entry). No epsilon: two empty boxes give NaN, as in numpy.
#[inline]
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (wh, union) = inter_union(a, b);
    wh / union
}

#[inline]
fn inter_union(a: &[f64; 4], b: &[f64; 4]) -> (f64, f64) {
    let xx1 = a[0].max(b[0]);
    let yy1 = a[1].max(b[1]);
    let xx2 = a[2].min(b[2]);
    let yy2 = a[3].min(b[3]);
    let w = (xx2 - xx1).max(0.0);
    let h = (yy2 - yy1).max(0.0);
    let wh = w * h;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - wh;
    (wh, union)
}

/// Squared distance of the centres and squared diagonal of the enclosing box.
#[inline]
fn centre_and_enclosing_diag(a: &[f64; 4], b: &[f64; 4]) -> (f64, f64) {
    let cx1 = (a[0] + a[2]) / 2.0;
    let cy1 = (a[1] + a[3]) / 2.0;
    let cx2 = (b[0] + b[2]) / 2.0;
    let cy2 = (b[1] + b[3]) / 2.0;
    let inner = (cx1 - cx2).powi(2) + (cy1 - cy2).powi(2);
    let xxc1 = a[0].min(b[0]);
    let yyc1 = a[1].min(b[1]);
    let xxc2 = a[2].max(b[2]);
    let yyc2 = a[3].max(b[3]);
    let outer = (xxc2 - xxc1).powi(2) + (yyc2 - yyc1).powi(2);
    (inner, outer)
}

/// Generalized IoU rescaled from (-1, 1) to (0, 1): `(iou - (C - U) / C + 1) / 2` with `C` the
/// enclosing box area (`giou_batch`). The reference asserts that `C > 0`; here a degenerate
/// enclosing box just yields a non-finite value.
#[inline]
pub fn giou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (wh, union) = inter_union(a, b);
    let iou = wh / union;
    let wc = a[2].max(b[2]) - a[0].min(b[0]);
    let hc = a[3].max(b[3]) - a[1].min(b[1]);
    let area_enclose = wc * hc;
    let giou = iou - (area_enclose - union) / area_enclose;
    (giou + 1.0) / 2.0
}

/// Distance IoU rescaled to (0, 1): `(iou - d²/c² + 1) / 2` with `d` the centre distance and `c`
/// the enclosing box diagonal (`diou_batch`).
#[inline]
pub fn diou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (wh, union) = inter_union(a, b);
    let iou = wh / union;
    let (inner, outer) = centre_and_enclosing_diag(a, b);
    (iou - inner / outer + 1.0) / 2.0
}

/// Complete IoU rescaled to (0, 1) (`ciou_batch`): DIoU minus `alpha * v` with
/// `v = 4/π² (atan(w2/(h2+1)) - atan(w1/(h1+1)))²` (the reference adds one pixel to the
/// heights) and `alpha = v / (1 - iou + v)`.
#[inline]
pub fn ciou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (wh, union) = inter_union(a, b);
    let iou = wh / union;
    let (inner, outer) = centre_and_enclosing_diag(a, b);
    let w1 = a[2] - a[0];
    let h1 = a[3] - a[1] + 1.0;
    let w2 = b[2] - b[0];
    let h2 = b[3] - b[1] + 1.0;
    let arctan = (w2 / h2).atan() - (w1 / h1).atan();
    let v = (4.0 / (std::f64::consts::PI.powi(2))) * arctan.powi(2);
    let s = 1.0 - iou;
    let alpha = v / (s + v);
    let ciou = iou - inner / outer - alpha * v;
    (ciou + 1.0) / 2.0
}

/// Euclidean distance of the box centres (the raw quantity of `ct_dist`).
#[inline]
pub fn centre_distance(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let cx1 = (a[0] + a[2]) / 2.0;
    let cy1 = (a[1] + a[3]) / 2.0;
    let cx2 = (b[0] + b[2]) / 2.0;
    let cy2 = (b[1] + b[3]) / 2.0;
    ((cx1 - cx2).powi(2) + (cy1 - cy2).powi(2)).sqrt()
}

/// numpy-style maximum: NaN if any element is NaN, `-inf` for an empty slice.
pub(crate) fn nan_max(v: &[f64]) -> f64 {
    let mut m = f64::NEG_INFINITY;
    for &x in v {
        if x.is_nan() {
            return f64::NAN;
        }
        if x > m {
            m = x;
        }
    }
    m
}

/// Fills `out` (cleared first) with the `a.len() x b.len()` row-major similarity matrix of
/// `func`, as the reference's `ASSO_FUNCS[func](a, b)`.
///
/// `ct_dist` is normalised over the whole matrix: `d' = d / max(d)`, result `max(d') - d'`
/// (so 1 for the closest pair and 0 for the farthest; NaN everywhere if all distances are 0).
pub fn similarity_matrix(func: AssoFunc, a: &[[f64; 4]], b: &[[f64; 4]], out: &mut Vec<f64>) {
    out.clear();
    out.reserve(a.len() * b.len());
    let pair: fn(&[f64; 4], &[f64; 4]) -> f64 = match func {
        AssoFunc::Iou => iou,
        AssoFunc::Giou => giou,
        AssoFunc::Diou => diou,
        AssoFunc::Ciou => ciou,
        AssoFunc::CtDist => centre_distance,
    };
    for ra in a {
        out.extend(b.iter().map(|rb| pair(ra, rb)));
    }
    if func == AssoFunc::CtDist {
        let max = nan_max(out);
        for v in out.iter_mut() {
            *v /= max;
        }
        let max = nan_max(out);
        for v in out.iter_mut() {
            *v = max - *v;
        }
    }
}

/// `speed_direction` (`ocsort.py`): unit vector from the centre of `b1` to the centre of `b2`,
/// returned as **(dy, dx)**, with `1e-6` added to the norm.
#[inline]
pub fn speed_direction(b1: &[f64], b2: &[f64]) -> [f64; 2] {
    let cx1 = (b1[0] + b1[2]) / 2.0;
    let cy1 = (b1[1] + b1[3]) / 2.0;
    let cx2 = (b2[0] + b2[2]) / 2.0;
    let cy2 = (b2[1] + b2[3]) / 2.0;
    let dy = cy2 - cy1;
    let dx = cx2 - cx1;
    let norm = (dy * dy + dx * dx).sqrt() + 1e-6;
    [dy / norm, dx / norm]
}

/// `linear_assignment`: minimum-cost assignment of a row-major `nr x nc` cost matrix, as
/// `(row, col)` pairs in increasing row order.
///
/// Solved as scipy's `linear_sum_assignment` (ties resolved as scipy; see the `lap` module),
/// with the buffers of `ws`. A matrix with NaN or infinite entries (on which scipy raises)
/// yields no pairs.
pub fn linear_assignment(
    nr: usize,
    nc: usize,
    cost: &[f64],
    ws: &mut LapWorkspace,
    out: &mut Vec<(usize, usize)>,
) {
    lap::solve(nr, nc, cost, ws, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }

    // Two boxes: a = [0,0,10,10] (area 100), b = [5,0,15,10] (area 100); intersection 5x10 = 50,
    // union 150, enclosing box [0,0,15,10] (area 150, diagonal² 325), centres (5,5) and (10,5).
    const A: [f64; 4] = [0.0, 0.0, 10.0, 10.0];
    const B: [f64; 4] = [5.0, 0.0, 15.0, 10.0];

    #[test]
    fn iou_hand_values() {
        close(iou(&A, &B), 50.0 / 150.0);
        close(iou(&A, &A), 1.0);
        close(iou(&A, &[20.0, 20.0, 30.0, 30.0]), 0.0);
        // Placeholder box of a never-observed track.
        close(iou(&A, &[-1.0, -1.0, -1.0, -1.0]), 0.0);
    }

    #[test]
    fn giou_hand_values() {
        // iou 1/3, enclosing = union, so giou = 1/3, rescaled (1/3 + 1) / 2 = 2/3.
        close(giou(&A, &B), 2.0 / 3.0);
        // Disjoint: c = [0,0,30,10] area 300, union 200: giou = 0 - 100/300, rescaled 1/3.
        close(giou(&A, &[20.0, 0.0, 30.0, 10.0]), (1.0 - 1.0 / 3.0) / 2.0);
    }

    #[test]
    fn diou_hand_values() {
        // d² = 25, c² = 15² + 10² = 325.
        close(diou(&A, &B), (1.0 / 3.0 - 25.0 / 325.0 + 1.0) / 2.0);
        close(diou(&A, &A), 1.0);
    }

    #[test]
    fn ciou_hand_values() {
        // Same aspect ratio: v = 0, ciou = diou.
        close(ciou(&A, &B), diou(&A, &B));
        // a = [0,0,10,10], c = [0,0,20,10]: w1=10, h1=11, w2=20, h2=11 (heights + 1).
        let c = [0.0, 0.0, 20.0, 10.0];
        let iou_v = 100.0 / 200.0;
        let inner = 25.0; // centres (5,5), (10,5)
        let outer = 20.0f64.powi(2) + 10.0f64.powi(2);
        let arctan = (20.0f64 / 11.0).atan() - (10.0f64 / 11.0).atan();
        let v = 4.0 / std::f64::consts::PI.powi(2) * arctan * arctan;
        let alpha = v / (1.0 - iou_v + v);
        close(
            ciou(&A, &c),
            (iou_v - inner / outer - alpha * v + 1.0) / 2.0,
        );
    }

    #[test]
    fn ct_dist_hand_values() {
        // Centres: dets (5,5); tracks (10,5), (5,25): distances 5 and 20, max 20.
        let mut out = Vec::new();
        similarity_matrix(
            AssoFunc::CtDist,
            &[A],
            &[B, [0.0, 20.0, 10.0, 30.0]],
            &mut out,
        );
        close(out[0], 1.0 - 0.25);
        close(out[1], 0.0);
    }

    #[test]
    fn matrix_layout_rows_are_first_argument() {
        let mut out = Vec::new();
        let c = [100.0, 100.0, 110.0, 110.0];
        similarity_matrix(AssoFunc::Iou, &[A, c], &[B, c, A], &mut out);
        assert_eq!(out.len(), 6);
        close(out[0], 1.0 / 3.0);
        close(out[1], 0.0);
        close(out[2], 1.0);
        close(out[4], 1.0);
    }

    #[test]
    fn speed_direction_is_dy_dx() {
        let v = speed_direction(&[0.0, 0.0, 2.0, 2.0], &[3.0, 4.0, 5.0, 6.0]);
        // centre (1,1) -> (4,5): dx 3, dy 4, norm 5.
        close(v[0], 4.0 / (5.0 + 1e-6));
        close(v[1], 3.0 / (5.0 + 1e-6));
    }

    #[test]
    fn linear_assignment_rectangular() {
        let mut out = Vec::new();
        let ws = &mut LapWorkspace::default();
        // 2 rows, 3 cols.
        let cost = vec![0.0, -0.9, -0.1, -0.8, -0.7, 0.0];
        linear_assignment(2, 3, &cost, ws, &mut out);
        assert_eq!(out, vec![(0, 1), (1, 0)]);
        // Tall: 3 rows, 2 cols; output sorted by row.
        let cost = vec![-0.1, 0.0, 0.0, -0.5, -0.9, 0.0];
        linear_assignment(3, 2, &cost, ws, &mut out);
        assert_eq!(out, vec![(1, 1), (2, 0)]);
        linear_assignment(2, 1, &[f64::NAN, 0.0], ws, &mut out);
        assert!(out.is_empty());
    }
}
