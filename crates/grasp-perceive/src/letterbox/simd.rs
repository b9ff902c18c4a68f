//! The letterbox's x86-64 code, and the only `unsafe` of the crate: the steps LLVM does
//! not vectorise well on its own, written with intrinsics, and the AVX2 build of the
//! resampler's loops. Everything it exports is safe to call.
//!
//! - The horizontal pass ([`Taps::hresample`]): a gather of pixel pairs and `pmaddwd`
//!   (SSE2, the x86-64 baseline), on the columns whose pixels [`Taps::new`] found 4 bytes
//!   inside a row.
//! - With AVX2 and SSSE3 (detected at run time, [`HasAvx2`]): the resampler's loops
//!   compiled a second time for them ([`image`]), and the exact half ([`half_rows`]) read
//!   straight from the interleaved rows (RGB split into channels by `pshufb`).
//!
//! Each is compared bit for bit with the scalar reference in the letterbox's tests. The
//! `unsafe` is the unaligned loads and stores, inside bounds checked just before them or
//! (the horizontal pass) inside the row as [`Taps::new`] checked its columns, and the calls
//! of the AVX2 code with a [`HasAvx2`] in hand (a safe `#[target_feature]` function may be
//! called without `unsafe` only from code compiled with the same features).
//!
//! Measured (callgrind, two fills of the letterbox bench, instructions): 1920x1080 15.1 M
//! with the SSE2 pass against 34.0 M with the plain one (both in the AVX2 build); 1280x720
//! 4.1 M with the half kernel against 6.1 M with the plain half; the AVX2 build against
//! the baseline build 4.1 M against 31.9 M at 1280x720 and 15.1 M against 26.0 M at
//! 1920x1080. A kernel for the rows without resize (640x480) gave 2.60 M against the AVX2
//! build's plain loop's 2.56 M and no faster wall time, and was removed.

#![allow(unsafe_code)]

use super::{Level, Resampler};
use std::arch::x86_64::*;

/// Proof that the CPU has AVX2 and SSSE3: made only by [`HasAvx2::detect`], after asking
/// the CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) struct HasAvx2(());

impl HasAvx2 {
    /// The proof, when the CPU has both (std caches the answer).
    pub(super) fn detect() -> Option<HasAvx2> {
        (std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("ssse3"))
        .then_some(HasAvx2(()))
    }
}

/// [`Resampler::image`] compiled for AVX2 and SSSE3: the same code, wider vectors.
#[inline]
pub(super) fn image(avx2: HasAvx2, r: &mut Resampler, rgb: &[u8], out: [&mut [f32]; 3]) {
    // SAFETY: a `HasAvx2` exists only where the CPU said it has AVX2 and SSSE3, the
    // features `image_avx2` is compiled for.
    unsafe { image_avx2(avx2, r, rgb, out) }
}

#[target_feature(enable = "avx2,ssse3")]
fn image_avx2(avx2: HasAvx2, r: &mut Resampler, rgb: &[u8], out: [&mut [f32]; 3]) {
    r.image(rgb, out, Level::Avx2(avx2));
}

/// `pshufb` masks: entry `3 * c + k` takes, into byte `i` of channel `c`'s 16,
/// source byte `3 * i + c` when it lies in the `k`-th 16 bytes of the 48 (and zero,
/// 0x80, otherwise); or-ing the three shuffles gives the channel.
const MASKS: [[u8; 16]; 9] = masks();

const fn masks() -> [[u8; 16]; 9] {
    let mut m = [[0x80u8; 16]; 9];
    let mut c = 0;
    while c < 3 {
        let mut i = 0;
        while i < 16 {
            let s = 3 * i + c;
            m[3 * c + s / 16][i] = (s % 16) as u8;
            i += 1;
        }
        c += 1;
    }
    m
}

/// The first columns of a row's horizontal taps, as the SSE2 pass reads them: a multiple
/// of 4 columns, each of whose two pixels has 4 bytes inside a row of `row` bytes (the
/// pass reads a pixel as a u32), checked when made.
#[derive(Debug, Clone)]
pub(super) struct Taps {
    /// Per column: the byte offsets of its two source pixels in a row.
    xofs: Vec<(u32, u32)>,
    /// Per column: their weights as i16 pairs in one i32 (`pmaddwd`'s operand).
    xw16: Vec<i32>,
    /// The length of a row, in bytes.
    row: usize,
}

impl Taps {
    /// The taps of the columns from the first whose pixels all have 4 bytes inside a row
    /// of `row` bytes, in a multiple of 4; `xofs` and `xw` are every column's offsets and
    /// weights (the rest go through the scalar pass).
    pub(super) fn new(xofs: &[(u32, u32)], xw: &[(i32, i32)], row: usize) -> Taps {
        assert_eq!(xofs.len(), xw.len(), "offsets and weights per column");
        let fits = |&(a, b): &(u32, u32)| a.max(b) as usize + 4 <= row;
        let n = xofs.iter().position(|o| !fits(o)).unwrap_or(xofs.len()) / 4 * 4;
        Taps {
            xofs: xofs[..n].to_vec(),
            xw16: xw[..n]
                .iter()
                .map(|&(a, b)| (b << 16) | (a & 0xffff))
                .collect(),
            row,
        }
    }

    /// How many columns the pass does.
    pub(super) fn len(&self) -> usize {
        self.xofs.len()
    }

    /// [`Resampler::hresample`] of the first [`len`](Self::len) columns, four at a time:
    /// four [`column()`]s transposed into four sums of each channel. `line` is one source
    /// row; `dst` the three channels' sums, [`len`](Self::len) each.
    pub(super) fn hresample(&self, line: &[u8], dst: [&mut [i32]; 3]) {
        let [dr, dg, db] = dst;
        let n = self.xofs.len();
        assert_eq!(line.len(), self.row, "a source row");
        assert!(dr.len() == n && dg.len() == n && db.len() == n);
        let p = line.as_ptr();
        let cols = self.xofs.chunks_exact(4).zip(self.xw16.chunks_exact(4));
        let out = dr
            .chunks_exact_mut(4)
            .zip(dg.chunks_exact_mut(4))
            .zip(db.chunks_exact_mut(4));
        for ((o, w), ((r, g), b)) in cols.zip(out) {
            // SAFETY: `new` kept only columns whose offsets have 4 bytes after them inside
            // a row of `row` bytes, which `line` is; SSE2 is part of x86-64.
            let (v0, v1, v2, v3) = unsafe {
                (
                    column(p, o[0], w[0]),
                    column(p, o[1], w[1]),
                    column(p, o[2], w[2]),
                    column(p, o[3], w[3]),
                )
            };
            // SAFETY: SSE2 is part of x86-64 (the compiler still asks for the block, the
            // function not being marked); each chunk is 4 i32, the 16 bytes stored
            // (unaligned).
            unsafe {
                let t0 = _mm_unpacklo_epi32(v0, v1); // r0 r1 g0 g1
                let t1 = _mm_unpacklo_epi32(v2, v3); // r2 r3 g2 g3
                let t2 = _mm_unpackhi_epi32(v0, v1); // b0 b1 . .
                let t3 = _mm_unpackhi_epi32(v2, v3); // b2 b3 . .
                _mm_storeu_si128(r.as_mut_ptr().cast(), _mm_unpacklo_epi64(t0, t1));
                _mm_storeu_si128(g.as_mut_ptr().cast(), _mm_unpackhi_epi64(t0, t1));
                _mm_storeu_si128(b.as_mut_ptr().cast(), _mm_unpacklo_epi64(t2, t3));
            }
        }
    }
}

/// One column's R, G and B sums (and a fourth of the bytes after its pixels,
/// unused): the two pixels' bytes interleaved and widened to i16, then `pmaddwd`
/// with the weights as i16 pairs (at most 2048), exact i32 sums as the scalar's.
///
/// # Safety
/// 4 bytes from `p + a` and from `p + b` are readable. (SSE2 is part of x86-64, so this
/// needs no `target_feature` and inlines.)
#[inline(always)]
unsafe fn column(p: *const u8, (a, b): (u32, u32), w: i32) -> __m128i {
    // SAFETY: the caller's 4 bytes at each offset, read unaligned.
    let (pa, pb) = unsafe {
        (
            p.add(a as usize).cast::<i32>().read_unaligned(),
            p.add(b as usize).cast::<i32>().read_unaligned(),
        )
    };
    let px = _mm_unpacklo_epi8(_mm_cvtsi32_si128(pa), _mm_cvtsi32_si128(pb));
    let px = _mm_unpacklo_epi8(px, _mm_setzero_si128());
    _mm_madd_epi16(px, _mm_set1_epi32(w))
}

/// One output row of the exact half into its three channels, from the two source rows
/// still interleaved ([`super::half_row`] of each channel, bit for bit).
#[inline(always)]
pub(super) fn half_rows(avx2: HasAvx2, top: &[u8], bottom: &[u8], out: [&mut [f32]; 3]) {
    let _ = avx2;
    // SAFETY: a `HasAvx2` exists only where the CPU said it has AVX2 and SSSE3, the
    // features `half_rows_avx2` is compiled for.
    unsafe { half_rows_avx2(top, bottom, out) }
}

/// Eight values (i32, 0..=255) as [`super::unit()`] makes them: the same
/// multiplications and addition, lane by lane, in the same order.
#[inline]
#[target_feature(enable = "avx2")]
fn unit8(v: __m256i) -> __m256 {
    let f = _mm256_cvtepi32_ps(v);
    _mm256_add_ps(
        _mm256_mul_ps(f, _mm256_set1_ps(super::K_HI)),
        _mm256_mul_ps(f, _mm256_set1_ps(super::K_LO)),
    )
}

/// [`half_rows`], 16 output pixels at a time: 32 source pixels of each row split into
/// channels by `pshufb` (one 16-pixel half per 128-bit lane), the pairs summed by
/// `pmaddubsw` with ones, the two rows added, `+ 2 >> 2`, then to floats. The last
/// pixels (fewer than 16) as [`super::half_row`].
#[target_feature(enable = "avx2,ssse3")]
fn half_rows_avx2(top: &[u8], bottom: &[u8], mut out: [&mut [f32]; 3]) {
    let nw = out[0].len();
    assert!(top.len() == 6 * nw && bottom.len() == 6 * nw);
    assert!(out[1].len() == nw && out[2].len() == nw);
    let mut m = [_mm256_setzero_si256(); 9];
    for (v, bytes) in m.iter_mut().zip(&MASKS) {
        // SAFETY: 16 bytes read from a 16-byte array, into both lanes.
        *v = _mm256_broadcastsi128_si256(unsafe { _mm_loadu_si128(bytes.as_ptr().cast()) });
    }
    let ones = _mm256_set1_epi8(1);
    let two = _mm256_set1_epi16(2);
    let body = nw / 16 * 16;
    for x in (0..body).step_by(16) {
        let (st, su) = (
            load96(&top[6 * x..6 * x + 96]),
            load96(&bottom[6 * x..6 * x + 96]),
        );
        for (c, o) in out.iter_mut().enumerate() {
            let mc = &m[3 * c..3 * c + 3];
            let pt = _mm256_maddubs_epi16(channel256(&st, mc), ones);
            let pu = _mm256_maddubs_epi16(channel256(&su, mc), ones);
            let v = _mm256_srli_epi16(_mm256_add_epi16(_mm256_add_epi16(pt, pu), two), 2);
            let lo = unit8(_mm256_cvtepi16_epi32(_mm256_castsi256_si128(v)));
            let hi = unit8(_mm256_cvtepi16_epi32(_mm256_extracti128_si256(v, 1)));
            let o = &mut o[x..x + 16];
            // SAFETY: `o` is 16 floats, the two unaligned 8-float stores.
            unsafe {
                _mm256_storeu_ps(o.as_mut_ptr(), lo);
                _mm256_storeu_ps(o.as_mut_ptr().add(8), hi);
            }
        }
    }
    for x in body..nw {
        for (c, o) in out.iter_mut().enumerate() {
            let (i, j) = (6 * x + c, 6 * x + 3 + c);
            let s = u16::from(top[i]) + u16::from(top[j]);
            let s = s + u16::from(bottom[i]) + u16::from(bottom[j]);
            o[x] = super::unit(i32::from((s + 2) >> 2));
        }
    }
}

/// 32 pixels' 96 bytes as three vectors whose low lanes hold the first 48 bytes
/// and high lanes the next 48, for [`channel256`].
#[inline]
#[target_feature(enable = "avx2")]
fn load96(p: &[u8]) -> [__m256i; 3] {
    assert_eq!(p.len(), 96);
    let q = p.as_ptr().cast::<__m128i>();
    // SAFETY: `p` is 96 bytes, six 16-byte blocks, read unaligned.
    unsafe {
        [
            _mm256_set_m128i(_mm_loadu_si128(q.add(3)), _mm_loadu_si128(q)),
            _mm256_set_m128i(_mm_loadu_si128(q.add(4)), _mm_loadu_si128(q.add(1))),
            _mm256_set_m128i(_mm_loadu_si128(q.add(5)), _mm_loadu_si128(q.add(2))),
        ]
    }
}

/// One channel of 32 pixels from [`load96`]'s vectors.
#[inline]
#[target_feature(enable = "avx2")]
fn channel256(s: &[__m256i; 3], m: &[__m256i]) -> __m256i {
    let a = _mm256_shuffle_epi8(s[0], m[0]);
    let b = _mm256_shuffle_epi8(s[1], m[1]);
    let c = _mm256_shuffle_epi8(s[2], m[2]);
    _mm256_or_si256(_mm256_or_si256(a, b), c)
}
