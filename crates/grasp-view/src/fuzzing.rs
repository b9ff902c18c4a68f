//! The checks of the `timeline` fuzz target (`fuzz/` at the top of the repository), shared with
//! the stable-toolchain replay of its corpus
//! (`crates/grasp-test-support/tests/fuzz_corpus.rs`). Not a public API.

use crate::page::{page_data, write_page, PageInput};
use crate::timeline::{LaneEvent, Timeline, TimelineError};
use grasp_domain::{Report, REPORT_VERSION};
use std::collections::BTreeMap;

/// Reads `data` as a timeline file (`grasp learn --timeline`) and, when it reads, makes
/// the page of it. Panics when a check fails:
///
/// * an error of a line names a line of the input (`line N: ...`, N from 1 to the
///   lines read);
/// * a timeline that reads has its lanes and tracks in frame order, names only nodes,
///   classes and predicates it declared, and has the end record's action count;
/// * its page (the timeline with its actions set aside, against a report of none)
///   is made without error: lanes, tracks, an extent of non-negative width and height,
///   and a data element no text can close.
pub fn timeline(data: &[u8]) {
    let lines = data.split(|&b| b == b'\n').count() as u64;
    let mut t = match Timeline::read(data) {
        Ok(t) => t,
        Err(e) => {
            if let TimelineError::Io { line, .. } | TimelineError::Bad { line, .. } = &e {
                assert!((1..=lines).contains(line), "line {line} of {lines}: {e}");
                assert!(e.to_string().starts_with(&format!("line {line}: ")), "{e}");
            }
            return;
        }
    };
    assert_eq!(t.end.actions, t.actions.len() as u64);
    for (&(s, o, _), events) in &t.lanes {
        assert!(s != o);
        assert!(t.nodes.contains_key(&s) && t.nodes.contains_key(&o));
        assert!(events.windows(2).all(|w| w[0].0 <= w[1].0));
        for (_, e) in events {
            let w = match *e {
                LaneEvent::State(p, w) => {
                    assert!(p.is_none_or(|p| t.predicates.contains_key(&p)));
                    w
                }
                LaneEvent::Weight(w) => w,
            };
            assert!((0.0..=1.0).contains(&w), "{w}");
        }
    }
    for samples in t.tracks.values() {
        assert!(samples.windows(2).all(|w| w[0].0 <= w[1].0));
    }
    for (i, (&id, _)) in t.classes.iter().enumerate() {
        assert_eq!(id as usize, i, "class ids are dense");
    }
    for (i, (&id, _)) in t.predicates.iter().enumerate() {
        assert_eq!(id as usize, i, "predicate ids are dense");
    }
    // The page: the actions set aside, since the report has none to match them.
    t.actions.clear();
    t.end.actions = 0;
    let report = Report {
        version: REPORT_VERSION,
        domain: "fuzz".into(),
        actions: Vec::new(),
        schemas: Vec::new(),
        schema_support: Vec::new(),
        demonstrations: 1,
        conflicts: Vec::new(),
        objects: BTreeMap::new(),
        evidence: Vec::new(),
        mutex_groups: Vec::new(),
        extra: serde_json::Value::Null,
    };
    let input = PageInput {
        title: "fuzz <title>",
        report: &report,
        domain: None,
        problem: None,
        timeline: Some(&t),
        results: None,
    };
    let d = page_data(&input).expect("a timeline without actions fits an empty report");
    let extent = &d["timeline"]["extent"];
    for k in [2, 3] {
        let v = extent[k].as_i64().expect("an integer extent");
        assert!(v >= 0, "extent {extent}");
    }
    let mut page = Vec::new();
    write_page(&input, &mut page).expect("writing to memory");
    let page = String::from_utf8(page).expect("the page is UTF-8");
    let start = page.find(r#"id="grasp-data">"#).expect("the data element") + 16;
    let end = start + page[start..].find("</script>").expect("its end");
    assert!(
        !page[start..end].contains('<'),
        "the data can close its element"
    );
}
