//! The letterbox of REACT and Ultralytics exports: the image is scaled to fit a square
//! of `size` pixels keeping its aspect ratio (bilinear, as OpenCV's `INTER_LINEAR`),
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
    /// image, `src_w * src_h * 3` bytes, rows top to bottom). Panics if the lengths do
    /// not match the geometry (the caller builds both from one image).
    pub fn fill(&self, rgb: &[u8], out: &mut [f32]) {
        let (sw, sh) = (self.src_w as usize, self.src_h as usize);
        let size = self.size as usize;
        assert_eq!(rgb.len(), sw * sh * 3, "image bytes for its size");
        assert_eq!(out.len(), 3 * size * size, "model input of 3 x size x size");
        let plane = size * size;
        let pad = f32::from(PAD_VALUE) / 255.0;
        let (nw, nh) = (self.new_w as usize, self.new_h as usize);
        let (px, py) = (self.pad_x as usize, self.pad_y as usize);
        // Border rows and columns.
        for c in 0..3 {
            let p = &mut out[c * plane..(c + 1) * plane];
            p[..py * size].fill(pad);
            p[(py + nh) * size..].fill(pad);
            for row in py..py + nh {
                p[row * size..row * size + px].fill(pad);
                p[row * size + px + nw..(row + 1) * size].fill(pad);
            }
        }
        // Horizontal taps, shared by all rows: source column and weight of its right
        // neighbour, OpenCV's half-pixel centres, clamped at the edges.
        let fx = sw as f32 / nw as f32;
        let taps: Vec<(usize, usize, f32)> = (0..nw)
            .map(|x| tap((x as f32 + 0.5) * fx - 0.5, sw))
            .collect();
        let fy = sh as f32 / nh as f32;
        let mut row0 = vec![0f32; nw * 3];
        let mut row1 = vec![0f32; nw * 3];
        let mut cached: [usize; 2] = [usize::MAX, usize::MAX];
        let hresample = |src_row: usize, dst: &mut [f32]| {
            let line = &rgb[src_row * sw * 3..(src_row + 1) * sw * 3];
            for (x, &(a, b, w)) in taps.iter().enumerate() {
                for c in 0..3 {
                    let va = f32::from(line[a * 3 + c]);
                    let vb = f32::from(line[b * 3 + c]);
                    dst[x * 3 + c] = va + (vb - va) * w;
                }
            }
        };
        let scale = 1.0 / 255.0;
        for y in 0..nh {
            let (a, b, w) = tap((y as f32 + 0.5) * fy - 0.5, sh);
            // Reuse horizontally resampled rows between consecutive output rows.
            if cached[0] != a {
                if cached[1] == a {
                    std::mem::swap(&mut row0, &mut row1);
                    cached[0] = a;
                    cached[1] = usize::MAX;
                } else {
                    hresample(a, &mut row0);
                    cached[0] = a;
                }
            }
            if cached[1] != b {
                hresample(b, &mut row1);
                cached[1] = b;
            }
            let base = (py + y) * size + px;
            for c in 0..3 {
                let dst = &mut out[c * plane + base..c * plane + base + nw];
                for (x, d) in dst.iter_mut().enumerate() {
                    let v0 = row0[x * 3 + c];
                    let v1 = row1[x * 3 + c];
                    *d = (v0 + (v1 - v0) * w) * scale;
                }
            }
        }
    }
}

/// The two source samples around `pos` and the weight of the second, clamped to
/// `[0, n - 1]`.
fn tap(pos: f32, n: usize) -> (usize, usize, f32) {
    let pos = pos.max(0.0);
    let a = (pos.floor() as usize).min(n - 1);
    let b = (a + 1).min(n - 1);
    (a, b, if a == b { 0.0 } else { pos - a as f32 })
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
        // of the way.
        assert!((at(0, 3, 3) - 0.75).abs() < 1e-6);
        assert!((at(2, 3, 3) - 0.25).abs() < 1e-6);
    }
}
