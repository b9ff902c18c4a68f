//! The x86-64 code of the frame graph, and the only `unsafe` of the crate: the threshold
//! pass over a distribution's scores, the builder's relation loop compiled for AVX, and the
//! prefetch of the scores ahead. Everything it exports is safe to call.
//!
//! The threshold pass: which positions of a distribution's contiguous scores reach the
//! relation threshold, as a bit set (bit `i % 64` of word `i / 64` for position `i`), the
//! one pass the per-layer argmax needs. A layer's winner reaches the threshold only if some
//! score of the layer does, and then it is one of those, so the argmax looks at the set bits
//! alone (usually one or two of 38). The comparison is `score >= thr`, false for a NaN on
//! either side, as the threshold test of the exact loop.
//!
//! With AVX (detected at run time; the builder's whole relation loop then runs compiled for
//! AVX, the pass inlined) four scores a compare and a `movmskpd`; else SSE2, part of x86-64,
//! two; elsewhere a plain loop. The SIMD variants are compared with the plain loop in the
//! tests, on every chunk length up to 70, and the builder with each variant against the exact
//! per-layer argmax (`multilayer::tests`). The `unsafe` is the unaligned loads, each inside
//! the chunk, the prefetch, and the call of the AVX build after the detection (a safe
//! `#[target_feature]` function may be called without `unsafe` only from code compiled with
//! the same features).
//!
//! Measured (callgrind, `MultiLayerBuilder::build` inclusive, phase1 bench frames): at 20
//! objects 14.8 M instructions a hundred frames with AVX, 19.5 M with SSE2, 21.7 M with the
//! plain loop; at 200 objects 121 M, 171 M and 194 M for ten frames.

#![allow(unsafe_code)]

use super::{FrameGraph, MultiLayerBuilder};
use grasp_core::{Frame, Vocab};

/// Which variant [`ge_word`] runs, chosen once by [`Kernel::detect`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kernel {
    /// The plain loop, on every target (on x86-64 only the tests run it).
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    Scalar,
    /// SSE2, the x86-64 baseline.
    #[cfg(target_arch = "x86_64")]
    Sse2,
    /// AVX, when the CPU has it.
    #[cfg(target_arch = "x86_64")]
    Avx(HasAvx),
}

/// Proof that the CPU has AVX: made only by [`Kernel::detect`], after asking the CPU.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct HasAvx(());

impl Kernel {
    /// The fastest variant this CPU runs.
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx") {
                Kernel::Avx(HasAvx(()))
            } else {
                Kernel::Sse2
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Kernel::Scalar
        }
    }

    /// [`MultiLayerBuilder::relations`] with this variant's threshold pass; with AVX, the
    /// loop compiled for AVX with the pass inlined.
    #[inline]
    pub(super) fn relations(
        self,
        b: &mut MultiLayerBuilder,
        frame: &Frame,
        vocab: &Vocab,
        out: &mut FrameGraph,
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx(_) => {
                // SAFETY: a `HasAvx` exists only where the CPU said it has AVX, the one
                // feature `relations_avx` is compiled for.
                unsafe { relations_avx(b, frame, vocab, out) }
            }
            k => b.relations(frame, vocab, out, |c, thr| ge_word(k, c, thr)),
        }
    }
}

/// [`MultiLayerBuilder::relations`] compiled for AVX, the threshold pass inlined.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn relations_avx(b: &mut MultiLayerBuilder, frame: &Frame, vocab: &Vocab, out: &mut FrameGraph) {
    b.relations(frame, vocab, out, |c, thr| {
        assert!(c.len() <= 64, "a word holds 64 scores");
        x86::word_avx(c, thr)
    })
}

/// The bits of the positions of `chunk` (at most 64 scores) whose score is `>= thr`:
/// one word of the bit set.
#[inline(always)]
pub(super) fn ge_word(kernel: Kernel, chunk: &[f64], thr: f64) -> u64 {
    assert!(chunk.len() <= 64, "a word holds 64 scores");
    match kernel {
        Kernel::Scalar => word_scalar(chunk, thr),
        #[cfg(target_arch = "x86_64")]
        Kernel::Sse2 => x86::word_sse2(chunk, thr),
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx(_) => {
            // SAFETY: a `HasAvx` exists only where the CPU said it has AVX.
            unsafe { x86::word_avx(chunk, thr) }
        }
    }
}

/// The word of up to 64 scores, one compare at a time.
fn word_scalar(c: &[f64], thr: f64) -> u64 {
    let mut w = 0u64;
    for (i, &s) in c.iter().enumerate() {
        w |= u64::from(s >= thr) << i;
    }
    w
}

/// How many relations ahead the builder asks for a distribution's scores.
pub(super) const PREFETCH_AHEAD: usize = 12;

/// Asks the CPU to start loading the cache lines of `scores` (up to eight, 64
/// scores), [`PREFETCH_AHEAD`] relations ahead of the builder. A frame's
/// distributions are separate allocations, which the hardware prefetcher does not
/// follow from one to the next; at 200 objects (12 MB of scores per frame) the builder
/// otherwise waits on memory. Measured at 200 objects, frame by frame in one process
/// with the variants taking turns: no prefetch 3.6 ms, the first three lines six ahead
/// 3.0 ms, every line twelve ahead 2.7 ms (`NTA` hints were slower, 3.4 ms). Small
/// frames stay in the caches and skip it.
#[inline(always)]
pub(super) fn prefetch(scores: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    for line in scores.chunks(8).take(8) {
        // SAFETY: SSE is part of x86-64; a prefetch never faults, and the address is
        // inside a live slice.
        unsafe {
            std::arch::x86_64::_mm_prefetch(line.as_ptr().cast(), std::arch::x86_64::_MM_HINT_T0)
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = scores;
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
    /// # Safety
    /// `p` to `p + 4` are readable f64s (read unaligned).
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
    #[target_feature(enable = "avx")]
    #[inline]
    pub(super) fn word_avx(c: &[f64], thr: f64) -> u64 {
        let t = _mm256_set1_pd(thr);
        let n = c.len();
        debug_assert!(n <= 64);
        let p = c.as_ptr();
        if n < 4 {
            // SAFETY: the mask loads only the first `n` lanes, inside `c`; the others
            // read as 0 and their bits are cleared. The mask is read from a 32-byte array.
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
