//! Golden tests: the port must reproduce boxmot 25.0.0's `OcSort` (identical to
//! noahcao/OC_SORT on these sequences) row for row: same rows per frame in the same order,
//! same ids, boxes within 0.01 px and scores within the file's 4 decimals.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use grasp_track::mot::{self, MotRow};
use grasp_track::{OcSort, OcSortConfig};

const BOX_TOL: f64 = 0.01;
const SCORE_TOL: f64 = 0.5e-4 + 1e-9;

fn data(seq: &str, file: &str) -> String {
    format!("{}/tests/data/{seq}/{file}", env!("CARGO_MANIFEST_DIR"))
}

fn by_frame(rows: &[MotRow]) -> BTreeMap<u32, Vec<MotRow>> {
    let mut m: BTreeMap<u32, Vec<MotRow>> = BTreeMap::new();
    for r in rows {
        m.entry(r.frame).or_default().push(*r);
    }
    m
}

fn rows_close(a: &MotRow, b: &MotRow) -> bool {
    a.id == b.id
        && (a.x - b.x).abs() <= BOX_TOL
        && (a.y - b.y).abs() <= BOX_TOL
        && (a.w - b.w).abs() <= BOX_TOL
        && (a.h - b.h).abs() <= BOX_TOL
        && (a.score - b.score).abs() <= SCORE_TOL
}

/// Lists `rows`, marking with `!` those that differ from the row at the same position of
/// `other`.
fn dump(label: &str, rows: &[MotRow], other: &[MotRow], s: &mut String) {
    let _ = writeln!(s, "  {label} ({} rows):", rows.len());
    for (i, r) in rows.iter().enumerate() {
        let mark = if other.get(i).is_some_and(|o| rows_close(r, o)) {
            ' '
        } else {
            '!'
        };
        let _ = writeln!(s, "   {mark}{r}");
    }
}

fn check(seq: &str, use_byte: bool) {
    let det = mot::read_det_file(data(seq, "det.txt")).expect("det.txt");
    let golden_file = if use_byte {
        "tracks_iou_byte.txt"
    } else {
        "tracks_iou.txt"
    };
    let text = std::fs::read_to_string(data(seq, golden_file)).expect("golden file");
    let golden = mot::parse_tracks(&text).expect("golden parses");
    let cfg = OcSortConfig {
        use_byte,
        ..OcSortConfig::default()
    };
    let mut tracker = OcSort::new(cfg).expect("valid config");
    let ours = mot::run_sequence(&mut tracker, &det);

    let g = by_frame(&golden);
    let o = by_frame(&ours);
    let last = g
        .keys()
        .chain(o.keys())
        .copied()
        .max()
        .unwrap_or(0)
        .max(det.num_frames());
    let empty = Vec::new();
    let mut mismatched_frames = 0;
    let mut report = String::new();
    for f in 1..=last {
        let gr = g.get(&f).unwrap_or(&empty);
        let or = o.get(&f).unwrap_or(&empty);
        let same = gr.len() == or.len() && gr.iter().zip(or).all(|(a, b)| rows_close(a, b));
        if !same {
            mismatched_frames += 1;
            if mismatched_frames == 1 {
                let mut gi: Vec<u64> = gr.iter().map(|r| r.id).collect();
                let mut oi: Vec<u64> = or.iter().map(|r| r.id).collect();
                gi.sort_unstable();
                oi.sort_unstable();
                let _ = writeln!(
                    report,
                    "{seq} use_byte={use_byte}: first mismatch at frame {f} ({})",
                    if gi == oi {
                        "same ids, different order or boxes"
                    } else {
                        "different id sets"
                    }
                );
                let missing: Vec<u64> = gi.iter().filter(|i| !oi.contains(i)).copied().collect();
                let extra: Vec<u64> = oi.iter().filter(|i| !gi.contains(i)).copied().collect();
                let _ = writeln!(
                    report,
                    "  ids only in golden: {missing:?}; only in ours: {extra:?}"
                );
                dump("golden", gr, or, &mut report);
                dump("ours", or, gr, &mut report);
            }
        }
    }
    assert!(
        mismatched_frames == 0,
        "{report}{mismatched_frames} of {last} frames differ (golden {} rows, ours {})",
        golden.len(),
        ours.len()
    );
    assert_eq!(golden.len(), ours.len());
}

#[test]
fn synth20_iou() {
    check("synth20", false);
}

#[test]
fn synth20_iou_byte() {
    check("synth20", true);
}

#[test]
fn synth200_iou() {
    check("synth200", false);
}

#[test]
fn synth200_iou_byte() {
    check("synth200", true);
}

#[test]
fn hard60_iou() {
    check("hard60", false);
}

#[test]
fn hard60_iou_byte() {
    check("hard60", true);
}
