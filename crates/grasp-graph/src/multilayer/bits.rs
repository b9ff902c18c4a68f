//! The one pass over a distribution's contiguous scores that the per-layer argmax
//! needs: which positions reach the relation threshold, as a bit set (bit `i % 64` of
//! word `i / 64` for position `i`).
//!
//! A layer's winner reaches the threshold only if some score of the layer does, and
//! then it is one of those, so the argmax looks at the set bits alone (usually one or
//! two of 38). The comparison is `score >= thr`, false for a NaN on either side, as
//! the threshold test of the exact loop.
//!
//! With AVX (detected at run time) four scores a compare and a `movmskpd`; else SSE2,
//! part of x86-64, two; elsewhere a plain loop. The SIMD variants are compared with
//! the plain loop in the tests. The only unsafe is the unaligned loads, of chunks
//! `chunks_exact` hands out, and the call of the AVX variant after the detection.

/// Which variant [`ge_bits`] runs, chosen once by [`Kernel::detect`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kernel {
    /// The plain loop, on every target (on x86-64 only the tests run it).
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    Scalar,
    /// SSE2, the x86-64 baseline.
    #[cfg(target_arch = "x86_64")]
    Sse2,
    /// AVX, when the CPU has it.
    #[cfg(target_arch = "x86_64")]
    Avx,
}

impl Kernel {
    /// The fastest variant this CPU runs.
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx") {
                Kernel::Avx
            } else {
                Kernel::Sse2
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Kernel::Scalar
        }
    }
}

/// Sets in `out` the bits of the positions of `scores` whose score is `>= thr`, and
/// clears every other bit. `out.len()` must be `scores.len().div_ceil(64)`.
pub(crate) fn ge_bits(kernel: Kernel, scores: &[f64], thr: f64, out: &mut [u64]) {
    assert_eq!(
        out.len(),
        scores.len().div_ceil(64),
        "one word per 64 scores"
    );
    match kernel {
        Kernel::Scalar => {
            for (w, c) in out.iter_mut().zip(scores.chunks(64)) {
                *w = word_scalar(c, thr);
            }
        }
        #[cfg(target_arch = "x86_64")]
        Kernel::Sse2 => {
            for (w, c) in out.iter_mut().zip(scores.chunks(64)) {
                *w = x86::word_sse2(c, thr);
            }
        }
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx => {
            // SAFETY: `Kernel::Avx` comes only from `detect`, after the CPU said it
            // has AVX.
            unsafe { x86::bits_avx(scores, thr, out) }
        }
    }
}

/// [`ge_bits`] with AVX, for a caller compiled with AVX to inline.
///
/// Safety: the CPU has AVX.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn ge_bits_avx(scores: &[f64], thr: f64, out: &mut [u64]) {
    debug_assert_eq!(
        out.len(),
        scores.len().div_ceil(64),
        "one word per 64 scores"
    );
    // SAFETY: the caller's AVX.
    unsafe { x86::bits_avx(scores, thr, out) }
}

/// The word of up to 64 scores, one compare at a time.
fn word_scalar(c: &[f64], thr: f64) -> u64 {
    let mut w = 0u64;
    for (i, &s) in c.iter().enumerate() {
        w |= u64::from(s >= thr) << i;
    }
    w
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// The word of up to 64 scores, two a compare (SSE2 is part of x86-64).
    #[inline]
    pub(super) fn word_sse2(c: &[f64], thr: f64) -> u64 {
        let mut w = 0u64;
        let pairs = c.chunks_exact(2);
        let rest = pairs.remainder();
        // SAFETY: SSE2 is part of x86-64 (the compiler still asks for the block, the
        // function not being marked); `p` is two f64s, read unaligned.
        unsafe {
            let t = _mm_set1_pd(thr);
            for (j, p) in pairs.enumerate() {
                // `cmpge` is ordered: false when either side is NaN.
                let m = _mm_movemask_pd(_mm_cmpge_pd(_mm_loadu_pd(p.as_ptr()), t)) as u64;
                w |= m << (2 * j);
            }
        }
        if let [s] = rest {
            w |= u64::from(*s >= thr) << (c.len() - 1);
        }
        w
    }

    /// The bits of the four scores from `p` that are `>= t` (ordered, quiet: false
    /// when either side is NaN, as `>=`).
    ///
    /// Safety: the CPU has AVX; `p` to `p + 4` are readable f64s (read unaligned).
    #[inline]
    #[target_feature(enable = "avx")]
    unsafe fn quad(p: *const f64, t: __m256d) -> u64 {
        // SAFETY: the caller's four f64s.
        let v = unsafe { _mm256_loadu_pd(p) };
        _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(v, t)) as u64
    }

    /// `maskload` masks: entry `r` loads the first `r` of four lanes.
    const TAIL: [[i64; 4]; 4] = [[0, 0, 0, 0], [-1, 0, 0, 0], [-1, -1, 0, 0], [-1, -1, -1, 0]];

    /// All words, four scores a compare, sixteen a step, the last one to three with
    /// a masked load.
    ///
    /// Safety: the CPU has AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(super) unsafe fn bits_avx(scores: &[f64], thr: f64, out: &mut [u64]) {
        let t = _mm256_set1_pd(thr);
        let n = scores.len();
        let base = scores.as_ptr();
        // At most one word per 64 scores, whatever `out`'s length: `start < n`.
        let words = out.len().min(n.div_ceil(64));
        for (w, out) in out[..words].iter_mut().enumerate() {
            let start = 64 * w;
            let len = (n - start).min(64);
            // SAFETY: `start < n`.
            let p = unsafe { base.add(start) };
            let mut bits = 0u64;
            let mut k = 0;
            while k + 16 <= len {
                // SAFETY: `start + k + 16 <= n`.
                let m = unsafe {
                    quad(p.add(k), t)
                        | quad(p.add(k + 4), t) << 4
                        | quad(p.add(k + 8), t) << 8
                        | quad(p.add(k + 12), t) << 12
                };
                bits |= m << k;
                k += 16;
            }
            while k + 4 <= len {
                // SAFETY: `start + k + 4 <= n`.
                bits |= unsafe { quad(p.add(k), t) } << k;
                k += 4;
            }
            let rest = len - k;
            if rest > 0 {
                // SAFETY: the mask loads only the `rest` lanes from `p + k`, inside
                // `scores`; the others read as 0 and their bits are cleared.
                let v = unsafe {
                    let mask = _mm256_loadu_si256(TAIL[rest].as_ptr().cast());
                    _mm256_maskload_pd(p.add(k), mask)
                };
                let m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(v, t)) as u64;
                bits |= (m & ((1 << rest) - 1)) << k;
            }
            *out = bits;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scores with NaN, infinities, signed zeros and ties around the thresholds.
    fn scores(n: usize, seed: u64) -> Vec<f64> {
        let pool = [
            f64::NAN,
            f64::NEG_INFINITY,
            f64::INFINITY,
            -0.0,
            0.0,
            0.1,
            0.1 - 1e-17,
            0.5,
            0.25,
            -1.0,
        ];
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                pool[(x >> 33) as usize % pool.len()]
            })
            .collect()
    }

    #[test]
    fn simd_bits_match_the_plain_loop() {
        let mut kernels = vec![Kernel::Scalar, Kernel::detect()];
        #[cfg(target_arch = "x86_64")]
        kernels.push(Kernel::Sse2);
        for n in [0, 1, 2, 3, 4, 5, 7, 38, 63, 64, 65, 129, 200] {
            for seed in 0..20 {
                let s = scores(n, seed);
                for thr in [0.1, 0.0, -0.0, f64::NEG_INFINITY, f64::NAN, 0.5, 2.0] {
                    let mut want = vec![0u64; n.div_ceil(64)];
                    for (i, &x) in s.iter().enumerate() {
                        if x >= thr {
                            want[i / 64] |= 1 << (i % 64);
                        }
                    }
                    for &k in &kernels {
                        let mut got = vec![u64::MAX; n.div_ceil(64)];
                        ge_bits(k, &s, thr, &mut got);
                        assert_eq!(got, want, "{k:?}, {n} scores, thr {thr}");
                    }
                }
            }
        }
    }
}
