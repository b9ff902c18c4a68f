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
//! the plain loop in the tests, on every chunk length up to 70. The only unsafe is the
//! unaligned loads, each inside the chunk, and the call of the AVX variant after the
//! detection.

/// Which variant [`ge_word`] runs, chosen once by [`Kernel::detect`].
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

/// The bits of the positions of `chunk` (at most 64 scores) whose score is `>= thr`:
/// one word of the bit set.
#[inline(always)]
pub(crate) fn ge_word(kernel: Kernel, chunk: &[f64], thr: f64) -> u64 {
    assert!(chunk.len() <= 64, "a word holds 64 scores");
    match kernel {
        Kernel::Scalar => word_scalar(chunk, thr),
        #[cfg(target_arch = "x86_64")]
        Kernel::Sse2 => x86::word_sse2(chunk, thr),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx => {
            // SAFETY: `Kernel::Avx` comes only from `detect`, after the CPU said it
            // has AVX.
            unsafe { x86::word_avx(chunk, thr) }
        }
    }
}

/// [`ge_word`] with AVX, for a caller compiled with AVX to inline.
///
/// Safety: the CPU has AVX.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn ge_word_avx(chunk: &[f64], thr: f64) -> u64 {
    assert!(chunk.len() <= 64, "a word holds 64 scores");
    // SAFETY: the caller's AVX.
    unsafe { x86::word_avx(chunk, thr) }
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

    /// The word of up to 64 scores, four a compare, eight a step. The last one to
    /// three scores come with the quad that ends at the end of the chunk, which
    /// overlaps the one before: the positions both cover get the same bit twice.
    /// Chunks under four scores take a masked load.
    ///
    /// Safety: the CPU has AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(super) unsafe fn word_avx(c: &[f64], thr: f64) -> u64 {
        let t = _mm256_set1_pd(thr);
        let n = c.len();
        debug_assert!(n <= 64);
        let p = c.as_ptr();
        if n < 4 {
            // SAFETY: the mask loads only the first `n` lanes, inside `c`; the others
            // read as 0 and their bits are cleared.
            let v = unsafe {
                let mask = _mm256_loadu_si256(TAIL[n].as_ptr().cast());
                _mm256_maskload_pd(p, mask)
            };
            let m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(v, t)) as u64;
            return m & ((1 << n) - 1);
        }
        let mut bits = 0u64;
        let mut k = 0;
        while k + 8 <= n {
            // SAFETY: `k + 8 <= n`.
            bits |= unsafe { quad(p.add(k), t) | quad(p.add(k + 4), t) << 4 } << k;
            k += 8;
        }
        if k + 4 <= n {
            // SAFETY: `k + 4 <= n`.
            bits |= unsafe { quad(p.add(k), t) } << k;
            k += 4;
        }
        if k < n {
            // SAFETY: `4 <= n`, so `n - 4` to `n` lie inside `c`.
            bits |= unsafe { quad(p.add(n - 4), t) } << (n - 4);
        }
        bits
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

    /// The bit set of `scores` as the builder makes it: [`ge_word`] on each 64.
    fn ge_bits(kernel: Kernel, scores: &[f64], thr: f64, out: &mut [u64]) {
        for (w, c) in out.iter_mut().zip(scores.chunks(64)) {
            *w = ge_word(kernel, c, thr);
        }
    }

    #[test]
    fn simd_bits_match_the_plain_loop() {
        let mut kernels = vec![Kernel::Scalar, Kernel::detect()];
        #[cfg(target_arch = "x86_64")]
        kernels.push(Kernel::Sse2);
        for n in (0..=70).chain([129, 200]) {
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
