//! `grasp track` end to end: the binary's output equals boxmot's on the golden
//! sequences, and bad lines are reported by number.

mod common;
use common::*;
use grasp_track::mot::parse_tracks;
use std::path::PathBuf;

fn golden(seq: &str, file: &str) -> PathBuf {
    workspace()
        .join("crates/grasp-track/tests/data")
        .join(seq)
        .join(file)
}

fn check(seq: &str, byte: bool) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tracks.txt");
    let mut args = vec![
        "track".to_string(),
        golden(seq, "det.txt").display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    if byte {
        args.push("--use-byte".into());
    }
    let o = grasp().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let got = parse_tracks(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let want = parse_tracks(
        &std::fs::read_to_string(golden(
            seq,
            if byte {
                "tracks_iou_byte.txt"
            } else {
                "tracks_iou.txt"
            },
        ))
        .unwrap(),
    )
    .unwrap();
    assert_eq!(got.len(), want.len(), "{seq}: row count");
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.frame, g.id), (w.frame, w.id), "{seq}");
        for (a, b) in [g.x, g.y, g.w, g.h].into_iter().zip([w.x, w.y, w.w, w.h]) {
            assert!(
                (a - b).abs() <= 0.01 + 1e-9,
                "{seq} frame {} id {}: {a} vs {b}",
                g.frame,
                g.id
            );
        }
    }
}

#[test]
fn synth20_matches_boxmot() {
    check("synth20", false);
}

#[test]
fn hard60_with_byte_matches_boxmot() {
    check("hard60", true);
}

#[test]
fn malformed_lines_are_reported_by_number() {
    let dir = tempfile::tempdir().unwrap();
    let det = dir.path().join("det.txt");
    std::fs::write(
        &det,
        "1,-1,10,10,20,20,0.9,-1,-1,-1\n2,-1,10,ten,20,20,0.9,-1,-1,-1\n",
    )
    .unwrap();
    let out = dir.path().join("tracks.txt");
    let o = run(&[
        "track",
        det.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("line 2"), "{e}");
    assert!(!out.exists());
}
