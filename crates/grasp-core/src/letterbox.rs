//! The square letterbox of REACT and Ultralytics exports and its inverse: a box of the
//! model's `size` x `size` input in the original image's pixels. One definition for
//! the boxes a model gives `grasp perceive` (grasp-perceive's `Letterbox`, whose
//! resampling uses the same geometry) and those of a REACT ONNX dump whose header gives
//! `image_size` (the frame reader).
//!
//! The geometry is Ultralytics' `LetterBox`, which REACT's exports use: the gain is
//! `min(size / w, size / h)`, the scaled image is `round(w * gain)` x `round(h * gain)`
//! pixels, and the border is split with the odd pixel at the right and bottom. The
//! inverse undoes exactly that resize: it divides by the scaled side over the original
//! side, not by the gain. (Ultralytics' `scale_boxes` divides by the gain and rounds the
//! border from the unrounded side; where the scaled side is a whole number, as for 1280
//! x 720, 640 x 480 or 1920 x 1080 into 640, the two agree; elsewhere `scale_boxes` is
//! off its own `LetterBox` by up to a pixel of the square, 1.1 pixels of a 720 x 480
//! image.)

/// The geometry of one letterbox, in floating point: gain, scaled size and borders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unletterbox {
    /// Original image width.
    pub width: f64,
    /// Original image height.
    pub height: f64,
    /// `min(size / width, size / height)`.
    pub gain: f64,
    /// Width of the scaled image inside the square, whole pixels (1 to `size`).
    pub scaled_w: f64,
    /// Height of the scaled image inside the square, whole pixels (1 to `size`).
    pub scaled_h: f64,
    /// Left border, whole pixels.
    pub pad_x: f64,
    /// Top border, whole pixels.
    pub pad_y: f64,
}

impl Unletterbox {
    /// The letterbox of a `width` x `height` image into a `size` square.
    pub fn new(width: f64, height: f64, size: f64) -> Self {
        let gain = (size / width).min(size / height);
        // max before min: a NaN side (an empty image) becomes 1 pixel.
        let scaled = |side: f64| (side * gain).round().max(1.0).min(size);
        let (scaled_w, scaled_h) = (scaled(width), scaled(height));
        Self {
            width,
            height,
            gain,
            scaled_w,
            scaled_h,
            pad_x: ((size - scaled_w) / 2.0).floor(),
            pad_y: ((size - scaled_h) / 2.0).floor(),
        }
    }

    /// `[x1, y1, x2, y2]` of the letterboxed frame in the original image's pixels,
    /// clipped to the image.
    pub fn to_original(&self, b: [f64; 4]) -> [f64; 4] {
        let (sx, sy) = (self.scaled_w / self.width, self.scaled_h / self.height);
        let x = |v: f64| ((v - self.pad_x) / sx).clamp(0.0, self.width);
        let y = |v: f64| ((v - self.pad_y) / sy).clamp(0.0, self.height);
        [x(b[0]), y(b[1]), x(b[2]), y(b[3])]
    }

    /// `[x1, y1, x2, y2]` of the original image in the letterboxed frame (the inverse of
    /// [`to_original`](Self::to_original) inside the image).
    pub fn to_letterboxed(&self, b: [f64; 4]) -> [f64; 4] {
        let (sx, sy) = (self.scaled_w / self.width, self.scaled_h / self.height);
        let x = |v: f64| v * sx + self.pad_x;
        let y = |v: f64| v * sy + self.pad_y;
        [x(b[0]), y(b[1]), x(b[2]), y(b[3])]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_scaled_sides_invert_exactly() {
        // 1280 x 720 into 640: gain 0.5, 140 rows above.
        let u = Unletterbox::new(1280.0, 720.0, 640.0);
        assert_eq!((u.gain, u.pad_x, u.pad_y), (0.5, 0.0, 140.0));
        assert_eq!(
            u.to_original([100.0, 140.0, 200.0, 500.0]),
            [200.0, 0.0, 400.0, 720.0]
        );
        // In the border: clipped to the image.
        assert_eq!(
            u.to_original([-5.0, 0.0, 700.0, 640.0]),
            [0.0, 0.0, 1280.0, 720.0]
        );
        assert_eq!(
            u.to_letterboxed([200.0, 0.0, 400.0, 720.0]),
            [100.0, 140.0, 200.0, 500.0]
        );
    }

    #[test]
    fn the_scaled_side_is_rounded_and_the_odd_border_pixel_goes_last() {
        // 720 x 480 into 640: gain 8/9, 426.67 rows scaled to 427, 213 rows of border,
        // 106 above (Ultralytics' LetterBox: round(106.5 - 0.1)).
        let u = Unletterbox::new(720.0, 480.0, 640.0);
        assert_eq!(
            (u.scaled_w, u.scaled_h, u.pad_x, u.pad_y),
            (640.0, 427.0, 0.0, 106.0)
        );
        // The image's last row ends at the scaled image's last row.
        assert_eq!(
            u.to_original([0.0, 106.0, 640.0, 533.0]),
            [0.0, 0.0, 720.0, 480.0]
        );
        // An empty side is one pixel, as Letterbox::new makes it.
        assert_eq!(Unletterbox::new(0.0, 10.0, 640.0).scaled_w, 1.0);
    }

    /// The reader of REACT ONNX dumps undoes the letterbox with this inverse too (it
    /// had its own: the gain and a fractional border, no clipping, so a 720 x 480
    /// image's box of the whole scaled image came back as y -0.75 to 479.6).
    #[test]
    fn the_react_onnx_reader_uses_this_inverse() {
        let text = r#"{"header": {"classes": ["cup"], "predicates": ["on"], "image_size": [720, 480]}}
{"boxes": [[0, 106, 640, 533, 1, 0.9]], "rels": []}
"#;
        let mut r =
            crate::input::FrameReader::new(text.as_bytes(), crate::input::ReaderOptions::default());
        let f = r.next().unwrap().unwrap();
        assert_eq!(f.objects[0].bbox.to_array(), [0.0, 0.0, 720.0, 480.0]);
    }
}
