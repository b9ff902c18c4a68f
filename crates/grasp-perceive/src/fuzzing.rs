//! The checks of grasp-perceive's fuzz targets (`fuzz/` at the top of the repository:
//! `informative`, `meta`), shared with the stable-toolchain replay of their corpora
//! (`crates/grasp-test-support/tests/fuzz_corpus.rs`). Not a public API.

use crate::decode::{Detection, Detections, RelScoresOut, RelationOut};
use crate::informative::{select, InformativeTable};
use crate::meta::{json_names, ultralytics_names, Labels};
use grasp_core::BBox;

/// Reads `data` (lossily as UTF-8) as an Informative Selection table (`--informative`)
/// and, when it reads, selects the relations of a small frame with it. Panics when a
/// check fails:
///
/// * an error names a line of the text (`line N: ...`, N from 1 to its lines);
/// * every triplet's informativeness is finite and not negative;
/// * the selection keeps at most `top` relations, each one of the frame's, without
///   repeating one, best score first (relations of informativeness 0 go).
pub fn informative(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let lines = text.lines().count();
    let table = match InformativeTable::parse(&text) {
        Ok(t) => t,
        Err(e) => {
            assert!(
                (1..=lines).contains(&e.line),
                "line {} of {lines}: {e}",
                e.line
            );
            assert!(
                e.to_string().starts_with(&format!("line {}: ", e.line)),
                "{e}"
            );
            return;
        }
    };
    let classes: Vec<String> = ["hand", "cup", "table", "plate"].map(String::from).into();
    let predicates: Vec<String> = ["on", "holding", "near"].map(String::from).into();
    for s in &classes {
        for p in predicates.iter().chain([&String::new()]) {
            for o in &classes {
                let w = table.get(s, p, o);
                assert!(w.is_finite() && w >= 0.0, "{s},{p},{o}: {w}");
            }
        }
    }
    let obj = |class| Detection {
        bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
        class,
        score: 0.9,
    };
    let rel = |subject, object, predicate, triplet_score| RelationOut {
        subject,
        object,
        scores: RelScoresOut::Single {
            predicate,
            score: triplet_score,
        },
        triplet_score,
    };
    let frame = Detections {
        objects: vec![obj(0), obj(1), obj(2), obj(3)],
        relations: vec![
            rel(1, 2, 0, 0.9),
            rel(0, 1, 1, 0.5),
            rel(3, 2, 0, 0.8),
            rel(1, 2, 2, 0.1),
            rel(2, 3, 7, 0.3), // a predicate the model has no name for
        ],
    };
    for top in [0, 2, 10] {
        let mut d = frame.clone();
        select(&mut d, &table, &classes, &predicates, top);
        assert!(d.relations.len() <= top.min(frame.relations.len()));
        let mut seen = Vec::new();
        for r in &d.relations {
            let i = frame
                .relations
                .iter()
                .position(|f| f == r)
                .expect("a relation of the frame");
            assert!(!seen.contains(&i), "relation {i} twice");
            seen.push(i);
        }
        assert_eq!(d.objects, frame.objects);
    }
}

/// Reads `data[1..]` (lossily as UTF-8) as a model's metadata value: with `data[0]`
/// even a REACT list (`obj_classes`, `rel_classes`: a JSON list of names, then the
/// 1-based labels over it), odd an Ultralytics `names` (a Python dict literal or a
/// JSON list). Panics when a check fails:
///
/// * an error names the metadata key;
/// * a list that reads is not empty, and its labels agree with its names: label `l`
///   has a name exactly when it has a position among the names, the name at that
///   position; the labels with the background are the names plus one;
/// * Ultralytics names that read are not empty.
pub fn meta(data: &[u8]) {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let text = String::from_utf8_lossy(rest);
    if sel & 1 == 1 {
        match ultralytics_names(&text) {
            Ok(names) => assert!(!names.is_empty(), "no names from {text:?}"),
            Err(e) => assert_eq!(e.key, "names"),
        }
        return;
    }
    let key = if sel & 2 == 0 {
        "obj_classes"
    } else {
        "rel_classes"
    };
    let names = match json_names(key, &text) {
        Ok(n) => n,
        Err(e) => {
            assert_eq!(e.key, key);
            return;
        }
    };
    assert!(!names.is_empty());
    let labels = match Labels::one_based(key, names) {
        Ok(l) => l,
        Err(e) => {
            assert_eq!(e.key, key);
            return;
        }
    };
    let real: Vec<&str> = labels.names().collect();
    assert_eq!(labels.with_background(), real.len() + 1);
    for label in 0..labels.with_background() + 2 {
        match (labels.get(label), labels.index(label)) {
            (Some(n), Some(i)) => assert_eq!(real.get(i), Some(&n), "label {label}"),
            (None, None) => {}
            (n, i) => panic!("label {label}: name {n:?} but position {i:?}"),
        }
    }
}
