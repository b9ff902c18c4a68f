//! The letterbox of REACT and Ultralytics exports: the image is scaled to fit a square
//! of `size` pixels keeping its aspect ratio (bilinear: the bytes of OpenCV's `INTER_LINEAR`),
//! centred, and the border filled with grey 114; pixels become RGB floats in [0, 1],
//! channels first. [`Letterbox::to_original`] maps a box of the model's frame back to
//! the original image's pixels.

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
    /// the right and bottom.
    pub fn new(w: u32, h: u32, size: u32) -> Self {
        let scale = (f64::from(size) / f64::from(w)).min(f64::from(size) / f64::from(h));
        let new_w = ((f64::from(w) * scale).round() as u32).clamp(1, size);
        let new_h = ((f64::from(h) * scale).round() as u32).clamp(1, size);
        Self {
            size,
            src_w: w,
            src_h: h,
            scale,
            new_w,
            new_h,
            pad_x: (size - new_w) / 2,
            pad_y: (size - new_h) / 2,
        }
    }

    /// A box of the letterboxed frame in the original image's pixels, clipped to the
    /// image.
    pub fn to_original(&self, b: [f32; 4]) -> BBox {
        let sx = f64::from(self.new_w) / f64::from(self.src_w);
        let sy = f64::from(self.new_h) / f64::from(self.src_h);
        let (w, h) = (f64::from(self.src_w), f64::from(self.src_h));
        let x = |v: f32| ((f64::from(v) - f64::from(self.pad_x)) / sx).clamp(0.0, w);
        let y = |v: f32| ((f64::from(v) - f64::from(self.pad_y)) / sy).clamp(0.0, h);
        BBox::new(x(b[0]), y(b[1]), x(b[2]), y(b[3]))
    }

    /// A box of the original image in the letterboxed frame (the inverse of
    /// [`to_original`](Self::to_original) inside the image).
    pub fn to_letterboxed(&self, b: &BBox) -> [f32; 4] {
        let sx = f64::from(self.new_w) / f64::from(self.src_w);
        let sy = f64::from(self.new_h) / f64::from(self.src_h);
        let x = |v: f64| (v * sx + f64::from(self.pad_x)) as f32;
        let y = |v: f64| (v * sy + f64::from(self.pad_y)) as f32;
        [x(b.x1), y(b.y1), x(b.x2), y(b.y2)]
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

/// The letterbox of one geometry with its tables, reused frame after frame.
///
/// The resize is `cv2.resize(img, (new_w, new_h), interpolation=cv2.INTER_LINEAR)`
/// on the 8-bit image, which REACT's and Ultralytics' letterbox call, computed the
/// way OpenCV computes it on x86: source positions `(d + 0.5) * scale - 0.5` in
/// f32, 11-bit fixed-point weights (columns clamp the position at the borders, rows
/// keep their weights and clamp the rows they read), a horizontal pass into 32-bit
/// sums and OpenCV's vectorised vertical pass rounding to 8 bits. The model gets the
/// bytes the reference feeds it, then `/ 255` through a table, channels first. No
/// allocation per frame.
#[derive(Debug, Clone)]
pub struct Resampler {
    lb: Letterbox,
    /// Per output column: the byte offsets of its two source pixels in a row.
    xofs: Vec<(u32, u32)>,
    /// Per output column: their weights (sum 2048).
    xw: Vec<(i32, i32)>,
    /// Per output row: its two source rows and their weights.
    ytab: Vec<(u32, u32, i32, i32)>,
    /// Horizontally resampled rows (sums scaled by 2048), and which source row each holds.
    rows: [Vec<i32>; 2],
    held: [u32; 2],
    /// One output row's bytes, interleaved (the 2x path keeps row sums here too).
    line: Vec<u8>,
    sums: Vec<u16>,
    /// Byte value to model input.
    lut: [f32; 256],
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
        let mut lut = [0f32; 256];
        for (i, v) in lut.iter_mut().enumerate() {
            *v = i as f32 / 255.0;
        }
        Resampler {
            lb,
            xofs,
            xw,
            ytab,
            rows: [vec![0; nw * 3], vec![0; nw * 3]],
            held: [u32::MAX; 2],
            line: vec![0; nw * 3],
            sums: if sw == 2 * nw && sh == 2 * nh {
                vec![0; sw * 3]
            } else {
                Vec::new()
            },
            lut,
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
        let pad = self.lut[usize::from(PAD_VALUE)];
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
        let lut = &self.lut;
        let line = |y: usize| &rgb[y * sw * 3..(y + 1) * sw * 3];
        if nw == sw && nh == sh {
            // No resize (the reference skips it too): bytes through the table.
            for y in 0..nh {
                planes(line(y), lut, (py + y) * size + px, nw, r, g, b);
            }
            return;
        }
        if sw == 2 * nw && sh == 2 * nh {
            // Exactly half (1280x720 into 640): OpenCV switches to INTER_AREA, the mean
            // of each 2x2 block rounded, which is also what the weights (1024, 1024) of
            // the general path give; this is the same arithmetic without the tables.
            for y in 0..nh {
                let (top, bottom) = (line(2 * y), line(2 * y + 1));
                for ((s, &t), &u) in self.sums.iter_mut().zip(top).zip(bottom) {
                    *s = u16::from(t) + u16::from(u);
                }
                for (d, s) in self.line.chunks_exact_mut(3).zip(self.sums.chunks_exact(6)) {
                    d[0] = ((s[0] + s[3] + 2) >> 2) as u8;
                    d[1] = ((s[1] + s[4] + 2) >> 2) as u8;
                    d[2] = ((s[2] + s[5] + 2) >> 2) as u8;
                }
                let base = (py + y) * size + px;
                planes(&self.line, lut, base, nw, r, g, b);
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
                    hresample(line(y0 as usize), &self.xofs, &self.xw, &mut self.rows[0]);
                    self.held[0] = y0;
                }
            }
            if self.held[1] != y1 {
                hresample(line(y1 as usize), &self.xofs, &self.xw, &mut self.rows[1]);
                self.held[1] = y1;
            }
            // OpenCV's vertical pass for 8-bit output on x86 (VResizeLinearVec_32s8u):
            // sums down by 4 bits, the top 16 bits of each product, then + 2 >> 2.
            for ((d, &s0), &s1) in self.line.iter_mut().zip(&self.rows[0]).zip(&self.rows[1]) {
                let t = ((b0 * (s0 >> 4)) >> 16) + ((b1 * (s1 >> 4)) >> 16);
                *d = ((t + 2) >> 2).clamp(0, 255) as u8;
            }
            let base = (py + y) * size + px;
            planes(&self.line, lut, base, nw, r, g, b);
        }
    }
}

/// One interleaved row of `nw` pixels into the three planes at `base`, through `lut`.
fn planes(
    line: &[u8],
    lut: &[f32; 256],
    base: usize,
    nw: usize,
    r: &mut [f32],
    g: &mut [f32],
    b: &mut [f32],
) {
    let dst = r[base..base + nw]
        .iter_mut()
        .zip(&mut g[base..base + nw])
        .zip(&mut b[base..base + nw]);
    for (((r, g), b), p) in dst.zip(line.chunks_exact(3)) {
        *r = lut[usize::from(p[0])];
        *g = lut[usize::from(p[1])];
        *b = lut[usize::from(p[2])];
    }
}

/// One source row through the horizontal taps: per output column and channel, the
/// sum of two pixels with weights summing to 2048.
fn hresample(line: &[u8], xofs: &[(u32, u32)], xw: &[(i32, i32)], dst: &mut [i32]) {
    for ((&(a, b), &(wa, wb)), d) in xofs.iter().zip(xw).zip(dst.chunks_exact_mut(3)) {
        let (a, b) = (a as usize, b as usize);
        let (pa, pb) = (&line[a..a + 3], &line[b..b + 3]);
        d[0] = i32::from(pa[0]) * wa + i32::from(pb[0]) * wb;
        d[1] = i32::from(pa[1]) * wa + i32::from(pb[1]) * wb;
        d[2] = i32::from(pa[2]) * wa + i32::from(pb[2]) * wb;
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
