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

// Hostile-input regressions (each failed before its fix).

fn track_bytes(bytes: &[u8], extra: &[&str]) -> std::process::Output {
    let dir = tempfile::tempdir().unwrap();
    let det = dir.path().join("det.txt");
    std::fs::write(&det, bytes).unwrap();
    let mut args = vec!["track", det.to_str().unwrap(), "--out", "-"];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn a_huge_frame_number_costs_memory_by_detections() {
    let t = std::time::Instant::now();
    let o = track_bytes(
        b"1,-1,10,10,20,20,0.9\n2,-1,10,10,20,20,0.9\n4000000000,-1,10,10,20,20,0.9\n",
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 2);
    assert!(t.elapsed().as_secs() < 20, "{:?}", t.elapsed());
}

#[test]
fn size_like_parameters_out_of_range_exit_2() {
    for (flag, v, bound) in [
        ("--delta-t", "4000000000", "1000"),
        ("--max-age", "4000000000", "10000"),
        ("--min-hits", "4000000000", "10000"),
    ] {
        let o = track_bytes(b"1,-1,10,10,20,20,0.9\n", &[flag, v]);
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", text(&o));
        let e = String::from_utf8_lossy(&o.stderr);
        let field = flag.trim_start_matches("--").replace('-', "_");
        assert!(e.contains(&field) && e.contains(bound), "{e}");
    }
}

#[test]
fn a_missing_file_exits_2_with_its_path() {
    let o = run(&["track", "/nonexistent/det.txt", "--out", "-"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("/nonexistent/det.txt"), "{}", text(&o));
}

#[test]
fn non_utf8_names_the_line_and_a_bom_is_skipped() {
    let o = track_bytes(b"\xEF\xBB\xBF1,-1,10,10,20,20,0.9\n", &[]);
    assert!(o.status.success(), "{}", text(&o));
    let o = track_bytes(b"1,-1,10,10,20,20,0.9\n2,-1,1\xff,10,20,20,0.9\n", &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("line 2") && e.contains("UTF-8"), "{e}");
}

#[test]
fn detections_per_frame_are_capped() {
    let line = b"7,-1,10,10,20,20,0.9\n";
    let o = track_bytes(&line.repeat(4097), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("line 4097: frame 7") && e.contains("cap of 4096"),
        "{e}"
    );
}

#[test]
fn a_line_longer_than_the_cap_names_the_line() {
    let mut bytes = b"1,-1,10,10,20,20,0.9\n".to_vec();
    bytes.resize(bytes.len() + (64 << 20) + 1, b'1');
    let o = track_bytes(&bytes, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("line 2: longer than the cap of 67108864 bytes"),
        "{e}"
    );
}
