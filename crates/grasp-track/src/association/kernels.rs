//! Inner loops of the first association round, written so that they vectorize.
//!
//! With 200 objects the first round evaluates ~40 000 detection/track pairs per frame; these
//! loops are most of the tracker's time. Track-side data is laid out as separate arrays and
//! the loops have no branches; on x86-64 CPUs with AVX2 they run compiled a second time with
//! AVX2 enabled ([`super::simd`]). FMA is deliberately not enabled: every value is computed
//! with the same IEEE operations, in the same order, on every path.

use std::f64::consts::{FRAC_PI_2, PI};

/// Track boxes (structure of arrays) for the IoU rows.
#[derive(Debug, Clone, Default)]
pub(super) struct TrackBoxes {
    x1: Vec<f64>,
    y1: Vec<f64>,
    x2: Vec<f64>,
    y2: Vec<f64>,
    area: Vec<f64>,
}

impl TrackBoxes {
    pub(super) fn fill(&mut self, boxes: &[[f64; 4]]) {
        // One column at a time: `extend` from a slice's map knows the length, so no push
        // checks the capacity.
        fill_column(&mut self.x1, boxes, |b| b[0]);
        fill_column(&mut self.y1, boxes, |b| b[1]);
        fill_column(&mut self.x2, boxes, |b| b[2]);
        fill_column(&mut self.y2, boxes, |b| b[3]);
        fill_column(&mut self.area, boxes, |b| (b[2] - b[0]) * (b[3] - b[1]));
    }
}

/// Per-track inputs of the OCM term (structure of arrays).
#[derive(Debug, Clone, Default)]
pub(super) struct TrackTerms {
    vx: Vec<f64>,
    vy: Vec<f64>,
    cx: Vec<f64>,
    cy: Vec<f64>,
    valid: Vec<f64>,
}

impl TrackTerms {
    /// `velocities` are `(dy, dx)`; `previous_obs` carry the score in slot 4, negative for the
    /// placeholder (`valid_mask = 0` in the reference).
    pub(super) fn fill(&mut self, velocities: &[[f64; 2]], previous_obs: &[[f64; 5]]) {
        let n = velocities.len().min(previous_obs.len());
        let (velocities, previous_obs) = (&velocities[..n], &previous_obs[..n]);
        fill_column(&mut self.vx, velocities, |v| v[1]);
        fill_column(&mut self.vy, velocities, |v| v[0]);
        fill_column(&mut self.cx, previous_obs, |p| (p[0] + p[2]) / 2.0);
        fill_column(&mut self.cy, previous_obs, |p| (p[1] + p[3]) / 2.0);
        fill_column(&mut self.valid, previous_obs, |p| {
            if p[4] < 0.0 {
                0.0
            } else {
                1.0
            }
        });
    }
}

/// `column` set to `f` of each of `rows`.
#[inline]
fn fill_column<T>(column: &mut Vec<f64>, rows: &[T], f: impl Fn(&T) -> f64) {
    column.clear();
    column.extend(rows.iter().map(f));
}

/// One detection's IoU row against all tracks (`iou_batch` row), plus the count of entries
/// above `thr` in the row, each also added to `col_count` (for the one-to-one shortcut test).
/// The tracker calls it through [`super::simd::iou_row`].
#[inline(always)]
pub(super) fn iou_row(
    det: &[f64; 4],
    t: &TrackBoxes,
    thr: f64,
    out: &mut [f64],
    col_count: &mut [u32],
) -> u32 {
    let n = out.len();
    let (x1, y1, x2, y2, area) = (&t.x1[..n], &t.y1[..n], &t.x2[..n], &t.y2[..n], &t.area[..n]);
    let col_count = &mut col_count[..n];
    let [a0, a1, a2, a3] = *det;
    let area_a = (a2 - a0) * (a3 - a1);
    let mut count = 0;
    for k in 0..n {
        let xx1 = a0.max(x1[k]);
        let yy1 = a1.max(y1[k]);
        let xx2 = a2.min(x2[k]);
        let yy2 = a3.min(y2[k]);
        let w = (xx2 - xx1).max(0.0);
        let h = (yy2 - yy1).max(0.0);
        let wh = w * h;
        let v = wh / (area_a + area[k] - wh);
        out[k] = v;
        let above = u32::from(v > thr);
        col_count[k] += above;
        count += above;
    }
    count
}

/// One detection's row of the first-round cost `-(iou + angle_cost)`, in the reference's
/// operation order: `u = (c_det - c_prev) / (|c_det - c_prev| + 1e-6)`,
/// `cos = clip(vx ux + vy uy, -1, 1)`, `diff = (π/2 - acos(cos)) / π`,
/// `angle_cost = ((valid diff) inertia) score`. The tracker calls it through
/// [`super::simd::ocm_cost_row`].
#[inline(always)]
pub(super) fn ocm_cost_row(
    centre: [f64; 2],
    score: f64,
    inertia: f64,
    t: &TrackTerms,
    iou_row: &[f64],
    cost_row: &mut [f64],
) {
    let n = cost_row.len();
    let (vx, vy, cx, cy, valid) = (
        &t.vx[..n],
        &t.vy[..n],
        &t.cx[..n],
        &t.cy[..n],
        &t.valid[..n],
    );
    let iou_row = &iou_row[..n];
    let [cx1, cy1] = centre;
    for k in 0..n {
        let dx = cx1 - cx[k];
        let dy = cy1 - cy[k];
        let norm = (dx * dx + dy * dy).sqrt() + 1e-6;
        let cos = (vx[k] * (dx / norm) + vy[k] * (dy / norm)).clamp(-1.0, 1.0);
        let diff_angle = (FRAC_PI_2 - acos(cos)) / PI;
        let angle_cost = ((valid[k] * diff_angle) * inertia) * score;
        cost_row[k] = -(iou_row[k] + angle_cost);
    }
}

/// `acos` without branches, so that [`ocm_cost_row`] vectorizes (the libm call was more than
/// half of the tracker's time on 200 objects).
///
/// This is the classic fdlibm `e_acos.c` method (Sun Microsystems, 1993: "Developed at SunSoft,
/// a Sun Microsystems, Inc. business. Permission to use, copy, modify, and distribute this
/// software is freely granted, provided that this notice is preserved."): a rational
/// approximation `R(z)` of `(asin(√z) - √z) / √z³` on `[0, 0.25]`, used directly for
/// `|x| < 0.5` and through `acos(x) = 2 asin(√((1-|x|)/2))` (with a split square root for
/// `x > 0.5`) otherwise. Its error is below one ulp, i.e. within what separates numpy builds
/// (whose SIMD `arccos` differs from libm by a few ulps), far below anything the tracker's
/// decisions can see. Input must be in `[-1, 1]` (or NaN, which propagates).
// The coefficients are written as published, more digits than a double holds.
#[allow(clippy::excessive_precision)]
#[inline(always)]
pub(super) fn acos(x: f64) -> f64 {
    // The double nearest π/2 (fdlibm's pio2_hi, 1.57079632679489655800e+00).
    const PIO2_HI: f64 = FRAC_PI_2;
    const PIO2_LO: f64 = 6.123_233_995_736_766_035_87e-17;
    const PS0: f64 = 1.666_666_666_666_666_574_15e-01;
    const PS1: f64 = -3.255_658_186_224_009_154_05e-01;
    const PS2: f64 = 2.012_125_321_348_629_258_81e-01;
    const PS3: f64 = -4.005_553_450_067_941_140_27e-02;
    const PS4: f64 = 7.915_349_942_898_145_321_76e-04;
    const PS5: f64 = 3.479_331_075_960_211_675_70e-05;
    const QS1: f64 = -2.403_394_911_734_414_218_78e+00;
    const QS2: f64 = 2.020_945_760_233_505_694_71e+00;
    const QS3: f64 = -6.882_839_716_054_532_930_30e-01;
    const QS4: f64 = 7.703_815_055_590_193_527_91e-02;
    #[inline(always)]
    fn r(z: f64) -> f64 {
        let p = z * (PS0 + z * (PS1 + z * (PS2 + z * (PS3 + z * (PS4 + z * PS5)))));
        let q = 1.0 + z * (QS1 + z * (QS2 + z * (QS3 + z * QS4)));
        p / q
    }
    let a = x.abs();
    let small = a < 0.5;
    let zbig = (1.0 - a) * 0.5;
    let z = if small { x * x } else { zbig };
    let rz = r(z);
    let s = zbig.sqrt();
    // |x| < 0.5.
    let res_small = PIO2_HI - (x - (PIO2_LO - x * rz));
    // x <= -0.5.
    let res_neg = 2.0 * (PIO2_HI - (s + (rz * s - PIO2_LO)));
    // x >= 0.5: s = df + c with df the high half of s.
    let df = f64::from_bits(s.to_bits() & 0xffff_ffff_0000_0000);
    let c = (zbig - df * df) / (s + df);
    let res_pos = 2.0 * (df + (rz * s + c));
    let res_pos = if x == 1.0 { 0.0 } else { res_pos };
    if small {
        res_small
    } else if x < 0.0 {
        res_neg
    } else {
        res_pos
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branchless_acos_within_one_ulp() {
        let ulp = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        let mut worst = 0;
        let n = 200_000;
        for i in 0..=n {
            let x = -1.0 + 2.0 * (i as f64) / (n as f64);
            worst = worst.max(ulp(acos(x), x.acos()));
        }
        for x in [
            -1.0,
            -0.5,
            -0.499_999_9,
            0.0,
            -0.0,
            1e-300,
            0.5,
            0.97,
            0.975,
            1.0 - 1e-16,
            1.0,
        ] {
            worst = worst.max(ulp(acos(x), x.acos()));
        }
        assert!(worst <= 1, "worst {worst} ulp");
        assert_eq!(acos(1.0), 0.0);
        assert_eq!(acos(0.0), FRAC_PI_2);
        assert!(acos(f64::NAN).is_nan());
    }

    #[test]
    fn iou_row_matches_scalar_iou() {
        let trks = [
            [0.0, 0.0, 10.0, 10.0],
            [5.0, 0.0, 15.0, 10.0],
            [100.0, 0.0, 110.0, 10.0],
            [-1.0, -1.0, -1.0, -1.0],
            [1.0, 2.0, 9.5, 12.25],
        ];
        let mut tb = TrackBoxes::default();
        tb.fill(&trks);
        let det = [2.0, 1.0, 12.0, 11.0];
        let mut out = vec![0.0; trks.len()];
        let mut cols = vec![0; trks.len()];
        let n = iou_row(&det, &tb, 0.3, &mut out, &mut cols);
        for (k, t) in trks.iter().enumerate() {
            assert_eq!(out[k].to_bits(), super::super::iou(&det, t).to_bits());
        }
        assert_eq!(n, cols.iter().sum::<u32>());
        assert_eq!(n, out.iter().filter(|&&v| v > 0.3).count() as u32);
    }
}
