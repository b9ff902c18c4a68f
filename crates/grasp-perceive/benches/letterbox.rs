//! The letterbox of one frame size, timed: `cargo bench -p grasp-perceive --bench
//! letterbox -- [WxH [FRAMES [cold]]]` prints the mean wall time per fill (default
//! 1280x720, 300 frames, into the 640 square); `cold` writes 64 MB between fills (not
//! timed) so that the frame and the output start outside the caches, as in `grasp
//! perceive` where the decoder and the model run between fills. Plain `main` so that
//! callgrind counts it as it is:
//! `valgrind --tool=callgrind --toggle-collect='*Resampler*fill*' BINARY 1280x720 1`
//! counts the instructions of two fills, the untimed first one and one timed (the
//! tables are built outside the count): half of it is one frame's. BINARY is the path
//! `cargo bench -p grasp-perceive --bench letterbox --no-run` prints.

use grasp_perceive::letterbox::{Letterbox, Resampler};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let (w, h) = args
        .first()
        .and_then(|s| s.split_once('x'))
        .map(|(w, h)| (w.parse().expect("width"), h.parse().expect("height")))
        .unwrap_or((1280u32, 720u32));
    let frames: usize = args.get(1).map_or(300, |s| s.parse().expect("frames"));
    let cold = args.get(2).is_some_and(|s| s == "cold");
    let mut scratch = vec![0u8; if cold { 64 << 20 } else { 0 }];
    // A frame whose bytes vary in x, y and channel, as camera pixels do.
    let rgb: Vec<u8> = (0..(w * h * 3) as usize)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    let lb = Letterbox::new(w, h, 640);
    let mut r = Resampler::new(lb);
    let mut out = vec![0f32; 3 * 640 * 640];
    r.fill(&rgb, &mut out);
    let mut total = 0.0;
    for i in 0..frames {
        if cold {
            scratch.fill(i as u8);
            black_box(&scratch);
        }
        let t = Instant::now();
        r.fill(black_box(&rgb), black_box(&mut out));
        total += t.elapsed().as_secs_f64();
    }
    let per = total / frames as f64;
    let how = if cold { " cold" } else { "" };
    println!(
        "letterbox {w}x{h}{how}: {:.3} ms per frame over {frames}",
        per * 1e3
    );
}
