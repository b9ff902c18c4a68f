//! The constant-velocity Kalman filter of OC-SORT over `(cx, cy, area, aspect)`, with the
//! observation-centric re-update (ORU).
//!
//! Ports `KalmanFilterNew` (noahcao/OC_SORT `trackers/ocsort_tracker/kalmanfilter.py`) as
//! configured by `KalmanBoxTracker.__init__` (`ocsort.py`), and the box conversions
//! `convert_bbox_to_z` / `convert_x_to_bbox` of `ocsort.py`.
//!
//! State `x = [cx, cy, s, r, vcx, vcy, vs]`, measurement `z = [cx, cy, s, r]`:
//! `F = I7` with `F[0,4] = F[1,5] = F[2,6] = 1`, `H = [I4 | 0]`, `R = diag(1, 1, 10, 10)`,
//! `P0 = diag(10, 10, 10, 10, 1e4, 1e4, 1e4)`, `Q = diag(1, 1, 1, 1, 0.01, 0.01, 1e-4)`.
//!
//! Every one of `F`, `H`, `P0`, `Q` and `R` keeps the four coordinates apart: `F` only couples
//! `cx`, `cy` and `s` with their own velocities, and the noises are diagonal. So `P` stays
//! block-diagonal, its other entries exact zeros that every step multiplies by zero again, and
//! `S = HPHᵀ + R` stays diagonal. The filter stores only the blocks (three 2×2 position-velocity
//! blocks and the aspect ratio's variance) and computes, for each stored entry, exactly the
//! non-zero terms of the dense product in the dense product's order, so the results have the
//! bits of the dense 7×7 filter (`tests::blocks_have_the_dense_filters_bits` runs both) at a
//! tenth of the cost; the filter was most of the tracker's arithmetic.

use nalgebra::{SMatrix, SVector};

/// Filter state `[cx, cy, s, r, vcx, vcy, vs]`.
pub type StateVector = SVector<f64, 7>;
/// State covariance.
pub type StateCovariance = SMatrix<f64, 7, 7>;
/// Measurement `[cx, cy, s, r]`.
pub type Measurement = SVector<f64, 4>;

/// Diagonal of the measurement noise `R` (`eye(4); R[2:,2:] *= 10`).
pub const R_DIAG: [f64; 4] = [1.0, 1.0, 10.0, 10.0];
/// Diagonal of the initial covariance `P0` (`eye(7); P[4:,4:] *= 1000; P *= 10`).
pub const P0_DIAG: [f64; 7] = [10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4];
/// Diagonal of the process noise `Q` (`eye(7); Q[-1,-1] *= 0.01; Q[4:,4:] *= 0.01`).
pub const Q_DIAG: [f64; 7] = [1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 1e-4];

/// `convert_bbox_to_z`: `[x1, y1, x2, y2]` to `[cx, cy, w*h, w/(h+1e-6)]`.
#[inline]
pub fn bbox_to_z(b: &[f64; 4]) -> Measurement {
    let w = b[2] - b[0];
    let h = b[3] - b[1];
    let x = b[0] + w / 2.0;
    let y = b[1] + h / 2.0;
    Measurement::new(x, y, w * h, w / (h + 1e-6))
}

/// `convert_x_to_bbox`: `w = sqrt(s*r)`, `h = s/w`, back to corners. No clamping: a negative
/// `s*r` yields NaN, which makes the tracker drop the track (as the reference does).
#[inline]
pub fn x_to_bbox(x: &StateVector) -> [f64; 4] {
    let w = (x[2] * x[3]).sqrt();
    let h = x[2] / w;
    [
        x[0] - w / 2.0,
        x[1] - h / 2.0,
        x[0] + w / 2.0,
        x[1] + h / 2.0,
    ]
}

/// The state saved by `freeze()`: the prior of the first missed frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Frozen {
    x: StateVector,
    p: Covariance,
}

/// The covariance of one coordinate and its velocity, `[[pp, pv], [vp, vv]]`. The two
/// off-diagonal entries are kept apart: they are equal in exact arithmetic, not in floating
/// point, and the dense filter keeps both.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    pp: f64,
    pv: f64,
    vp: f64,
    vv: f64,
}

/// The non-zero part of `P`: blocks for `cx`, `cy`, `s` with their velocities, and `r` alone.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Covariance {
    blocks: [Block; 3],
    r: f64,
}

impl Covariance {
    fn initial() -> Self {
        let block = |c: usize| Block {
            pp: P0_DIAG[c],
            pv: 0.0,
            vp: 0.0,
            vv: P0_DIAG[c + 4],
        };
        Self {
            blocks: [block(0), block(1), block(2)],
            r: P0_DIAG[3],
        }
    }

    fn dense(&self) -> StateCovariance {
        let mut p = StateCovariance::zeros();
        for (c, b) in self.blocks.iter().enumerate() {
            p[(c, c)] = b.pp;
            p[(c, c + 4)] = b.pv;
            p[(c + 4, c)] = b.vp;
            p[(c + 4, c + 4)] = b.vv;
        }
        p[(3, 3)] = self.r;
        p
    }
}

/// `KalmanFilterNew` restricted to what OC-SORT uses.
///
/// The reference keeps the full `history_obs` list (one entry per `update()` call, `None` for a
/// miss). Only two facts of it are ever read by `unfreeze()`: the last non-`None` entry before
/// the gap, and how many entries separate it from the new observation. Those two are kept here
/// instead of the list.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanBoxFilter {
    x: StateVector,
    p: Covariance,
    /// `observed`: the last `update()` had a measurement.
    observed: bool,
    /// `attr_saved`.
    frozen: Option<Frozen>,
    /// Last non-`None` entry of `history_obs`.
    last_z: Option<Measurement>,
    /// Number of `None` entries of `history_obs` after `last_z`.
    misses: usize,
}

impl KalmanBoxFilter {
    /// A filter at `x = [z; 0, 0, 0]`, `P = P0` (`KalmanBoxTracker.__init__`). The creating
    /// measurement only seeds the state; it is not part of the observation history.
    pub fn new(z: &Measurement) -> Self {
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(z);
        Self {
            x,
            p: Covariance::initial(),
            observed: false,
            frozen: None,
            last_z: None,
            misses: 0,
        }
    }

    /// Current state estimate.
    pub fn state(&self) -> &StateVector {
        &self.x
    }

    /// Mutable state, for the tracker's area-velocity clamp (`KalmanBoxTracker.predict`).
    pub fn state_mut(&mut self) -> &mut StateVector {
        &mut self.x
    }

    /// Current state covariance (built from the stored blocks; the entries between
    /// coordinates are zero).
    pub fn covariance(&self) -> StateCovariance {
        self.p.dense()
    }

    /// Whether a frozen state is waiting for a re-observation (the track is in a gap that
    /// started after at least one observation).
    pub fn is_frozen(&self) -> bool {
        self.frozen.is_some()
    }

    /// `KalmanFilterNew.predict`: `x = F x`, `P = F P Fᵀ + Q`.
    #[inline]
    pub fn predict(&mut self) {
        let x = &mut self.x;
        x[0] += x[4];
        x[1] += x[5];
        x[2] += x[6];
        // P = F P Fᵀ + Q, per block: first row c gains row c+4 (A = F P), then column c gains
        // column c+4 (A Fᵀ), as the dense products add them.
        for (c, b) in self.p.blocks.iter_mut().enumerate() {
            b.pp += b.vp;
            b.pv += b.vv;
            b.pp += b.pv;
            b.vp += b.vv;
            b.pp += Q_DIAG[c];
            b.vv += Q_DIAG[c + 4];
        }
        self.p.r += Q_DIAG[3];
    }

    /// `KalmanFilterNew.update`.
    ///
    /// * `None`: on the first miss after an observation, freeze the current (prior) state;
    ///   nothing else is computed.
    /// * `Some(z)` after a gap that was frozen: unfreeze, i.e. restore the frozen prior and
    ///   replay a virtual linear trajectory from the last observation to `z` (ORU), then update
    ///   with `z` itself, so the re-found frame is updated twice, as in the reference.
    pub fn update(&mut self, z: Option<&Measurement>) {
        match z {
            None => {
                self.misses += 1;
                if self.observed {
                    self.frozen = Some(Frozen {
                        x: self.x,
                        p: self.p,
                    });
                }
                self.observed = false;
            }
            Some(z) => {
                let replayed = !self.observed && self.unfreeze(z);
                if !replayed {
                    self.last_z = Some(*z);
                    self.misses = 0;
                }
                self.observed = true;
                self.correct(z);
            }
        }
    }

    /// `KalmanFilterNew.unfreeze`: returns false when there was nothing frozen.
    ///
    /// The history is restored to end at the last real observation `z1`, and the gap
    /// `i2 - i1` is the number of misses plus one. Boxes are interpolated linearly in
    /// `(cx, cy, w, h)` and each virtual box is fed through `update`, with a plain `predict`
    /// (no area clamp) between them. The virtual boxes become the new history, so the last
    /// history entry is the last virtual box, not `z` itself.
    fn unfreeze(&mut self, z2: &Measurement) -> bool {
        let Some(saved) = self.frozen.take() else {
            return false;
        };
        let Some(z1) = self.last_z else {
            // Unreachable: freezing requires a previous observation.
            return false;
        };
        self.x = saved.x;
        self.p = saved.p;
        let gap = self.misses + 1;
        let (x1, y1, s1, r1) = (z1[0], z1[1], z1[2], z1[3]);
        let (w1, h1) = ((s1 * r1).sqrt(), (s1 / r1).sqrt());
        let (x2, y2, s2, r2) = (z2[0], z2[1], z2[2], z2[3]);
        let (w2, h2) = ((s2 * r2).sqrt(), (s2 / r2).sqrt());
        let g = gap as f64;
        let (dx, dy, dw, dh) = ((x2 - x1) / g, (y2 - y1) / g, (w2 - w1) / g, (h2 - h1) / g);
        for i in 0..gap {
            let k = (i + 1) as f64;
            let x = x1 + k * dx;
            let y = y1 + k * dy;
            let w = w1 + k * dw;
            let h = h1 + k * dh;
            let virt = Measurement::new(x, y, w * h, w / h);
            self.last_z = Some(virt);
            self.misses = 0;
            self.correct(&virt);
            if i != gap - 1 {
                self.predict();
            }
        }
        true
    }

    /// The measurement update proper, Joseph form:
    /// `y = z - Hx; S = HPHᵀ + R; K = PHᵀ S⁻¹; x += Ky; P = (I-KH) P (I-KH)ᵀ + K R Kᵀ`.
    ///
    /// `S` is diagonal; its inverse is what nalgebra's cofactor formula (`try_inverse`, which
    /// the dense filter calls) gives for a diagonal matrix: each entry the product of the other
    /// three diagonal entries times `1 / det`, in that formula's order.
    #[inline]
    fn correct(&mut self, z: &Measurement) {
        let p = &mut self.p;
        let s = [
            p.blocks[0].pp + R_DIAG[0],
            p.blocks[1].pp + R_DIAG[1],
            p.blocks[2].pp + R_DIAG[2],
            p.r + R_DIAG[3],
        ];
        let det = s[0] * (s[1] * s[2] * s[3]);
        let inv = if det == 0.0 {
            // The dense filter's failed inverse: NaN everywhere, and the tracker drops the track.
            [f64::NAN; 4]
        } else {
            let inv_det = 1.0 / det;
            [
                s[1] * s[2] * s[3] * inv_det,
                s[0] * s[2] * s[3] * inv_det,
                s[0] * s[1] * s[3] * inv_det,
                s[0] * s[1] * s[2] * inv_det,
            ]
        };
        let x = &mut self.x;
        for (c, b) in p.blocks.iter_mut().enumerate() {
            let (ka, kv) = (b.pp * inv[c], b.vp * inv[c]);
            let y = z[c] - x[c];
            x[c] += ka * y;
            x[c + 4] += kv * y;
            // I - KH restricted to the block: [[1 - ka, 0], [0 - kv, 1]].
            let (iaa, iva) = (1.0 - ka, 0.0 - kv);
            let (aaa, aav) = (iaa * b.pp, iaa * b.pv);
            let (ava, avv) = (iva * b.pp + b.vp, iva * b.pv + b.vv);
            let r = R_DIAG[c];
            b.pp = aaa * iaa + ka * r * ka;
            b.pv = (aaa * iva + aav) + ka * r * kv;
            b.vp = ava * iaa + kv * r * ka;
            b.vv = (ava * iva + avv) + kv * r * kv;
        }
        let kr = p.r * inv[3];
        let y = z[3] - x[3];
        x[3] += kr * y;
        let i = 1.0 - kr;
        p.r = i * p.r * i + kr * R_DIAG[3] * kr;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} vs {b}");
    }

    /// The dense 7×7 filter the block filter replaced, kept as the reference: nalgebra's
    /// inverse of `S` and the dense Joseph products.
    type Gain = SMatrix<f64, 7, 4>;

    struct Dense {
        x: StateVector,
        p: StateCovariance,
    }

    impl Dense {
        fn predict(&mut self) {
            let x = &mut self.x;
            x[0] += x[4];
            x[1] += x[5];
            x[2] += x[6];
            let p = &mut self.p;
            for i in 0..3 {
                for j in 0..7 {
                    p[(i, j)] += p[(i + 4, j)];
                }
            }
            for j in 0..3 {
                for i in 0..7 {
                    p[(i, j)] += p[(i, j + 4)];
                }
            }
            for (i, q) in Q_DIAG.iter().enumerate() {
                p[(i, i)] += q;
            }
        }

        fn correct(&mut self, z: &Measurement) {
            let pht: Gain = self.p.fixed_columns::<4>(0).into_owned();
            let mut s: SMatrix<f64, 4, 4> = pht.fixed_rows::<4>(0).into_owned();
            for (i, r) in R_DIAG.iter().enumerate() {
                s[(i, i)] += r;
            }
            let si = s
                .try_inverse()
                .unwrap_or_else(|| SMatrix::<f64, 4, 4>::from_element(f64::NAN));
            let k: Gain = pht * si;
            let y = z - self.x.fixed_rows::<4>(0);
            self.x += k * y;
            let mut ikh = StateCovariance::identity();
            for i in 0..7 {
                for j in 0..4 {
                    ikh[(i, j)] -= k[(i, j)];
                }
            }
            let mut kr = k;
            for j in 0..4 {
                for i in 0..7 {
                    kr[(i, j)] *= R_DIAG[j];
                }
            }
            self.p = ikh * self.p * ikh.transpose() + kr * k.transpose();
        }
    }

    fn same_bits(kf: &KalmanBoxFilter, d: &Dense, what: &str) {
        for (i, (a, b)) in kf.state().iter().zip(d.x.iter()).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "{what}: x[{i}] {a} vs {b}");
        }
        let p = kf.covariance();
        for i in 0..7 {
            for j in 0..7 {
                let (a, b) = (p[(i, j)], d.p[(i, j)]);
                // Entries between coordinates are zeros of either sign in the dense filter.
                let same = if a == 0.0 && b == 0.0 {
                    true
                } else {
                    a.to_bits() == b.to_bits()
                };
                assert!(same, "{what}: P[{i},{j}] {a} vs {b}");
            }
        }
    }

    /// Random tracks (jittered motion, resizing boxes, misses and re-observations with ORU,
    /// the tracker's area-velocity clamp) through the block filter and the dense one: the
    /// same bits after every step.
    #[test]
    fn blocks_have_the_dense_filters_bits() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut steps = 0;
        for track in 0..200 {
            let scale = [1.0, 30.0, 400.0][track % 3];
            let mut b = [
                rnd() * 1000.0,
                rnd() * 600.0,
                20.0 + rnd() * scale,
                20.0 + rnd() * scale,
            ];
            b[2] += b[0];
            b[3] += b[1];
            let z0 = bbox_to_z(&b);
            let mut kf = KalmanBoxFilter::new(&z0);
            let mut x = StateVector::zeros();
            x.fixed_rows_mut::<4>(0).copy_from(&z0);
            let mut d = Dense {
                x,
                p: StateCovariance::from_diagonal(&StateVector::from(P0_DIAG)),
            };
            let (vx, vy, grow) = (rnd() * 8.0 - 4.0, rnd() * 4.0 - 2.0, rnd() * 2.0 - 1.0);
            // The dense twin has no ORU of its own: it mirrors every step without a gap and
            // is re-seeded from the block filter after a re-observation.
            for step in 0..60 {
                for i in [0, 2] {
                    b[i] += vx + rnd() - 0.5;
                }
                for i in [1, 3] {
                    b[i] += vy + rnd() - 0.5;
                }
                b[2] += grow;
                b[3] += grow * 0.5;
                kf.predict();
                d.predict();
                if kf.state()[6] + kf.state()[2] <= 0.0 {
                    kf.state_mut()[6] = 0.0;
                    d.x[6] = 0.0;
                }
                same_bits(&kf, &d, &format!("track {track} step {step} predict"));
                let miss = rnd() < 0.15;
                if miss {
                    kf.update(None);
                } else if kf.is_frozen() {
                    // ORU replays its own predict/correct sequence, checked below through
                    // `correct` alone; take the block filter's result as the twin's start.
                    kf.update(Some(&bbox_to_z(&b)));
                    d.x = *kf.state();
                    d.p = kf.covariance();
                } else {
                    let z = bbox_to_z(&b);
                    kf.update(Some(&z));
                    d.correct(&z);
                }
                same_bits(&kf, &d, &format!("track {track} step {step} update"));
                steps += 1;
            }
        }
        assert_eq!(steps, 12_000);
        // ORU's virtual corrections: correct() alone, from states with large gains.
        let mut kf = KalmanBoxFilter::new(&Measurement::new(100.0, 50.0, 400.0, 0.5));
        let mut d = Dense {
            x: *kf.state(),
            p: kf.covariance(),
        };
        for k in 0..30 {
            let z = Measurement::new(100.0 + 7.0 * f64::from(k), 50.0, 400.0 + f64::from(k), 0.5);
            for _ in 0..(k % 4) {
                kf.predict();
                d.predict();
            }
            kf.correct(&z);
            d.correct(&z);
            same_bits(&kf, &d, &format!("correct {k}"));
        }
    }

    #[test]
    fn conversions_round_trip() {
        let b = [10.0, 20.0, 50.0, 100.0];
        let z = bbox_to_z(&b);
        assert_eq!(z[0], 30.0);
        assert_eq!(z[1], 60.0);
        assert_eq!(z[2], 3200.0);
        assert_close(z[3], 40.0 / (80.0 + 1e-6), 0.0);
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(&z);
        let back = x_to_bbox(&x);
        for (a, b) in back.iter().zip(b) {
            assert_close(*a, b, 1e-6);
        }
        // Negative area: NaN, no clamping.
        x[2] = -1.0;
        assert!(x_to_bbox(&x).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn predict_from_initial_state() {
        let z = Measurement::new(100.0, 50.0, 400.0, 0.5);
        let mut kf = KalmanBoxFilter::new(&z);
        kf.state_mut()[4] = 2.0;
        kf.state_mut()[5] = -1.0;
        kf.state_mut()[6] = 3.0;
        kf.predict();
        let x = kf.state();
        assert_eq!(x.as_slice(), &[102.0, 49.0, 403.0, 0.5, 2.0, -1.0, 3.0]);
        // P = F P0 Fᵀ + Q: position blocks 10 + 1e4 + 1, cross terms 1e4, r 10 + 1.
        let p = kf.covariance();
        assert_eq!(p[(0, 0)], 10011.0);
        assert_eq!(p[(2, 2)], 10011.0);
        assert_eq!(p[(3, 3)], 11.0);
        assert_eq!(p[(0, 4)], 1e4);
        assert_eq!(p[(4, 0)], 1e4);
        assert_eq!(p[(4, 4)], 1e4 + 0.01);
        assert_eq!(p[(6, 6)], 1e4 + 1e-4);
        assert_eq!(p[(0, 1)], 0.0);
        assert_eq!(p[(0, 5)], 0.0);
    }

    /// One predict + update from the initial state, against values worked out by hand: the
    /// filter decouples per coordinate, so for cx, with prior `Pxx = 10011`, `Pxv = 1e4`,
    /// `Pvv = 10000.01` and `R = 1`: `S = 10012`, `K = [10011, 1e4] / 10012`.
    #[test]
    fn update_matches_hand_computation() {
        let z0 = Measurement::new(100.0, 50.0, 400.0, 0.5);
        let mut kf = KalmanBoxFilter::new(&z0);
        kf.predict();
        let z1 = Measurement::new(104.0, 50.0, 400.0, 0.5);
        kf.update(Some(&z1));
        let x = kf.state();
        let s = 10012.0;
        let k_pos = 10011.0 / s;
        let k_vel = 1e4 / s;
        assert_close(x[0], 100.0 + k_pos * 4.0, 1e-9);
        assert_close(x[4], k_vel * 4.0, 1e-9);
        assert_close(x[1], 50.0, 1e-12);
        assert_close(x[5], 0.0, 1e-12);
        // Posterior covariance (Joseph form equals the simple form for the optimal gain).
        let p = kf.covariance();
        let pxx = 10011.0 - k_pos * 10011.0;
        let pxv = 1e4 - k_pos * 1e4;
        let pvv = 10000.01 - k_vel * 1e4;
        assert_close(p[(0, 0)], pxx, 1e-8);
        assert_close(p[(0, 4)], pxv, 1e-8);
        assert_close(p[(4, 0)], pxv, 1e-8);
        assert_close(p[(4, 4)], pvv, 1e-6);
        // Area coordinate: R = 10, prior 10011, so K = 10011 / 10021.
        let kf2 = {
            let mut f = KalmanBoxFilter::new(&z0);
            f.predict();
            f.update(Some(&Measurement::new(100.0, 50.0, 420.0, 0.5)));
            f
        };
        assert_close(kf2.state()[2], 400.0 + 20.0 * 10011.0 / 10021.0, 1e-9);
        assert_close(kf2.state()[6], 20.0 * 1e4 / 10021.0, 1e-9);
    }

    #[test]
    fn miss_without_previous_observation_does_not_freeze() {
        let z0 = Measurement::new(0.0, 0.0, 100.0, 1.0);
        let mut kf = KalmanBoxFilter::new(&z0);
        kf.predict();
        kf.update(None);
        assert!(!kf.is_frozen());
        kf.predict();
        kf.update(Some(&z0));
        assert!(!kf.is_frozen());
        kf.predict();
        kf.update(None);
        assert!(kf.is_frozen());
    }

    /// ORU: re-observing after a gap equals restoring the first missed prior, replaying the
    /// interpolated virtual boxes, then updating with the real measurement once more.
    #[test]
    fn oru_replays_virtual_trajectory() {
        let za = Measurement::new(100.0, 100.0, 2000.0, 0.5);
        let zb = Measurement::new(110.0, 102.0, 2100.0, 0.5);
        let zc = Measurement::new(150.0, 120.0, 2400.0, 0.6);

        let mut kf = KalmanBoxFilter::new(&za);
        kf.predict();
        kf.update(Some(&zb));
        // Three missed frames.
        kf.predict();
        let frozen = kf.clone();
        kf.update(None);
        assert!(kf.is_frozen());
        for _ in 0..2 {
            kf.predict();
            kf.update(None);
        }
        kf.predict();
        kf.update(Some(&zc));
        assert!(!kf.is_frozen());

        // Manual replay from the frozen prior, gap = 4.
        let mut m = frozen;
        let (w1, h1) = ((zb[2] * zb[3]).sqrt(), (zb[2] / zb[3]).sqrt());
        let (w2, h2) = ((zc[2] * zc[3]).sqrt(), (zc[2] / zc[3]).sqrt());
        for i in 0..4 {
            let t = (i + 1) as f64;
            let x = zb[0] + t * (zc[0] - zb[0]) / 4.0;
            let y = zb[1] + t * (zc[1] - zb[1]) / 4.0;
            let w = w1 + t * (w2 - w1) / 4.0;
            let h = h1 + t * (h2 - h1) / 4.0;
            m.correct(&Measurement::new(x, y, w * h, w / h));
            if i != 3 {
                m.predict();
            }
        }
        m.correct(&zc);
        assert_eq!(kf.state(), m.state());
        assert_eq!(kf.covariance(), m.covariance());

        // The result differs from a plain update (no ORU).
        let mut plain = KalmanBoxFilter::new(&za);
        plain.predict();
        plain.update(Some(&zb));
        for _ in 0..3 {
            plain.predict();
        }
        plain.predict();
        plain.correct(&zc);
        // (the aspect ratio has no velocity: only the replay moves it part of the way).
        assert!((plain.state()[3] - kf.state()[3]).abs() > 1e-3);
        assert!((plain.covariance()[(4, 4)] - kf.covariance()[(4, 4)]).abs() > 1e-3);

        // A second gap interpolates from the last virtual box (≈ zc).
        kf.predict();
        kf.update(None);
        kf.predict();
        kf.update(Some(&zc));
        assert!(kf.state().iter().all(|v| v.is_finite()));
    }
}
