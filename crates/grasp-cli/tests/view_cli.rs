//! `grasp learn --timeline`, `grasp view` and `grasp demo --view` through the real
//! binary, and the page in a real browser: Debian's headless Chromium driven by
//! playwright-core (`scripts/setup-browser` installs both; a missing browser or node
//! is a failure, not a skip).

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The browser check script and the node that runs it ($GRASP_NODE, else `node`).
fn browser_check() -> (PathBuf, PathBuf) {
    let script = workspace().join("crates/grasp-view/browser/check.mjs");
    let modules = workspace().join("crates/grasp-view/browser/node_modules/playwright-core");
    assert!(
        modules.exists(),
        "{} missing: run scripts/setup-browser",
        modules.display()
    );
    let node = std::env::var_os("GRASP_NODE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("node"));
    (node, script)
}

#[test]
fn the_demo_page_in_headless_chromium() {
    if !grasp_test_support::tools_wanted(
        "node, playwright-core and Chromium (scripts/setup-browser)",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = run(&[
        "demo",
        "--view",
        "--actions",
        "3",
        "--seed",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["view.html", "timeline.jsonl", "results.json", "report.json"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let page = text(&out.join("view.html"));
    // Self-contained: no script, style or image from elsewhere.
    for bad in [
        "<script src",
        "<link rel=\"stylesheet\"",
        "http://",
        "https://",
    ] {
        let hits: Vec<_> = page
            .match_indices(bad)
            .map(|(i, _)| &page[i..(i + 60).min(page.len())])
            .collect();
        // The SVG namespace is a name, not a request.
        let hits: Vec<_> = hits
            .into_iter()
            .filter(|h| !h.starts_with("http://www.w3.org/2000/svg"))
            .collect();
        assert!(hits.is_empty(), "{bad}: {hits:?}");
    }
    let (node, script) = browser_check();
    let shot = out.join("shot.png");
    let o = Command::new(&node)
        .arg(&script)
        .args(["--page", out.join("view.html").to_str().unwrap()])
        .args(["--report", out.join("report.json").to_str().unwrap()])
        .args(["--results", out.join("results.json").to_str().unwrap()])
        .args(["--screenshot", shot.to_str().unwrap()])
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (run scripts/setup-browser)", node.display()));
    assert!(
        o.status.success(),
        "the browser check failed:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(&o)
    );
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let report: serde_json::Value = serde_json::from_str(&text(&out.join("report.json"))).unwrap();
    assert_eq!(
        summary["marks"].as_u64(),
        Some(report["actions"].as_array().unwrap().len() as u64)
    );
    assert!(summary["lanes"].as_u64().unwrap() > 0);
    let png = std::fs::read(&shot).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000);
}

/// A small stream: a hand moves a cup from a table to a shelf.
fn stream(dir: &Path) -> PathBuf {
    let mut s = String::from(r#"{"header": {"fps": 30, "agent_classes": ["hand"]}}"#);
    s.push('\n');
    for k in 0..150 {
        let held = (40..80).contains(&k);
        let y = if k < 60 { 300 } else { 50 };
        s.push_str(&format!(
            r#"{{"frame": {k}, "objects": [{{"id": 1, "label": "hand", "box": [{}, 100, {}, 140], "score": 0.9}}, {{"id": 2, "label": "cup", "box": [100, {y}, 120, {}], "score": 0.9}}, {{"id": 3, "label": "table", "box": [50, 330, 400, 360], "score": 0.9}}, {{"id": 4, "label": "shelf", "box": [50, 80, 400, 90], "score": 0.9}}], "relations": ["#,
            10 + k,
            40 + k,
            y + 20
        ));
        if held {
            s.push_str(r#"{"subject": 1, "object": 2, "predicate": "holding", "score": 0.8}"#);
        } else {
            let on = if k < 60 { 3 } else { 4 };
            s.push_str(&format!(
                r#"{{"subject": 2, "object": {on}, "predicate": "on", "score": 0.8}}"#
            ));
        }
        s.push_str("]}\n");
    }
    let p = dir.join("cup.jsonl");
    std::fs::write(&p, s).unwrap();
    p
}

#[test]
fn learn_timeline_then_view() {
    let dir = tempfile::tempdir().unwrap();
    let input = stream(dir.path());
    let out = dir.path().join("out");
    let o = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--timeline",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let tl = text(&out.join("timeline.jsonl"));
    assert!(
        tl.starts_with(r#"{"timeline":{"version":1"#),
        "{}",
        &tl[..80]
    );
    assert!(tl.trim_end().ends_with(r#""actions":1}}"#), "{tl}");
    // No temporary left beside the outputs.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains("partial")), "{names:?}");

    let o = run(&["view", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = text(&out.join("view.html"));
    let report: serde_json::Value = serde_json::from_str(&text(&out.join("report.json"))).unwrap();
    let schema = report["schemas"][0].as_str().unwrap();
    assert!(
        page.contains(&format!(r#"data-schema="{schema}""#)),
        "{schema}"
    );
    assert!(page.contains("\"lanes\":["));
    // The data element cannot be closed by the data.
    let data_start = page.find(r#"id="grasp-data">"#).unwrap();
    let data_end = page[data_start..].find("</script>").unwrap();
    assert!(!page[data_start + 16..data_start + data_end].contains('<'));

    // --out elsewhere; the report alone (no timeline) still gives a page.
    std::fs::remove_file(out.join("timeline.jsonl")).unwrap();
    let other = dir.path().join("p.html");
    let o = run(&[
        "view",
        out.to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(text(&other).contains("\"actions\":[{"));
}

#[test]
fn bad_folders_and_timelines_stop_with_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["view", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("report.json"), "{}", stderr(&o));

    let input = stream(dir.path());
    let out = dir.path().join("out");
    let o = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--timeline",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let tl = out.join("timeline.jsonl");
    let good = text(&tl);
    // Cut before the end record.
    let cut: String = good
        .lines()
        .take(good.lines().count() - 1)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&tl, &cut).unwrap();
    let o = run(&["view", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("timeline.jsonl: no end record"),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("view.html").exists());
    // A record that is not one, on line 3.
    let mut lines: Vec<&str> = good.lines().collect();
    lines[2] = r#"{"s": "x"}"#;
    std::fs::write(&tl, lines.join("\n") + "\n").unwrap();
    let o = run(&["view", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("timeline.jsonl: line 3: not a timeline record"),
        "{}",
        stderr(&o)
    );
    // A timeline of another run.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let o = run(&[
        "demo",
        "--learn-only",
        "--actions",
        "2",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(&tl, &good).unwrap();
    let o = run(&[
        "view",
        other.to_str().unwrap(),
        "--timeline",
        tl.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not of the same run"), "{}", stderr(&o));
}

#[test]
fn a_failed_learn_leaves_no_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("bad.jsonl");
    std::fs::write(
        &input,
        "{\"frame\": 0, \"objects\": [{\"id\": 1, \"label\": \"hand\", \"box\": [0, 0, 10, 10], \"score\": 0.9}]}\n{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"hand\", \"box\": [10, 0, 0, 10], \"score\": 0.9}]}\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--timeline",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let left: Vec<_> = std::fs::read_dir(&out)
        .map(|d| d.map(|e| e.unwrap().file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
}

/// Issue 25 row 13: boxes of ±1e300 are accepted by `grasp learn`; with `--timeline`
/// the recorder's move test overflowed (a panic in debug builds) and the page's extent
/// wrapped to `[i64::MIN, i64::MIN, -1, -1]`. Now both saturate.
#[test]
fn boxes_far_out_give_a_saturated_extent() {
    let dir = tempfile::tempdir().unwrap();
    let input = stream(dir.path());
    // A crate far out to the top left, then far out to the bottom right.
    let text_in = text(&input);
    let mut s = String::new();
    for (k, line) in text_in.lines().enumerate() {
        if k == 0 {
            s.push_str(line);
        } else {
            let b = if k < 75 {
                "[-1e300, -1e300, -1e299, -1e299]"
            } else {
                "[1e299, 1e299, 1e300, 1e300]"
            };
            s.push_str(&line.replacen(
                r#""objects": ["#,
                &format!(
                    r#""objects": [{{"id": 9, "label": "crate", "box": {b}, "score": 0.9}}, "#
                ),
                1,
            ));
        }
        s.push('\n');
    }
    std::fs::write(&input, &s).unwrap();
    let out = dir.path().join("out");
    let o = run(&[
        "learn",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--timeline",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["view", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = text(&out.join("view.html"));
    let start = page.find(r#"id="grasp-data">"#).unwrap() + r#"id="grasp-data">"#.len();
    let end = start + page[start..].find("</script>").unwrap();
    let data: serde_json::Value = serde_json::from_str(&page[start..end]).unwrap();
    let extent: Vec<i64> = data["timeline"]["extent"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    assert_eq!(extent, [i64::MIN, i64::MIN, i64::MAX, i64::MAX]);
}

/// `results.json` is a versioned record: `grasp demo --view` writes its version and
/// `grasp view` refuses another version, or none, with exit 2 naming the file.
#[test]
fn results_of_another_version_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = run(&[
        "demo",
        "--view",
        "--actions",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let path = out.join("results.json");
    let good: serde_json::Value = serde_json::from_str(&text(&path)).unwrap();
    assert_eq!(good["version"], 1, "{good}");
    let o = run(&["view", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));

    let mut other = good.clone();
    other["version"] = 7.into();
    std::fs::write(&path, other.to_string()).unwrap();
    let o = run(&["view", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o)
            .contains("results.json: version 7 is not supported (this grasp reads version 1)"),
        "{}",
        stderr(&o)
    );

    let mut none = good;
    none.as_object_mut().unwrap().remove("version");
    std::fs::write(&path, none.to_string()).unwrap();
    let o = run(&["view", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("results.json: no \"version\": not a result written by grasp run"),
        "{}",
        stderr(&o)
    );
}

/// The text of the PNG `tEXt` chunk with this keyword.
fn png_text(png: &[u8], keyword: &str) -> Option<String> {
    let mut at = 8;
    while at + 8 <= png.len() {
        let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
        let kind = &png[at + 4..at + 8];
        let data = png.get(at + 8..at + 8 + len)?;
        if kind == b"tEXt" {
            if let Some(rest) = data.strip_prefix(keyword.as_bytes()) {
                if let Some(text) = rest.strip_prefix(b"\0") {
                    return Some(String::from_utf8_lossy(text).into_owned());
                }
            }
        }
        at += 12 + len;
    }
    None
}

/// docs/view.png is the demo of today's code: scripts/docs-view-png keeps the demo's
/// domain in the picture, and it must be the domain `grasp demo` learns now.
#[test]
fn the_guides_picture_shows_the_domain_the_demo_learns_today() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let png = std::fs::read(root.join("docs/view.png")).unwrap();
    let pictured = png_text(&png, "grasp-demo-domain")
        .expect("docs/view.png has no grasp-demo-domain text chunk: run scripts/docs-view-png");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = run(&["demo", "--learn-only", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        pictured == text(&out.join("domain.pddl")),
        "docs/view.png shows another domain than the demo learns today: run scripts/docs-view-png"
    );
}
