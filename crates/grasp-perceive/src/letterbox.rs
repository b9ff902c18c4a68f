//! The letterbox of REACT and Ultralytics exports: the image is scaled to fit a square
//! of `size` pixels keeping its aspect ratio (bilinear: the bytes of OpenCV's `INTER_LINEAR`),
//! centred, and the border filled with grey 114; pixels become RGB floats in [0, 1],
//! channels first. [`Letterbox::to_original`] maps a box of the model's frame back to
//! the original image's pixels.

use grasp_core::letterbox::Unletterbox;
use grasp_core::BBox;

/// Grey of the border, as REACT's and Ultralytics' letterbox.
pub const PAD_VALUE: u8 = 114;

/// The geometry of one letterbox: original size, scale and offsets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// Side of the square model input.
    pub size: u32,
    /// Original image width and height.
    pub src_w: u32,
    /// Original image height.
    pub src_h: u32,
    /// Scale from original to letterboxed pixels.
    pub scale: f64,
    /// Width and height of the scaled image inside the square.
    pub new_w: u32,
    /// Height of the scaled image inside the square.
    pub new_h: u32,
    /// Left border, in letterboxed pixels.
    pub pad_x: u32,
    /// Top border, in letterboxed pixels.
    pub pad_y: u32,
}

impl Letterbox {
    /// The letterbox of a `w` x `h` image into a `size` square: scale
    /// `min(size/w, size/h)`, scaled size rounded, borders split with the odd pixel at
    /// the right and bottom: grasp-core's [`Unletterbox`], the geometry its inverse
    /// uses.
    pub fn new(w: u32, h: u32, size: u32) -> Self {
        let u = Unletterbox::new(f64::from(w), f64::from(h), f64::from(size));
        Self {
            size,
            src_w: w,
            src_h: h,
            scale: u.gain,
            new_w: u.scaled_w as u32,
            new_h: u.scaled_h as u32,
            pad_x: u.pad_x as u32,
            pad_y: u.pad_y as u32,
        }
    }

    /// The inverse: grasp-core's one definition of it, which the reader of REACT ONNX
    /// dumps uses too.
    fn inverse(&self) -> Unletterbox {
        Unletterbox::new(
            f64::from(self.src_w),
            f64::from(self.src_h),
            f64::from(self.size),
        )
    }

    /// A box of the letterboxed frame in the original image's pixels, clipped to the
    /// image.
    pub fn to_original(&self, b: [f32; 4]) -> BBox {
        BBox::from(self.inverse().to_original(b.map(f64::from)))
    }

    /// A box of the original image in the letterboxed frame (the inverse of
    /// [`to_original`](Self::to_original) inside the image).
    pub fn to_letterboxed(&self, b: &BBox) -> [f32; 4] {
        self.inverse()
            .to_letterboxed(b.to_array())
            .map(|v| v as f32)
    }

    /// Fills `out` (3 x size x size floats, channels first) from `rgb` (the original
    /// image, `src_w * src_h * 3` bytes, rows top to bottom). Builds the resampling
    /// tables each call: a stream of frames of one size keeps a [`Resampler`] instead.
    /// Panics if the lengths do not match the geometry (the caller builds both from
    /// one image).
    pub fn fill(&self, rgb: &[u8], out: &mut [f32]) {
        Resampler::new(*self).fill(rgb, out);
    }
}

/// Fixed-point weights: OpenCV's `INTER_RESIZE_COEF_BITS`.
const COEF_BITS: u32 = 11;
const COEF_ONE: f32 = (1 << COEF_BITS) as f32;

/// `1 / 255` in two parts, for [`unit()`]: the f32 nearest `1 / 255` with its last 8 bits
/// of mantissa cleared (16 significant bits, so that a byte times it is exact in f32),
/// and the f32 nearest the rest. `v * K_HI + v * K_LO` is then `v / 255` within
/// 2^-40 of it before the one rounding of the sum, and `v / 255` of a byte is never
/// that close to a midpoint between two f32 (its bits repeat the byte's): the sum rounds
/// to the f32 division's result, for every byte (the test
/// `unit_is_the_division_by_255_for_every_byte` checks all 256). A division per value
/// would be the slowest step of the letterbox and a table lookup does not vectorise.
const K_HI: f32 = 0.003_921_509;
const K_LO: f32 = 5.983_839e-8;

/// A byte value (0..=255) as the model reads it: `v as f32 / 255.0`, bit for bit.
#[inline(always)]
fn unit(v: i32) -> f32 {
    let f = v as f32;
    f * K_HI + f * K_LO
}

/// The letterbox of one geometry with its tables, reused frame after frame.
///
/// The resize is `cv2.resize(img, (new_w, new_h), interpolation=cv2.INTER_LINEAR)`
/// on the 8-bit image, which REACT's and Ultralytics' letterbox call, computed the
/// way OpenCV computes it on x86: source positions `(d + 0.5) * scale - 0.5` in
/// f32, 11-bit fixed-point weights (columns clamp the position at the borders, rows
/// keep their weights and clamp the rows they read), a horizontal pass into 32-bit
/// sums and OpenCV's vectorised vertical pass rounding to 8 bits. The model gets the
/// bytes the reference feeds it, then `/ 255`, channels first. No allocation per frame.
///
/// The passes work on one channel at a time (rows are split into R, G and B first, or
/// the horizontal pass writes them split) so that every loop after the split is a
/// straight run over a channel's values, which LLVM vectorises; on x86-64 the
/// horizontal pass uses SSE2's `pmaddwd` (the baseline), and with AVX2 (detected at
/// run time) the loops are compiled a second time for AVX2 and the two common cases,
/// no resize (640x480) and the exact half (1280x720), read the interleaved rows with
/// their own kernels.
#[derive(Debug, Clone)]
pub struct Resampler {
    lb: Letterbox,
    /// Per output column: the byte offsets of its two source pixels in a row.
    xofs: Vec<(u32, u32)>,
    /// Per output column: their weights (sum 2048).
    xw: Vec<(i32, i32)>,
    /// The weights as i16 pairs in one i32 (`pmaddwd`'s operand).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    xw16: Vec<i32>,
    /// How many columns the SSE2 pass does: a multiple of 4, all of whose pixels have
    /// 4 bytes inside a row (it reads a pixel as a u32).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    quads: usize,
    /// Per output row: its two source rows and their weights.
    ytab: Vec<(u32, u32, i32, i32)>,
    /// Horizontally resampled rows, channels first (3 x new_w sums scaled by 2048), and
    /// which source row each holds.
    rows: [Vec<i32>; 2],
    held: [u32; 2],
    /// Source rows split into channels: one row (3 x src_w) without resize, two for the
    /// exact half (without AVX2).
    split: Vec<u8>,
    /// The instructions the loops use on this CPU.
    level: Level,
}

/// Which build of the loops runs: the widest this CPU has (the tests run every one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Level {
    /// Plain Rust, any target (on x86-64 only the tests pick it).
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    Scalar,
    /// x86-64's baseline: the horizontal pass with SSE2.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Sse2,
    /// AVX2 and SSSE3, detected at run time.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2,
}

impl Level {
    /// The widest on this CPU.
    fn detect() -> Level {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("ssse3")
            {
                Level::Avx2
            } else {
                Level::Sse2
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Level::Scalar
        }
    }
}

impl Resampler {
    /// The tables of `lb`.
    pub fn new(lb: Letterbox) -> Resampler {
        let (sw, sh) = (lb.src_w as usize, lb.src_h as usize);
        let (nw, nh) = (lb.new_w as usize, lb.new_h as usize);
        let pos = |d: usize, dst: usize, src: usize| -> (i64, f32) {
            let scale = 1.0 / (dst as f64 / src as f64);
            let f = ((d as f64 + 0.5) * scale - 0.5) as f32;
            let s = f.floor();
            (s as i64, f - s)
        };
        let w = |f: f32| -> (i32, i32) {
            (
                ((1.0 - f) * COEF_ONE).round_ties_even() as i32,
                (f * COEF_ONE).round_ties_even() as i32,
            )
        };
        let mut xofs = Vec::with_capacity(nw);
        let mut xw = Vec::with_capacity(nw);
        for d in 0..nw {
            let (mut s, mut f) = pos(d, nw, sw);
            if s < 0 {
                (s, f) = (0, 0.0);
            }
            if s >= sw as i64 - 1 {
                (s, f) = (sw as i64 - 1, 0.0);
            }
            let s = s as usize;
            xofs.push(((s * 3) as u32, ((s + 1).min(sw - 1) * 3) as u32));
            xw.push(w(f));
        }
        let ytab = (0..nh)
            .map(|d| {
                let (s, f) = pos(d, nh, sh);
                let row = |r: i64| r.clamp(0, sh as i64 - 1) as u32;
                let (b0, b1) = w(f);
                (row(s), row(s + 1), b0, b1)
            })
            .collect();
        let xw16 = xw.iter().map(|&(a, b)| (b << 16) | (a & 0xffff)).collect();
        let row = 3 * sw;
        let quads = xofs
            .iter()
            .position(|&(a, b): &(u32, u32)| a.max(b) as usize + 4 > row)
            .unwrap_or(nw)
            / 4
            * 4;
        let split = if nw == sw && nh == sh {
            3 * sw
        } else if sw == 2 * nw && sh == 2 * nh {
            6 * sw
        } else {
            0
        };
        Resampler {
            lb,
            xofs,
            xw,
            xw16,
            quads,
            ytab,
            rows: [vec![0; nw * 3], vec![0; nw * 3]],
            held: [u32::MAX; 2],
            split: vec![0; split],
            level: Level::detect(),
        }
    }

    /// The geometry.
    pub fn letterbox(&self) -> &Letterbox {
        &self.lb
    }

    /// Fills `out` (3 x size x size floats, channels first) from `rgb`, as
    /// [`Letterbox::fill`].
    pub fn fill(&mut self, rgb: &[u8], out: &mut [f32]) {
        let lb = self.lb;
        let (sw, sh) = (lb.src_w as usize, lb.src_h as usize);
        let size = lb.size as usize;
        assert_eq!(rgb.len(), sw * sh * 3, "image bytes for its size");
        assert_eq!(out.len(), 3 * size * size, "model input of 3 x size x size");
        let plane = size * size;
        let pad = unit(i32::from(PAD_VALUE));
        let (nw, nh) = (lb.new_w as usize, lb.new_h as usize);
        let (px, py) = (lb.pad_x as usize, lb.pad_y as usize);
        for c in 0..3 {
            let p = &mut out[c * plane..(c + 1) * plane];
            p[..py * size].fill(pad);
            p[(py + nh) * size..].fill(pad);
            for row in py..py + nh {
                p[row * size..row * size + px].fill(pad);
                p[row * size + px + nw..(row + 1) * size].fill(pad);
            }
        }
        let (r, rest) = out.split_at_mut(plane);
        let (g, b) = rest.split_at_mut(plane);
        // The rows held are the last frame's: a geometry whose first output row reads
        // the rows its last read (one output row, a one-row image) would reuse them.
        self.held = [u32::MAX; 2];
        #[cfg(target_arch = "x86_64")]
        if self.level == Level::Avx2 {
            // SAFETY: `Level::Avx2` is set only where `Level::detect` found AVX2 and
            // SSSE3 on this CPU, the features `image_avx2` is compiled for.
            unsafe { self.image_avx2(rgb, [r, g, b]) };
            return;
        }
        self.image(rgb, [r, g, b], self.level);
    }

    /// One source row (`src_w * 3` bytes) through the horizontal taps into `rows[k]`,
    /// channels first (R of every column, then G, then B): per output column and
    /// channel, the sum of two pixels with weights summing to 2048 (exact in i32, so
    /// any order of the arithmetic gives OpenCV's sums).
    #[inline(always)]
    fn hresample(&mut self, line: &[u8], k: usize, level: Level) {
        let n = self.xofs.len();
        let (dr, rest) = self.rows[k].split_at_mut(n);
        let (dg, db) = rest.split_at_mut(n);
        #[cfg(target_arch = "x86_64")]
        let done = if level >= Level::Sse2 {
            assert_eq!(line.len(), 3 * self.lb.src_w as usize);
            let q = self.quads;
            let dst = [&mut dr[..q], &mut dg[..q], &mut db[..q]];
            // SAFETY: SSE2 is part of x86-64; `new` counted `quads` so that the pixels
            // of those columns have 4 bytes inside a row of `src_w * 3` bytes, as
            // `line` is.
            unsafe { simd::hresample_sse2(line, &self.xofs[..q], &self.xw16[..q], dst) };
            q
        } else {
            0
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = {
            let _ = level;
            0
        };
        hresample_scalar(
            line,
            &self.xofs[done..],
            &self.xw[done..],
            [&mut dr[done..], &mut dg[done..], &mut db[done..]],
        );
    }

    /// [`image`](Self::image) compiled for AVX2: the same code, wider vectors.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,ssse3")]
    unsafe fn image_avx2(&mut self, rgb: &[u8], out: [&mut [f32]; 3]) {
        self.image(rgb, out, Level::Avx2);
    }

    /// The resized image into the three planes (the border is already filled).
    /// `level`: the instructions this CPU has (and this build is compiled for).
    #[inline(always)]
    fn image(&mut self, rgb: &[u8], out: [&mut [f32]; 3], level: Level) {
        let lb = self.lb;
        let (sw, sh) = (lb.src_w as usize, lb.src_h as usize);
        let size = lb.size as usize;
        let (nw, nh) = (lb.new_w as usize, lb.new_h as usize);
        let (px, py) = (lb.pad_x as usize, lb.pad_y as usize);
        let line = |y: usize| &rgb[y * sw * 3..(y + 1) * sw * 3];
        let [r, g, b] = out;
        let mut planes = [r, g, b];
        if nw == sw && nh == sh {
            // No resize (the reference skips it too): bytes to floats.
            #[cfg(target_arch = "x86_64")]
            if level == Level::Avx2 {
                for y in 0..nh {
                    let base = (py + y) * size + px;
                    let [r, g, b] = &mut planes;
                    let out = [
                        &mut r[base..base + nw],
                        &mut g[base..base + nw],
                        &mut b[base..base + nw],
                    ];
                    // SAFETY: `Level::Avx2` only where AVX2 and SSSE3 were detected.
                    unsafe { simd::unit_rows_avx2(line(y), out) };
                }
                return;
            }
            let (sr, rest) = self.split.split_at_mut(sw);
            let (sg, sb) = rest.split_at_mut(sw);
            for y in 0..nh {
                deinterleave(line(y), sr, sg, sb);
                let base = (py + y) * size + px;
                for (p, s) in planes.iter_mut().zip([&*sr, &*sg, &*sb]) {
                    unit_row(s, &mut p[base..base + nw]);
                }
            }
            return;
        }
        if sw == 2 * nw && sh == 2 * nh {
            // Exactly half (1280x720 into 640): OpenCV switches to INTER_AREA, the mean
            // of each 2x2 block rounded, which is also what the weights (1024, 1024) of
            // the general path give; this is the same arithmetic without the tables.
            #[cfg(target_arch = "x86_64")]
            if level == Level::Avx2 {
                for y in 0..nh {
                    let base = (py + y) * size + px;
                    let [r, g, b] = &mut planes;
                    let out = [
                        &mut r[base..base + nw],
                        &mut g[base..base + nw],
                        &mut b[base..base + nw],
                    ];
                    // SAFETY: `Level::Avx2` only where AVX2 and SSSE3 were detected.
                    unsafe { simd::half_rows_avx2(line(2 * y), line(2 * y + 1), out) };
                }
                return;
            }
            let (top, bottom) = self.split.split_at_mut(3 * sw);
            let (t0, rest) = top.split_at_mut(sw);
            let (t1, t2) = rest.split_at_mut(sw);
            let (u0, rest) = bottom.split_at_mut(sw);
            let (u1, u2) = rest.split_at_mut(sw);
            for y in 0..nh {
                deinterleave(line(2 * y), t0, t1, t2);
                deinterleave(line(2 * y + 1), u0, u1, u2);
                let base = (py + y) * size + px;
                for (p, (t, u)) in planes
                    .iter_mut()
                    .zip([(&*t0, &*u0), (&*t1, &*u1), (&*t2, &*u2)])
                {
                    half_row(t, u, &mut p[base..base + nw]);
                }
            }
            return;
        }
        for y in 0..nh {
            let (y0, y1, b0, b1) = self.ytab[y];
            // Keep horizontally resampled rows between consecutive output rows.
            if self.held[0] != y0 {
                if self.held[1] == y0 {
                    self.rows.swap(0, 1);
                    self.held.swap(0, 1);
                } else {
                    self.hresample(line(y0 as usize), 0, level);
                    self.held[0] = y0;
                }
            }
            if self.held[1] != y1 {
                self.hresample(line(y1 as usize), 1, level);
                self.held[1] = y1;
            }
            let base = (py + y) * size + px;
            let (s0, s1) = (&self.rows[0], &self.rows[1]);
            for (c, p) in planes.iter_mut().enumerate() {
                let ch = c * nw..(c + 1) * nw;
                vresample(&s0[ch.clone()], &s1[ch], b0, b1, &mut p[base..base + nw]);
            }
        }
    }
}

/// One channel's bytes to model input.
#[inline(always)]
fn unit_row(src: &[u8], dst: &mut [f32]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = unit(i32::from(s));
    }
}

/// One channel of an output row of the exact half from its two source rows: each 2x2
/// block's sum, `+ 2 >> 2` (OpenCV's INTER_AREA for a factor of 2).
#[inline(always)]
fn half_row(top: &[u8], bottom: &[u8], dst: &mut [f32]) {
    for ((d, t), u) in dst
        .iter_mut()
        .zip(top.chunks_exact(2))
        .zip(bottom.chunks_exact(2))
    {
        let s = u16::from(t[0]) + u16::from(t[1]) + u16::from(u[0]) + u16::from(u[1]);
        *d = unit(i32::from((s + 2) >> 2));
    }
}

/// One channel of an output row from two horizontally resampled rows: OpenCV's
/// vertical pass for 8-bit output on x86 (`VResizeLinearVec_32s8u`): sums down by 4
/// bits, the top 16 bits of each product with its 11-bit weight, then `+ 2 >> 2`. The
/// products fit 32 bits (sums < 2^20 >> 4 times weights <= 2^11), so i32 arithmetic
/// gives OpenCV's i16 `mulhi` bit for bit.
#[inline(always)]
fn vresample(s0: &[i32], s1: &[i32], b0: i32, b1: i32, dst: &mut [f32]) {
    for ((d, &a), &c) in dst.iter_mut().zip(s0).zip(s1) {
        let t = ((b0 * (a >> 4)) >> 16) + ((b1 * (c >> 4)) >> 16);
        *d = unit(((t + 2) >> 2).clamp(0, 255));
    }
}

/// [`Resampler::hresample`] a column at a time (and the last columns of the SSE2 version).
#[inline(always)]
fn hresample_scalar(line: &[u8], xofs: &[(u32, u32)], xw: &[(i32, i32)], dst: [&mut [i32]; 3]) {
    let [dr, dg, db] = dst;
    let dst = dr.iter_mut().zip(dg.iter_mut()).zip(db.iter_mut());
    for ((&(a, b), &(wa, wb)), ((r, g), bl)) in xofs.iter().zip(xw).zip(dst) {
        let (a, b) = (a as usize, b as usize);
        let (pa, pb) = (&line[a..a + 3], &line[b..b + 3]);
        *r = i32::from(pa[0]) * wa + i32::from(pb[0]) * wb;
        *g = i32::from(pa[1]) * wa + i32::from(pb[1]) * wb;
        *bl = i32::from(pa[2]) * wa + i32::from(pb[2]) * wb;
    }
}

/// One interleaved RGB row into its three channels.
#[inline(always)]
fn deinterleave(src: &[u8], r: &mut [u8], g: &mut [u8], b: &mut [u8]) {
    let dst = r.iter_mut().zip(g.iter_mut()).zip(b.iter_mut());
    for (p, ((r, g), b)) in src.chunks_exact(3).zip(dst) {
        *r = p[0];
        *g = p[1];
        *b = p[2];
    }
}

#[cfg(target_arch = "x86_64")]
mod simd {
    //! The steps LLVM does not vectorise well on its own, written with x86-64
    //! intrinsics: the horizontal pass (a gather of pixel pairs; SSE2, the baseline)
    //! and, with AVX2, the rows without resize and the exact half read straight from
    //! the interleaved rows (RGB split into channels by `pshufb`). Each is compared bit
    //! for bit with the scalar reference in the tests. The unsafe is the unaligned
    //! loads and stores, inside bounds checked just before them, or (the horizontal
    //! pass) inside the row as `Resampler::new` counted its columns.
    use std::arch::x86_64::*;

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

    /// One column's R, G and B sums (and a fourth of the bytes after its pixels,
    /// unused): the two pixels' bytes interleaved and widened to i16, then `pmaddwd`
    /// with the weights as i16 pairs (at most 2048), exact i32 sums as the scalar's.
    /// Safety: 4 bytes from `p + a` and from `p + b` are readable. (SSE2 is part of
    /// x86-64, so this needs no `target_feature` and inlines.)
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

    /// [`super::Resampler::hresample`] four columns at a time: four [`column()`]s
    /// transposed into four sums of each channel, for all of `xofs` (a multiple of 4
    /// columns). Safety: the CPU has SSE2 (every x86-64), and every offset in `xofs`
    /// has 4 bytes after it inside `line`.
    #[target_feature(enable = "sse2")]
    pub(super) unsafe fn hresample_sse2(
        line: &[u8],
        xofs: &[(u32, u32)],
        xw16: &[i32],
        dst: [&mut [i32]; 3],
    ) {
        let [dr, dg, db] = dst;
        let n = xofs.len();
        assert!(n % 4 == 0 && xw16.len() == n && dr.len() == n && dg.len() == n && db.len() == n);
        let p = line.as_ptr();
        let cols = xofs.chunks_exact(4).zip(xw16.chunks_exact(4));
        let out = dr
            .chunks_exact_mut(4)
            .zip(dg.chunks_exact_mut(4))
            .zip(db.chunks_exact_mut(4));
        for ((o, w), ((r, g), b)) in cols.zip(out) {
            // SAFETY: the caller's 4 readable bytes at each offset.
            let (v0, v1, v2, v3) = unsafe {
                (
                    column(p, o[0], w[0]),
                    column(p, o[1], w[1]),
                    column(p, o[2], w[2]),
                    column(p, o[3], w[3]),
                )
            };
            let t0 = _mm_unpacklo_epi32(v0, v1); // r0 r1 g0 g1
            let t1 = _mm_unpacklo_epi32(v2, v3); // r2 r3 g2 g3
            let t2 = _mm_unpackhi_epi32(v0, v1); // b0 b1 . .
            let t3 = _mm_unpackhi_epi32(v2, v3); // b2 b3 . .
                                                 // SAFETY: each chunk is 4 i32, the 16 bytes stored (unaligned).
            unsafe {
                _mm_storeu_si128(r.as_mut_ptr().cast(), _mm_unpacklo_epi64(t0, t1));
                _mm_storeu_si128(g.as_mut_ptr().cast(), _mm_unpackhi_epi64(t0, t1));
                _mm_storeu_si128(b.as_mut_ptr().cast(), _mm_unpacklo_epi64(t2, t3));
            }
        }
    }

    /// Eight values (i32, 0..=255) as [`super::unit()`] makes them: the same
    /// multiplications and addition, lane by lane, in the same order.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn unit8(v: __m256i) -> __m256 {
        let f = _mm256_cvtepi32_ps(v);
        _mm256_add_ps(
            _mm256_mul_ps(f, _mm256_set1_ps(super::K_HI)),
            _mm256_mul_ps(f, _mm256_set1_ps(super::K_LO)),
        )
    }

    /// One output row of the exact half into its three channels, from the two source
    /// rows still interleaved, 16 output pixels at a time: 32 source pixels of each row
    /// split into channels by `pshufb` (one 16-pixel half per 128-bit lane), the pairs
    /// summed by `pmaddubsw` with ones, the two rows added, `+ 2 >> 2`, then to floats.
    /// The last pixels (fewer than 16) as [`super::half_row`]. Safety: the CPU has
    /// AVX2 and SSSE3.
    #[target_feature(enable = "avx2,ssse3")]
    pub(super) unsafe fn half_rows_avx2(top: &[u8], bottom: &[u8], mut out: [&mut [f32]; 3]) {
        let nw = out[0].len();
        assert!(top.len() == 6 * nw && bottom.len() == 6 * nw);
        assert!(out[1].len() == nw && out[2].len() == nw);
        let mut m = [_mm256_setzero_si256(); 9];
        for (v, bytes) in m.iter_mut().zip(&MASKS) {
            // SAFETY: 16 bytes read from a 16-byte array, into both lanes.
            *v = unsafe { _mm256_broadcastsi128_si256(_mm_loadu_si128(bytes.as_ptr().cast())) };
        }
        let ones = _mm256_set1_epi8(1);
        let two = _mm256_set1_epi16(2);
        let body = nw / 16 * 16;
        for x in (0..body).step_by(16) {
            let (t, u) = (&top[6 * x..6 * x + 96], &bottom[6 * x..6 * x + 96]);
            // SAFETY: `t` and `u` are 96 bytes: six unaligned 16-byte loads from each.
            let (st, su) = unsafe { (load96(t), load96(u)) };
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

    /// One interleaved row into its three channels as floats, without resize, 32
    /// pixels at a time: split by `pshufb` as [`half_rows_avx2`], widened to i32, then
    /// [`unit8`]. The last pixels (fewer than 32) one at a time. Safety: the CPU has
    /// AVX2 and SSSE3.
    #[target_feature(enable = "avx2,ssse3")]
    pub(super) unsafe fn unit_rows_avx2(src: &[u8], mut out: [&mut [f32]; 3]) {
        let nw = out[0].len();
        assert!(src.len() == 3 * nw && out[1].len() == nw && out[2].len() == nw);
        let mut m = [_mm256_setzero_si256(); 9];
        for (v, bytes) in m.iter_mut().zip(&MASKS) {
            // SAFETY: 16 bytes read from a 16-byte array, into both lanes.
            *v = unsafe { _mm256_broadcastsi128_si256(_mm_loadu_si128(bytes.as_ptr().cast())) };
        }
        let body = nw / 32 * 32;
        for x in (0..body).step_by(32) {
            // SAFETY: 96 bytes from 3x lie in `src` (x + 32 <= nw).
            let s = unsafe { load96(&src[3 * x..3 * x + 96]) };
            for (c, o) in out.iter_mut().enumerate() {
                let v = channel256(&s, &m[3 * c..3 * c + 3]);
                let (lo, hi) = (_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
                let q = [
                    unit8(_mm256_cvtepu8_epi32(lo)),
                    unit8(_mm256_cvtepu8_epi32(_mm_srli_si128(lo, 8))),
                    unit8(_mm256_cvtepu8_epi32(hi)),
                    unit8(_mm256_cvtepu8_epi32(_mm_srli_si128(hi, 8))),
                ];
                let o = &mut o[x..x + 32];
                for (k, q) in q.into_iter().enumerate() {
                    // SAFETY: `o` is 32 floats; 8 stored from 8k (unaligned).
                    unsafe { _mm256_storeu_ps(o.as_mut_ptr().add(8 * k), q) };
                }
            }
        }
        for x in body..nw {
            for (c, o) in out.iter_mut().enumerate() {
                o[x] = super::unit(i32::from(src[3 * x + c]));
            }
        }
    }

    /// 32 pixels' 96 bytes as three vectors whose low lanes hold the first 48 bytes
    /// and high lanes the next 48, for [`channel256`]. Safety: `p` is 96 bytes.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load96(p: &[u8]) -> [__m256i; 3] {
        debug_assert_eq!(p.len(), 96);
        let q = p.as_ptr().cast::<__m128i>();
        // SAFETY: the caller's 96 bytes are six 16-byte blocks.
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
    unsafe fn channel256(s: &[__m256i; 3], m: &[__m256i]) -> __m256i {
        let a = _mm256_shuffle_epi8(s[0], m[0]);
        let b = _mm256_shuffle_epi8(s[1], m[1]);
        let c = _mm256_shuffle_epi8(s[2], m[2]);
        _mm256_or_si256(_mm256_or_si256(a, b), c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_of_landscape_images() {
        // 1280x720 -> 640x360, 140 rows of border above and below.
        let l = Letterbox::new(1280, 720, 640);
        assert_eq!((l.new_w, l.new_h, l.pad_x, l.pad_y), (640, 360, 0, 140));
        // 640x480 -> 640x480, 80 rows above and below.
        let l = Letterbox::new(640, 480, 640);
        assert_eq!((l.new_w, l.new_h, l.pad_x, l.pad_y), (640, 480, 0, 80));
        // Portrait 300x500: scale 1.28, 384 wide, 128 columns each side.
        let l = Letterbox::new(300, 500, 640);
        assert_eq!((l.new_w, l.new_h, l.pad_x, l.pad_y), (384, 640, 128, 0));
    }

    #[test]
    fn boxes_round_trip_through_the_letterbox() {
        for (w, h) in [(1280, 720), (640, 480), (300, 500), (1000, 1000), (37, 911)] {
            let l = Letterbox::new(w, h, 640);
            let b = BBox::new(
                w as f64 * 0.1,
                h as f64 * 0.2,
                w as f64 * 0.7,
                h as f64 * 0.9,
            );
            let back = l.to_original(l.to_letterboxed(&b));
            for (p, q) in b.to_array().iter().zip(back.to_array()) {
                assert!(
                    (p - q).abs() < 1e-3 * w.max(h) as f64,
                    "{w}x{h}: {b:?} -> {back:?}"
                );
            }
        }
        // A box of the 1280x720 letterbox: rows 140..500 are the image.
        let l = Letterbox::new(1280, 720, 640);
        let b = l.to_original([100.0, 140.0, 200.0, 500.0]);
        assert_eq!(b.to_array(), [200.0, 0.0, 400.0, 720.0]);
        // Boxes in the border clip to the image.
        let b = l.to_original([-5.0, 0.0, 700.0, 640.0]);
        assert_eq!(b.to_array(), [0.0, 0.0, 1280.0, 720.0]);
    }

    #[test]
    fn fill_pads_grey_and_scales_the_image() {
        // A 4x2 image, left half red, right half blue, into an 8 square: scale 2,
        // 8x4 image, 2 rows of border above and below.
        let mut rgb = Vec::new();
        for _y in 0..2 {
            for x in 0..4 {
                rgb.extend_from_slice(if x < 2 { &[255, 0, 0] } else { &[0, 0, 255] });
            }
        }
        let l = Letterbox::new(4, 2, 8);
        assert_eq!((l.new_w, l.new_h, l.pad_x, l.pad_y), (8, 4, 0, 2));
        let mut out = vec![0f32; 3 * 64];
        l.fill(&rgb, &mut out);
        let at = |c: usize, y: usize, x: usize| out[c * 64 + y * 8 + x];
        let grey = 114.0 / 255.0;
        for x in 0..8 {
            for c in 0..3 {
                assert_eq!(at(c, 0, x), grey);
                assert_eq!(at(c, 7, x), grey);
            }
        }
        // Far left is red, far right blue, the middle columns blend.
        assert_eq!((at(0, 3, 0), at(2, 3, 0)), (1.0, 0.0));
        assert_eq!((at(0, 3, 7), at(2, 3, 7)), (0.0, 1.0));
        // Output column 3 samples source x = 1.25: between red (1) and blue (2), 25 %
        // of the way, rounded to a byte as cv2.resize does: 191 and 64.
        assert_eq!(at(0, 3, 3), 191.0 / 255.0);
        assert_eq!(at(2, 3, 3), 64.0 / 255.0);
    }

    /// A test image whose bytes vary in x, y and channel.
    fn pattern(w: usize, h: usize) -> Vec<u8> {
        let mut v = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    v.push(((x * 37 + y * 91 + c * 53) * 7 % 256) as u8);
                }
            }
        }
        v
    }

    #[test]
    fn resize_gives_the_bytes_of_cv2_inter_linear() {
        // `cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)` of `pattern`
        // (opencv-python-headless 5.1.0 on x86-64), row-major HWC: an upscale (7x5 into a
        // 12 square: 12x9) and a downscale by a non-integer factor (13x9 into a 6
        // square: 6x4), and exactly half (8x6 into a 4 square: 4x3, OpenCV's INTER_AREA
        // switch). Rows are read inside the letterbox, channels first.
        let up: [u8; 12 * 9 * 3] = [
            0, 115, 230, 1, 116, 231, 3, 118, 233, 5, 120, 234, 6, 121, 236, 8, 123, 238, 10, 125,
            240, 12, 126, 241, 13, 128, 243, 15, 130, 245, 17, 132, 247, 18, 133, 248, 42, 157,
            186, 43, 158, 187, 44, 159, 189, 46, 161, 191, 48, 163, 193, 50, 165, 194, 51, 166,
            196, 53, 168, 198, 55, 170, 199, 57, 168, 201, 58, 120, 203, 59, 89, 204, 111, 226,
            113, 112, 227, 114, 114, 229, 116, 116, 231, 118, 117, 232, 120, 119, 234, 122, 121,
            236, 123, 123, 238, 125, 124, 239, 127, 126, 232, 129, 128, 101, 130, 129, 17, 131,
            180, 182, 155, 182, 183, 156, 183, 184, 157, 124, 186, 159, 73, 188, 161, 75, 190, 163,
            76, 192, 164, 78, 193, 166, 80, 195, 168, 82, 191, 169, 84, 110, 171, 85, 57, 173, 250,
            109, 224, 251, 110, 225, 253, 112, 227, 116, 114, 229, 0, 115, 230, 2, 117, 232, 4,
            119, 234, 6, 121, 236, 7, 122, 237, 9, 124, 239, 11, 126, 241, 12, 127, 242, 177, 178,
            151, 178, 179, 152, 180, 181, 154, 120, 183, 156, 70, 185, 157, 71, 187, 159, 73, 188,
            161, 75, 190, 163, 77, 192, 164, 79, 193, 166, 80, 195, 168, 81, 196, 169, 133, 219,
            107, 134, 220, 108, 136, 222, 110, 137, 224, 111, 139, 226, 113, 141, 227, 115, 134,
            229, 117, 120, 231, 118, 118, 233, 120, 119, 234, 122, 121, 236, 124, 122, 237, 125,
            202, 147, 176, 203, 148, 177, 205, 149, 179, 207, 151, 181, 209, 153, 183, 210, 155,
            184, 162, 156, 186, 65, 158, 188, 45, 160, 189, 47, 162, 191, 48, 163, 193, 49, 165,
            194, 244, 103, 218, 245, 104, 219, 247, 106, 221, 248, 107, 222, 250, 109, 224, 252,
            111, 226, 179, 113, 228, 32, 114, 230, 1, 116, 231, 3, 118, 233, 5, 120, 235, 6, 121,
            236,
        ];
        let down: [u8; 6 * 4 * 3] = [
            80, 195, 150, 86, 201, 156, 93, 208, 163, 99, 54, 169, 106, 61, 80, 112, 67, 86, 137,
            220, 111, 112, 226, 118, 118, 233, 124, 124, 221, 130, 131, 22, 137, 138, 28, 112, 130,
            213, 104, 137, 220, 111, 143, 226, 117, 118, 233, 124, 124, 183, 130, 131, 22, 137,
            155, 175, 129, 162, 181, 136, 169, 187, 143, 167, 194, 149, 85, 201, 155, 92, 140, 162,
        ];
        let half: [u8; 4 * 3 * 3] = [
            64, 179, 166, 70, 185, 172, 76, 191, 178, 82, 69, 184, 186, 173, 160, 64, 179, 166, 70,
            185, 172, 76, 191, 178, 180, 167, 154, 186, 173, 160, 64, 179, 166, 70, 185, 172,
        ];
        for (w, h, size, want) in [
            (7, 5, 12, &up[..]),
            (13, 9, 6, &down[..]),
            (8, 6, 4, &half[..]),
        ] {
            let l = Letterbox::new(w as u32, h as u32, size as u32);
            let (nw, nh) = (l.new_w as usize, l.new_h as usize);
            assert_eq!(nw * nh * 3, want.len());
            let mut out = vec![0f32; 3 * size * size];
            let mut r = Resampler::new(l);
            // Twice: the tables and row buffers are reused.
            for _ in 0..2 {
                r.fill(&pattern(w, h), &mut out);
                for y in 0..nh {
                    for x in 0..nw {
                        for c in 0..3 {
                            let got = out[c * size * size
                                + (y + l.pad_y as usize) * size
                                + x
                                + l.pad_x as usize];
                            let want = want[(y * nw + x) * 3 + c];
                            assert_eq!(got, f32::from(want) / 255.0, "{w}x{h} ({x}, {y}, {c})");
                        }
                    }
                }
            }
        }
    }

    /// The letterbox as it was computed before the passes were split into channels
    /// (interleaved rows, a table for `/ 255`, no SIMD), with the tables of `Resampler`:
    /// the reference the fast paths must match bit for bit.
    fn reference_fill(lb: Letterbox, rgb: &[u8], out: &mut [f32]) {
        let t = Resampler::new(lb);
        let (sw, sh) = (lb.src_w as usize, lb.src_h as usize);
        let size = lb.size as usize;
        assert_eq!(rgb.len(), sw * sh * 3);
        assert_eq!(out.len(), 3 * size * size);
        let plane = size * size;
        let mut lut = [0f32; 256];
        for (i, v) in lut.iter_mut().enumerate() {
            *v = i as f32 / 255.0;
        }
        let pad = lut[usize::from(PAD_VALUE)];
        let (nw, nh) = (lb.new_w as usize, lb.new_h as usize);
        let (px, py) = (lb.pad_x as usize, lb.pad_y as usize);
        for c in 0..3 {
            let p = &mut out[c * plane..(c + 1) * plane];
            p[..py * size].fill(pad);
            p[(py + nh) * size..].fill(pad);
            for row in py..py + nh {
                p[row * size..row * size + px].fill(pad);
                p[row * size + px + nw..(row + 1) * size].fill(pad);
            }
        }
        let (r, rest) = out.split_at_mut(plane);
        let (g, b) = rest.split_at_mut(plane);
        let planes = |line: &[u8], base: usize, r: &mut [f32], g: &mut [f32], b: &mut [f32]| {
            for (x, p) in line.chunks_exact(3).enumerate() {
                r[base + x] = lut[usize::from(p[0])];
                g[base + x] = lut[usize::from(p[1])];
                b[base + x] = lut[usize::from(p[2])];
            }
        };
        let line = |y: usize| &rgb[y * sw * 3..(y + 1) * sw * 3];
        if nw == sw && nh == sh {
            for y in 0..nh {
                planes(line(y), (py + y) * size + px, r, g, b);
            }
            return;
        }
        let mut out_line = vec![0u8; nw * 3];
        if sw == 2 * nw && sh == 2 * nh {
            let mut sums = vec![0u16; sw * 3];
            for y in 0..nh {
                let (top, bottom) = (line(2 * y), line(2 * y + 1));
                for ((s, &t), &u) in sums.iter_mut().zip(top).zip(bottom) {
                    *s = u16::from(t) + u16::from(u);
                }
                for (d, s) in out_line.chunks_exact_mut(3).zip(sums.chunks_exact(6)) {
                    d[0] = ((s[0] + s[3] + 2) >> 2) as u8;
                    d[1] = ((s[1] + s[4] + 2) >> 2) as u8;
                    d[2] = ((s[2] + s[5] + 2) >> 2) as u8;
                }
                planes(&out_line, (py + y) * size + px, r, g, b);
            }
            return;
        }
        let hresample = |line: &[u8], dst: &mut [i32]| {
            for ((&(a, b), &(wa, wb)), d) in t.xofs.iter().zip(&t.xw).zip(dst.chunks_exact_mut(3)) {
                let (a, b) = (a as usize, b as usize);
                for c in 0..3 {
                    d[c] = i32::from(line[a + c]) * wa + i32::from(line[b + c]) * wb;
                }
            }
        };
        let (mut s0, mut s1) = (vec![0i32; nw * 3], vec![0i32; nw * 3]);
        for y in 0..nh {
            let (y0, y1, b0, b1) = t.ytab[y];
            hresample(line(y0 as usize), &mut s0);
            hresample(line(y1 as usize), &mut s1);
            for ((d, &s0), &s1) in out_line.iter_mut().zip(&s0).zip(&s1) {
                let t = ((b0 * (s0 >> 4)) >> 16) + ((b1 * (s1 >> 4)) >> 16);
                *d = ((t + 2) >> 2).clamp(0, 255) as u8;
            }
            planes(&out_line, (py + y) * size + px, r, g, b);
        }
    }

    /// Bytes that look like nothing in particular (a multiplicative hash of the index).
    fn noise(n: usize, seed: usize) -> Vec<u8> {
        (0..n)
            .map(|i| ((i + seed).wrapping_mul(2_654_435_761) >> 11) as u8)
            .collect()
    }

    #[test]
    fn unit_is_the_division_by_255_for_every_byte() {
        // K_HI has 16 significant bits, so that a byte times it is exact.
        assert_eq!(K_HI.to_bits() & 0xff, 0);
        assert_eq!(K_HI.to_bits(), (1.0f32 / 255.0).to_bits() & !0xff);
        for v in 0..=255 {
            assert_eq!(unit(v).to_bits(), (v as f32 / 255.0).to_bits(), "{v}");
        }
    }

    #[test]
    fn the_fast_paths_give_the_reference_bits() {
        // Into 640 and into small squares: the exact half (even and odd halves), no
        // resize (widths with and without a tail after the 16-pixel blocks), downscales
        // by integer and other factors, upscales, portrait and single-row images.
        let cases = [
            (1280, 720, 640),
            (640, 480, 640),
            (1920, 1080, 640),
            (1279, 719, 640),
            (1281, 721, 640),
            (641, 481, 640),
            (639, 479, 640),
            (960, 540, 640),
            (320, 240, 640),
            (333, 77, 640),
            (300, 500, 640),
            (17, 1000, 640),
            (1000, 17, 64),
            (7, 5, 12),
            (13, 9, 6),
            (8, 6, 4),
            (6, 4, 6),
            (33, 20, 33),
            (47, 3, 47),
            (34, 18, 17),
            (66, 30, 33),
            (1, 1, 8),
            (2, 1, 8),
            (3, 2, 1),
            (5, 9, 640),
        ];
        for (w, h, size) in cases {
            let l = Letterbox::new(w, h, size);
            let n = 3 * (size * size) as usize;
            let mut want = vec![0f32; n];
            for level in [Level::Scalar, Level::Sse2, Level::Avx2] {
                let mut r = Resampler::new(l);
                if level > r.level {
                    continue;
                }
                r.level = level;
                // Two different frames through one resampler: its buffers are reused.
                for seed in [0, 12345] {
                    let rgb = noise((w * h * 3) as usize, seed);
                    reference_fill(l, &rgb, &mut want);
                    let mut got = vec![f32::NAN; n];
                    r.fill(&rgb, &mut got);
                    let bad = got
                        .iter()
                        .zip(&want)
                        .position(|(a, b)| a.to_bits() != b.to_bits());
                    assert_eq!(bad, None, "{w}x{h} into {size}, {level:?}, seed {seed}");
                }
            }
        }
    }

    #[test]
    fn an_image_of_the_model_size_goes_through_unchanged() {
        let px = pattern(6, 4);
        let l = Letterbox::new(6, 4, 6);
        let mut out = vec![0f32; 3 * 36];
        l.fill(&px, &mut out);
        // One row of border above and below.
        for y in 0..4 {
            for x in 0..6 {
                for c in 0..3 {
                    let got = out[c * 36 + (y + 1) * 6 + x];
                    assert_eq!(got, f32::from(px[(y * 6 + x) * 3 + c]) / 255.0);
                }
            }
        }
    }
}
