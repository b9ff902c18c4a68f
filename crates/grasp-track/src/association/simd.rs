//! The AVX2 builds of the association's inner loops, and the only `unsafe` of the crate.
//!
//! The loops are plain Rust written to vectorize ([`kernels::iou_row`],
//! [`kernels::ocm_cost_row`], [`lap::first_scan`]). On x86-64 each function here compiles its
//! loop a second time with AVX2 enabled (four f64 lanes a step instead of SSE2's two) and runs
//! that build when the CPU has AVX2, asked at run time (std caches the answer); elsewhere it is
//! the loop itself. FMA stays off, so both builds do the same IEEE operations in the same order
//! and give the same bits (the tests below compare them). The `unsafe` is the call of an AVX2
//! build after the CPU said it has AVX2: a safe `#[target_feature]` function may be called
//! without `unsafe` only from code compiled with the same features.
//!
//! Measured (callgrind, whole `grasp track` process): 50 objects x 400 frames 84.1 M
//! instructions with the AVX2 builds against 123.4 M without; the golden synth200 sequence
//! 637 M against 1,257 M.

#![allow(unsafe_code)]

use super::kernels::{self, TrackBoxes, TrackTerms};
use super::lap;

/// `$vis fn $name(..) [-> $ret]`: `$plain` through its AVX2 build when the CPU has AVX2, else
/// `$plain` itself. `$plain` must be `#[inline(always)]`, so that the build compiles it.
macro_rules! avx2_or_plain {
    ($(#[$doc:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $plain:path;) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2_build($($arg: $ty),*) $(-> $ret)? {
                    $plain($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: `avx2_build` needs AVX2, and the CPU has it (just asked).
                    return unsafe { avx2_build($($arg),*) };
                }
            }
            $plain($($arg),*)
        }
    };
}

avx2_or_plain! {
    /// [`kernels::iou_row`], with AVX2 when the CPU has it.
    pub(super) fn iou_row(
        det: &[f64; 4],
        t: &TrackBoxes,
        thr: f64,
        out: &mut [f64],
        col_count: &mut [u32],
    ) -> u32 = kernels::iou_row;
}

avx2_or_plain! {
    /// [`kernels::ocm_cost_row`], with AVX2 when the CPU has it.
    pub(super) fn ocm_cost_row(
        centre: [f64; 2],
        score: f64,
        inertia: f64,
        t: &TrackTerms,
        iou_row: &[f64],
        cost_row: &mut [f64],
    ) = kernels::ocm_cost_row;
}

avx2_or_plain! {
    /// [`lap::first_scan`], with AVX2 when the CPU has it.
    pub(super) fn first_scan(row: &[f64], ui: f64, v: &[f64], shortest: &mut [f64]) -> f64 =
        lap::first_scan;
}

#[cfg(test)]
mod tests {
    //! Each AVX2 build (the one the CPU runs) against the plain loop, bit for bit, on row
    //! lengths around the vector widths and values that include NaN, infinities and zeros.

    use super::*;

    /// A small deterministic generator.
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }

        /// Mostly ordinary values in `[lo, hi)`, now and then one of `special`.
        fn pick(&mut self, lo: f64, hi: f64, special: &[f64]) -> f64 {
            if !special.is_empty() && self.next() < 0.1 {
                special[(self.next() * special.len() as f64) as usize % special.len()]
            } else {
                lo + (hi - lo) * self.next()
            }
        }
    }

    fn boxes(rng: &mut Lcg, n: usize) -> Vec<[f64; 4]> {
        (0..n)
            .map(|_| {
                let (x, y) = (rng.pick(0.0, 100.0, &[]), rng.pick(0.0, 100.0, &[]));
                // Some empty and some inverted boxes.
                let w = rng.pick(-5.0, 40.0, &[0.0]);
                let h = rng.pick(-5.0, 40.0, &[0.0]);
                [x, y, x + w, y + h]
            })
            .collect()
    }

    fn same_bits(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    #[test]
    fn iou_row_is_the_plain_loop_bit_for_bit() {
        let mut rng = Lcg(1);
        for n in (0..=37).chain([64, 65, 200]) {
            for _ in 0..4 {
                let mut t = TrackBoxes::default();
                t.fill(&boxes(&mut rng, n));
                let det = boxes(&mut rng, 1)[0];
                let thr = rng.pick(0.0, 0.5, &[0.0, 0.3]);
                let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                let (mut ca, mut cb) = (vec![1u32; n], vec![1u32; n]);
                let na = iou_row(&det, &t, thr, &mut a, &mut ca);
                let nb = kernels::iou_row(&det, &t, thr, &mut b, &mut cb);
                assert!(same_bits(&a, &b), "{n} tracks");
                assert_eq!((na, ca), (nb, cb), "{n} tracks");
            }
        }
    }

    #[test]
    fn ocm_cost_row_is_the_plain_loop_bit_for_bit() {
        let mut rng = Lcg(2);
        for n in (0..=37).chain([64, 65, 200]) {
            for _ in 0..4 {
                let velocities: Vec<[f64; 2]> = (0..n)
                    .map(|_| {
                        let a = rng.pick(-4.0, 4.0, &[]);
                        let z = rng.next() < 0.1;
                        if z {
                            [0.0, 0.0]
                        } else {
                            [a.sin(), a.cos()]
                        }
                    })
                    .collect();
                let previous: Vec<[f64; 5]> = boxes(&mut rng, n)
                    .into_iter()
                    .map(|b| [b[0], b[1], b[2], b[3], rng.pick(-1.0, 1.0, &[-1.0])])
                    .collect();
                let mut t = TrackTerms::default();
                t.fill(&velocities, &previous);
                let iou: Vec<f64> = (0..n).map(|_| rng.pick(0.0, 1.0, &[0.0])).collect();
                let centre = [rng.pick(0.0, 120.0, &[]), rng.pick(0.0, 120.0, &[])];
                let (score, inertia) = (rng.pick(0.1, 1.0, &[]), 0.2);
                let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                ocm_cost_row(centre, score, inertia, &t, &iou, &mut a);
                kernels::ocm_cost_row(centre, score, inertia, &t, &iou, &mut b);
                assert!(same_bits(&a, &b), "{n} tracks");
            }
        }
    }

    #[test]
    fn first_scan_is_the_plain_loop_bit_for_bit() {
        let mut rng = Lcg(3);
        let special = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 0.0, -0.0];
        for n in (0..=37).chain([64, 65, 200]) {
            for _ in 0..4 {
                let row: Vec<f64> = (0..n).map(|_| rng.pick(-2.0, 2.0, &special)).collect();
                let v: Vec<f64> = (0..n).map(|_| rng.pick(-1.0, 1.0, &special)).collect();
                let ui = rng.pick(-1.0, 1.0, &[0.0]);
                let (mut a, mut b) = (vec![7.0; n], vec![7.0; n]);
                let ma = first_scan(&row, ui, &v, &mut a);
                let mb = lap::first_scan(&row, ui, &v, &mut b);
                assert_eq!(ma.to_bits(), mb.to_bits(), "{n} columns");
                assert!(same_bits(&a, &b), "{n} columns");
            }
        }
    }
}
