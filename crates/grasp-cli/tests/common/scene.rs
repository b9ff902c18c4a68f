//! The rendered demonstration of the perception tests (`perceive_cli.rs`,
//! `serve_perception.rs`) and the tiny ONNX models that see it
//! (crates/grasp-perceive/tests/make_models.py): red hand, blue cup, green tray,
//! white shelf on a dark ground.

use super::{python, text, workspace};
use std::path::{Path, PathBuf};
use std::process::Command;

pub const W: u32 = 640;
pub const H: u32 = 480;
pub const N: usize = 100;

/// A rectangle [x1, y1, x2, y2) in pixels.
pub type Rect = [u32; 4];

pub const TRAY: Rect = [40, 300, 240, 440];
pub const SHELF: Rect = [400, 300, 600, 440];

fn lerp(a: f64, b: f64, t: f64) -> u32 {
    (a + (b - a) * t.clamp(0.0, 1.0)).round() as u32
}

/// The demonstration: the hand comes down onto the cup standing on the tray (frames
/// 0-19), holds it (20-29), carries it to the shelf (30-69), holds it there (70-79) and
/// leaves upwards (80-99). Returns the hand's and the cup's rectangles at frame `f`.
pub fn scene(f: usize) -> (Rect, Rect) {
    let f = f as f64;
    let cup_x = if f < 30.0 {
        120
    } else {
        lerp(120.0, 480.0, (f - 30.0) / 39.0)
    };
    let cup = [cup_x, 360, cup_x + 40, 400];
    let hand_y = if f < 20.0 {
        lerp(100.0, 310.0, f / 19.0)
    } else if f < 80.0 {
        310
    } else {
        lerp(310.0, 100.0, (f - 79.0) / 20.0)
    };
    let hand = [cup_x - 5, hand_y, cup_x + 45, hand_y + 50];
    (hand, cup)
}

/// Frame `f` of the demonstration.
pub fn render_frame(f: usize) -> image::RgbImage {
    let (hand, cup) = scene(f);
    render(hand, cup)
}

/// The table with the hand and the cup at the given rectangles.
pub fn render(hand: Rect, cup: Rect) -> image::RgbImage {
    let mut img = image::RgbImage::from_pixel(W, H, image::Rgb([30, 30, 30]));
    let mut fill = |r: Rect, c: [u8; 3]| {
        for y in r[1]..r[3] {
            for x in r[0]..r[2] {
                img.put_pixel(x, y, image::Rgb(c));
            }
        }
    };
    fill(TRAY, [0, 255, 0]);
    fill(SHELF, [255, 255, 255]);
    fill(cup, [0, 0, 255]);
    fill(hand, [255, 0, 0]);
    img
}

/// The tiny models (`react.onnx` and the others of make_models.py), built once per test
/// into `dir/models`.
pub fn models(dir: &Path) -> PathBuf {
    let out = dir.join("models");
    let script = workspace().join("crates/grasp-perceive/tests/make_models.py");
    let o = Command::new(python())
        .arg(&script)
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "make_models.py: {}", text(&o));
    out
}

/// libonnxruntime.so of the onnxruntime wheel in the tests' Python.
pub fn ort_lib() -> PathBuf {
    let o = Command::new(python())
        .args([
            "-c",
            "import glob, os, onnxruntime as o; print(sorted(glob.glob(os.path.join(os.path.dirname(o.__file__), 'capi', 'libonnxruntime.so*')))[0])",
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "onnxruntime is missing from the tests' Python: run scripts/setup-python ({})",
        text(&o)
    );
    PathBuf::from(String::from_utf8_lossy(&o.stdout).trim())
}
