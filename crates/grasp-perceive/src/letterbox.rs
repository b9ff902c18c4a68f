//! The letterbox of REACT and Ultralytics exports: the image is scaled to fit a square
//! of `size` pixels keeping its aspect ratio (bilinear: the bytes of OpenCV's `INTER_LINEAR`),
//! centred, and the border filled with grey 114; pixels become RGB floats in [0, 1],
//! channels first. [`Letterbox::to_original`] maps a box of the model's frame back to
//! the original image's pixels.
//!
//! The resize is a port of OpenCV's 8-bit fixed-point `INTER_LINEAR` (with its area path
//! at exactly half size). The passes are written so LLVM vectorises them and are built
//! twice (plain and AVX2, picked at run time), with SSE2/AVX2 kernels for the horizontal
//! pass and for 1280x720 at exactly half; the `unsafe` is confined to `simd.rs`, and a
//! test compares every build with the scalar reference bit for bit on 25 geometries.

use grasp_core::letterbox::Unletterbox;
use grasp_core::BBox;

#[cfg(target_arch = "x86_64")]
mod simd;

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
/// run time) the loops are compiled a second time for AVX2 and the exact half
/// (1280x720) reads the interleaved rows with its own kernel (`letterbox/simd.rs`).
#[derive(Debug, Clone)]
pub struct Resampler {
    lb: Letterbox,
    /// Per output column: the byte offsets of its two source pixels in a row.
    xofs: Vec<(u32, u32)>,
    /// Per output column: their weights (sum 2048).
    xw: Vec<(i32, i32)>,
    /// The first columns' taps as the SSE2 pass reads them.
    #[cfg(target_arch = "x86_64")]
    taps: simd::Taps,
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
    /// AVX2 and SSSE3, detected at run time (the proof rides along).
    #[cfg(target_arch = "x86_64")]
    Avx2(simd::HasAvx2),
}

impl Level {
    /// The widest on this CPU.
    fn detect() -> Level {
        #[cfg(target_arch = "x86_64")]
        {
            simd::HasAvx2::detect().map_or(Level::Sse2, Level::Avx2)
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
        #[cfg(target_arch = "x86_64")]
        let taps = simd::Taps::new(&xofs, &xw, 3 * sw);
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
            #[cfg(target_arch = "x86_64")]
            taps,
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
        if let Level::Avx2(avx2) = self.level {
            simd::image(avx2, self, rgb, [r, g, b]);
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
            let q = self.taps.len();
            self.taps
                .hresample(line, [&mut dr[..q], &mut dg[..q], &mut db[..q]]);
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
            if let Level::Avx2(avx2) = level {
                for y in 0..nh {
                    let base = (py + y) * size + px;
                    let [r, g, b] = &mut planes;
                    let out = [
                        &mut r[base..base + nw],
                        &mut g[base..base + nw],
                        &mut b[base..base + nw],
                    ];
                    simd::half_rows(avx2, line(2 * y), line(2 * y + 1), out);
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
            // Every level this CPU runs (AVX2 only where it was detected).
            let mut levels = vec![Level::Scalar, Level::Sse2];
            levels.extend(Some(Level::detect()).filter(|&l| l > Level::Sse2));
            for level in levels {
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
