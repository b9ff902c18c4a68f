use super::*;
use crate::model::{BBox, RelScores};
use std::io::Read as _;

fn read(text: &str) -> Result<(Vec<Frame>, Vocab), InputError> {
    read_opts(text, ReaderOptions::default())
}

fn read_opts(text: &str, opts: ReaderOptions) -> Result<(Vec<Frame>, Vocab), InputError> {
    let mut r = FrameReader::new(text.as_bytes(), opts);
    let frames = r.by_ref().collect::<Result<Vec<_>, _>>()?;
    Ok((frames, r.vocab().clone()))
}

fn err(text: &str) -> String {
    read(text).unwrap_err().to_string()
}

const DESIGN_EXAMPLE: &str = r#"{"header": {"source": "react", "fps": 30, "classes": ["person", "hand", "cup"], "predicates": ["on", "holding", "next to"], "agent_classes": ["person", "hand"]}}
{"frame": 0, "t": 0.0, "objects": [{"id": 1, "label": "hand", "box": [10, 20, 60, 80], "score": 0.91}, {"id": 2, "label": "cup", "box": [100, 120, 140, 180], "score": 0.88}], "relations": [{"subject": 1, "object": 2, "predicate": "holding", "score": 0.74}]}
"#;

#[test]
fn reads_the_design_example() {
    let mut r = FrameReader::new(DESIGN_EXAMPLE.as_bytes(), ReaderOptions::default());
    let f = r.next().unwrap().unwrap();
    assert!(r.next().is_none());
    assert_eq!(r.header().fps, Some(30.0));
    assert_eq!(
        r.header().agent_classes.as_deref(),
        Some(&["person".to_string(), "hand".to_string()][..])
    );
    assert_eq!(r.format(), Some(Format::Native));
    assert_eq!(r.has_ids(), Some(true));
    assert_eq!(f.index, 0);
    assert_eq!(f.objects.len(), 2);
    assert_eq!(f.objects[0].id, Some(1));
    assert_eq!(r.vocab().class_name(f.objects[1].class), "cup");
    assert_eq!(f.objects[1].bbox, BBox::new(100.0, 120.0, 140.0, 180.0));
    assert_eq!(f.relations.len(), 1);
    assert_eq!((f.relations[0].subject, f.relations[0].object), (0, 1));
    match &f.relations[0].scores {
        RelScores::Single {
            predicate,
            score,
            layer,
        } => {
            assert_eq!(r.vocab().predicate_name(*predicate), "holding");
            assert_eq!(*score, 0.74);
            assert_eq!(*layer, None);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn time_defaults_to_frame_over_fps() {
    let (f, _) = read("{\"header\": {\"fps\": 10}}\n{\"frame\": 5, \"objects\": []}\n").unwrap();
    assert_eq!(f[0].t, 0.5);
    let (f, _) = read("{\"frame\": 60}\n").unwrap();
    assert_eq!(f[0].t, 2.0);
}

#[test]
fn distributions_as_object_or_header_aligned_array() {
    let text = r#"{"header": {"predicates": ["on", "holding"]}}
{"frame": 0, "objects": [{"label": "hand", "box": [0,0,1,1]}, {"label": "cup", "box": [0,0,2,2]}], "relations": [{"subject": 0, "object": 1, "scores": [0.2, 0.7]}, {"subject": 1, "object": 0, "scores": {"on": 0.9, "near": 0.1}}]}
"#;
    let (f, v) = read(text).unwrap();
    let RelScores::Dist(d) = &f[0].relations[0].scores else {
        panic!()
    };
    assert_eq!(
        d.iter()
            .map(|(p, s)| (v.predicate_name(p), s))
            .collect::<Vec<_>>(),
        [("on", 0.2), ("holding", 0.7)]
    );
    let RelScores::Dist(d) = &f[0].relations[1].scores else {
        panic!()
    };
    assert_eq!(d.len(), 2);
    assert_eq!(f[0].objects[0].id, None);
    assert_eq!(f[0].objects[0].score, 1.0);
}

#[test]
fn bad_inputs_name_the_line_frame_and_field() {
    let cases = [
        ("{\"frame\": 12, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [5, 0, 1, 1]}]}", "line 1 (frame 12), objects[0].box: x2 < x1"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 5, 1, 1]}]}", "objects[0].box: y2 < y1"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1]}]}", "objects[0].box: expected [x1, y1, x2, y2]"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, null]}]}", "objects[0].box[3]: null"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, \"NaN\"]}]}", "objects[0].box[3]: \"NaN\" is not a finite number"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1], \"score\": 1.5}]}", "objects[0].score: score 1.5 outside [0, 1]"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"box\": [0, 0, 1, 1]}]}", "objects[0].label: missing"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}, {\"id\": 1, \"label\": \"b\", \"box\": [0, 0, 1, 1]}]}", "objects[1].id: duplicate id 1"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}, {\"label\": \"b\", \"box\": [0, 0, 1, 1]}]}", "objects[].id: 1 objects have an id and 1 have none"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}], \"relations\": [{\"subject\": 1, \"object\": 7, \"predicate\": \"on\"}]}", "relations[0].object: no object with id 7"),
        ("{\"frame\": 1, \"objects\": [{\"label\": \"a\", \"box\": [0, 0, 1, 1]}], \"relations\": [{\"subject\": 0, \"object\": 3, \"predicate\": \"on\"}]}", "relations[0].object: object position 3 out of range"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}, {\"id\": 2, \"label\": \"b\", \"box\": [0, 0, 1, 1]}], \"relations\": [{\"subject\": 1, \"object\": 2}]}", "relations[0].predicate: missing"),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}, {\"id\": 2, \"label\": \"b\", \"box\": [0, 0, 1, 1]}], \"relations\": [{\"subject\": 1, \"object\": 2, \"scores\": [0.5]}]}", "needs the header's \"predicates\""),
        ("{\"frame\": 1, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}, {\"id\": 2, \"label\": \"b\", \"box\": [0, 0, 1, 1]}], \"relations\": [{\"subject\": 1, \"object\": 2, \"predicate\": \"on\", \"layer\": \"spatial\"}]}", "relations[0].layer: unknown layer"),
        ("{\"frame\": 2}\n{\"frame\": 2}", "line 2 (frame 2), frame: frame 2 comes after frame 2"),
        ("{\"frame\": -1}", "line 1, frame: expected a non-negative integer"),
        ("{\"objects\": []}", "line 1, frame: missing"),
        ("{\"frame\": 1, \"t\": \"x\"}", "line 1 (frame 1), t: expected a number"),
        ("{\"frame\": 1}\n{\"frame\": 2, \"objects\": [{\"label\": \"a\", \"box\": [0, 0, 1, 1}", "line 2: not valid JSON"),
        ("[1, 2]", "line 1, line: expected a JSON object"),
        ("{\"frame\": 1}\n{\"header\": {}}", "line 2, header: a header must be the first line"),
        ("{\"header\": {\"fps\": 0}}", "header.fps: 0 is not a positive rate"),
    ];
    for (text, want) in cases {
        let got = err(text);
        assert!(
            got.contains(want),
            "input {text}\n  got:  {got}\n  want: {want}"
        );
    }
}

#[test]
fn ids_must_stay_present_or_absent_across_frames() {
    let text = "{\"frame\": 0, \"objects\": [{\"id\": 1, \"label\": \"a\", \"box\": [0, 0, 1, 1]}]}\n{\"frame\": 1, \"objects\": [{\"label\": \"a\", \"box\": [0, 0, 1, 1]}]}\n";
    assert!(err(text).contains(
        "line 2 (frame 1), objects[].id: objects have no id, but earlier frames have ids"
    ));
}

#[test]
fn unknown_fields_are_ignored() {
    let (f, _) = read("{\"frame\": 0, \"camera\": \"left\", \"objects\": [{\"id\": 3, \"label\": \"a\", \"box\": [0, 0, 1, 1], \"mask\": [1]}]}\n").unwrap();
    assert_eq!(f[0].objects[0].id, Some(3));
}

#[test]
fn lenient_reader_drops_and_counts() {
    let text = r#"{"frame": 0, "objects": [{"label": "a", "box": [0, 0, 1, 1]}, {"label": "b", "box": [5, 0, 1, 1]}, {"label": "c", "box": [0, 0, 2, 2]}], "relations": [{"subject": 0, "object": 2, "predicate": "on"}, {"subject": 0, "object": 1, "predicate": "on"}]}
{"frame": 0}
{"frame": 3}
"#;
    let mut r = FrameReader::new(
        text.as_bytes(),
        ReaderOptions {
            lenient: true,
            ..Default::default()
        },
    );
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].objects.len(), 2);
    // relation 0 -> 2 now points at position 1 (object 1 was dropped)
    assert_eq!(frames[0].relations.len(), 1);
    assert_eq!(
        (
            frames[0].relations[0].subject,
            frames[0].relations[0].object
        ),
        (0, 1)
    );
    let d = r.dropped();
    assert_eq!(d.counts["objects"], 1);
    assert_eq!(d.counts["relations"], 1);
    assert_eq!(d.counts["out-of-order frames"], 1);
    assert_eq!(d.total(), 3);
}

#[test]
fn react_torch_dump_with_background_column() {
    let text = r#"{"header": {"classes": ["hand", "cup", "table"], "predicates": ["on", "holding"]}}
{"boxes": [[0, 0, 10, 10], [5, 5, 20, 20]], "pred_labels": [1, 2], "pred_scores": [0.9, 0.8], "rel_pair_idxs": [[0, 1], [1, 0]], "pred_rel_scores": [[0.5, 0.1, 0.4], [0.2, 0.7, 0.1]]}
{"boxes": [], "pred_labels": [], "pred_scores": [], "rel_pair_idxs": [], "pred_rel_scores": []}
"#;
    let mut r = FrameReader::new(text.as_bytes(), ReaderOptions::default());
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(r.format(), Some(Format::ReactTorch));
    assert_eq!(frames.len(), 2);
    assert_eq!((frames[0].index, frames[1].index), (0, 1));
    let v = r.vocab();
    assert_eq!(v.class_name(frames[0].objects[0].class), "hand");
    assert_eq!(v.class_name(frames[0].objects[1].class), "cup");
    let RelScores::Dist(d) = &frames[0].relations[0].scores else {
        panic!()
    };
    let named: Vec<_> = d.iter().map(|(p, s)| (v.predicate_name(p), s)).collect();
    assert_eq!(named, [("on", 0.1), ("holding", 0.4)]);
}

#[test]
fn react_torch_class_list_with_background_is_indexed_directly() {
    let text = r#"{"ind_to_classes": ["__background__", "hand", "cup"], "ind_to_predicates": ["__background__", "on"], "boxes": [[0, 0, 1, 1]], "pred_labels": [2], "pred_scores": [0.5], "rel_pair_idxs": [], "pred_rel_scores": []}"#;
    let (f, v) = read(text).unwrap();
    assert_eq!(v.class_name(f[0].objects[0].class), "cup");
}

#[test]
fn react_torch_errors() {
    let head = r#"{"header": {"classes": ["hand", "cup"], "predicates": ["on", "holding"]}}"#;
    let cases = [
        (
            r#"{"boxes": [[0, 0, 1, 1]], "pred_labels": [3], "pred_scores": [0.5]}"#,
            "pred_labels[0]: label 3 names no class",
        ),
        (
            r#"{"boxes": [[0, 0, 1, 1]], "pred_labels": [1, 2], "pred_scores": [0.5]}"#,
            "1 boxes, 2 labels",
        ),
        (
            r#"{"boxes": [[0, 0, 1, 1], [0, 0, 1, 1]], "pred_labels": [1, 2], "pred_scores": [0.5, 0.5], "rel_pair_idxs": [[0, 1]], "pred_rel_scores": [[0.1, 0.9]]}"#,
            "pred_rel_scores[0]: 2 columns, expected 3",
        ),
        (
            r#"{"boxes": [[0, 0, 1, 1]], "pred_labels": [1], "pred_scores": [0.5], "rel_pair_idxs": [[0, 4]], "pred_rel_scores": [[0.1, 0.4, 0.5]]}"#,
            "rel_pair_idxs[0][1]: box 4 out of range",
        ),
    ];
    for (line, want) in cases {
        let got = err(&format!("{head}\n{line}\n"));
        assert!(got.contains(want), "got {got}, want {want}");
        assert!(got.starts_with("line 2 (frame 0)"), "{got}");
    }
}

#[test]
fn react_onnx_dump_and_letterbox() {
    let text = r#"{"header": {"classes": ["hand", "cup"], "predicates": ["on", "holding"], "image_size": [1280, 640]}}
{"boxes": [[0, 160, 640, 480, 1, 0.9], [320, 160, 640, 320, 2, 0.8]], "rels": [[0, 1, 2, 0.6, 0.7]]}
"#;
    let mut r = FrameReader::new(text.as_bytes(), ReaderOptions::default());
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(r.format(), Some(Format::ReactOnnx));
    // scale 0.5, padding (0, 160)
    assert_eq!(
        frames[0].objects[0].bbox,
        BBox::new(0.0, 0.0, 1280.0, 640.0)
    );
    assert_eq!(
        frames[0].objects[1].bbox,
        BBox::new(640.0, 0.0, 1280.0, 320.0)
    );
    match &frames[0].relations[0].scores {
        RelScores::Single {
            predicate, score, ..
        } => {
            assert_eq!(r.vocab().predicate_name(*predicate), "holding");
            assert_eq!(*score, 0.7);
        }
        other => panic!("{other:?}"),
    }
}

/// Mutation smoke test (a poor man's fuzzer that runs in every `cargo test`):
/// thousands of corrupted variants of valid inputs must never panic, and every
/// error must say where it is.
#[test]
fn corrupted_inputs_never_panic() {
    let seeds = [
        DESIGN_EXAMPLE.to_string(),
        r#"{"header": {"classes": ["hand", "cup", "table"], "predicates": ["on", "holding"]}}
{"boxes": [[0, 0, 10, 10], [5, 5, 20, 20]], "pred_labels": [1, 2], "pred_scores": [0.9, 0.8], "rel_pair_idxs": [[0, 1], [1, 0]], "pred_rel_scores": [[0.5, 0.1, 0.4], [0.2, 0.7, 0.1]]}
"#
        .to_string(),
        r#"{"header": {"classes": ["hand", "cup"], "predicates": ["on", "holding"], "image_size": [1280, 640]}}
{"boxes": [[0, 160, 640, 480, 1, 0.9], [320, 160, 640, 320, 2, 0.8]], "rels": [[0, 1, 2, 0.6, 0.7]]}
"#
        .to_string(),
        r#"{"header": {"predicates": ["on", "holding"]}}
{"frame": 0, "objects": [{"label": "hand", "box": [0,0,1,1]}, {"label": "cup", "box": [0,0,2,2]}], "relations": [{"subject": 0, "object": 1, "scores": [0.2, 0.7]}]}
{"frame": 1, "objects": [{"label": "hand", "box": [0,0,1,1]}], "relations": []}
"#
        .to_string(),
    ];
    let inserts: [&[u8]; 12] = [
        b"-1",
        b"1e999",
        b"NaN",
        b"null",
        b"\"x\"",
        b"[]",
        b"{}",
        b",",
        b"]",
        b"\xff",
        b"99999999999999999999",
        b"\n",
    ];
    let mut state = 0x2545F4914F6CDD1Du64;
    let mut rand = |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    let mut errors = 0;
    for i in 0..6000 {
        let mut bytes = seeds[i % seeds.len()].clone().into_bytes();
        for _ in 0..1 + rand(3) {
            if bytes.is_empty() {
                break;
            }
            let at = rand(bytes.len());
            match rand(4) {
                0 => bytes[at] = rand(256) as u8,
                1 => {
                    bytes.remove(at);
                }
                2 => {
                    let ins = inserts[rand(inserts.len())];
                    bytes.splice(at..at, ins.iter().copied());
                }
                _ => bytes.truncate(at),
            }
        }
        for lenient in [false, true] {
            let mut r = FrameReader::new(
                &bytes[..],
                ReaderOptions {
                    lenient,
                    ..Default::default()
                },
            );
            for f in r.by_ref() {
                if let Err(e) = f {
                    errors += 1;
                    let msg = e.to_string();
                    assert!(
                        msg.contains("line") || msg.starts_with("reading input"),
                        "{msg}"
                    );
                }
            }
        }
    }
    assert!(
        errors > 1000,
        "the mutations should break most inputs ({errors} errors)"
    );
}

// Hostile-input regressions (each failed before its fix).

fn lenient() -> ReaderOptions {
    ReaderOptions {
        lenient: true,
        ..Default::default()
    }
}

#[test]
fn react_torch_dump_with_a_frame_key_is_read_as_react() {
    let text = r#"{"header": {"classes": ["hand", "cup"], "predicates": ["on", "holding"]}}
{"frame": 0, "boxes": [[0, 0, 10, 10], [5, 5, 20, 20]], "pred_labels": [1, 2], "pred_scores": [0.9, 0.8], "rel_pair_idxs": [[0, 1]], "pred_rel_scores": [[0.5, 0.1, 0.4]]}
{"frame": 1, "boxes": [[0, 0, 10, 10]], "pred_labels": [1], "pred_scores": [0.9], "rel_pair_idxs": [], "pred_rel_scores": []}
"#;
    let mut r = FrameReader::new(text.as_bytes(), ReaderOptions::default());
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(r.format(), Some(Format::ReactTorch));
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].objects.len(), 2);
    assert_eq!(frames[0].relations.len(), 1);
    assert_eq!(frames[1].index, 1);
}

#[test]
fn a_native_frame_without_objects_but_with_react_keys_is_an_error() {
    let forced = ReaderOptions {
        format: Some(Format::Native),
        ..Default::default()
    };
    let got = read_opts(
        r#"{"frame": 0, "boxes": [[0, 0, 1, 1]], "pred_labels": [1]}"#,
        forced,
    )
    .unwrap_err()
    .to_string();
    assert!(got.starts_with("line 1 (frame 0), objects:"), "{got}");
    assert!(got.contains("boxes"), "{got}");
    let got = err("{\"frame\": 0, \"objects\": []}\n{\"frame\": 1, \"rels\": []}\n");
    assert!(got.starts_with("line 2 (frame 1), objects:"), "{got}");
    assert!(got.contains("rels"), "{got}");
}

#[test]
fn decreasing_time_is_an_error_or_a_counted_drop() {
    let text =
        "{\"frame\": 0, \"t\": 1.0}\n{\"frame\": 1, \"t\": 0.5}\n{\"frame\": 2, \"t\": 2.0}\n";
    let got = err(text);
    assert!(got.starts_with("line 2 (frame 1), t:"), "{got}");
    let mut r = FrameReader::new(text.as_bytes(), lenient());
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.iter().map(|f| f.index).collect::<Vec<_>>(), [0, 2]);
    assert_eq!(r.dropped().counts["frames with decreasing t"], 1);
    // Equal times are accepted.
    assert!(read("{\"frame\": 0, \"t\": 1.0}\n{\"frame\": 1, \"t\": 1.0}\n").is_ok());
}

#[test]
fn non_utf8_input_names_the_line() {
    let text = b"{\"frame\": 0}\n{\"frame\": 1, \"x\": \"\xff\"}\n";
    let mut r = FrameReader::new(&text[..], ReaderOptions::default());
    assert!(r.next().unwrap().is_ok());
    let got = r.next().unwrap().unwrap_err().to_string();
    assert!(got.starts_with("line 2"), "{got}");
    assert!(got.contains("UTF-8"), "{got}");
}

#[test]
fn a_utf8_byte_order_mark_is_skipped() {
    let (f, _) = read("\u{feff}{\"header\": {\"fps\": 10}}\n{\"frame\": 5}\n").unwrap();
    assert_eq!(f[0].t, 0.5);
    let (f, _) = read("\u{feff}{\"frame\": 3}\n").unwrap();
    assert_eq!(f[0].index, 3);
}

#[test]
fn lenient_drops_a_truncated_last_line() {
    let text = "{\"frame\": 0}\n{\"frame\": 1, \"objects\": [{\"label\": \"a\", \"bo";
    assert!(err(text).starts_with("line 2"));
    let mut r = FrameReader::new(text.as_bytes(), lenient());
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(r.dropped().counts["truncated last line"], 1);
    // A bad line that ends with a newline is not truncated: still an error.
    let text = "{\"frame\": 0}\n{\"frame\": 1, \"objects\": [\n{\"frame\": 2}\n";
    let mut r = FrameReader::new(text.as_bytes(), lenient());
    assert!(r.by_ref().any(|f| f.is_err()));
}

#[test]
fn a_line_longer_than_the_cap_is_an_error_without_reading_it_all() {
    assert_eq!(MAX_LINE_BYTES, 64 << 20);
    let opts = ReaderOptions {
        max_line_bytes: 1000,
        ..Default::default()
    };
    // An endless line: the reader must stop at the cap.
    let input = std::io::BufReader::new(
        std::io::Cursor::new(b"{\"frame\": 0}\n".to_vec()).chain(std::io::repeat(b' ')),
    );
    let mut r = FrameReader::new(input, opts.clone());
    assert!(r.next().unwrap().is_ok());
    let got = r.next().unwrap().unwrap_err().to_string();
    assert!(got.starts_with("line 2"), "{got}");
    assert!(got.contains("1000 bytes"), "{got}");
    // At the cap exactly, a line is read.
    let line = format!("{{\"frame\": 0{}}}\n", " ".repeat(1000 - 12));
    assert_eq!(line.len(), 1001);
    assert!(read_opts(&line, opts).is_ok());
}

#[test]
fn detections_per_frame_are_capped() {
    assert_eq!(MAX_OBJECTS_PER_FRAME, 4096);
    let opts = |lenient| ReaderOptions {
        max_objects: 3,
        lenient,
        ..Default::default()
    };
    let text = r#"{"frame": 7, "objects": [{"label": "a", "box": [0,0,1,1], "score": 0.5}, {"label": "b", "box": [0,0,1,1], "score": 0.9}, {"label": "c", "box": [0,0,1,1], "score": 0.2}, {"label": "d", "box": [0,0,1,1], "score": 0.7}], "relations": [{"subject": 1, "object": 3, "predicate": "on"}, {"subject": 2, "object": 0, "predicate": "on"}]}"#;
    let got = read_opts(text, opts(false)).unwrap_err().to_string();
    assert!(got.starts_with("line 1 (frame 7), objects:"), "{got}");
    assert!(
        got.contains("4 objects") && got.contains("cap of 3"),
        "{got}"
    );
    // Lenient: the lowest score goes, with the relations that name it.
    let mut r = FrameReader::new(text.as_bytes(), opts(true));
    let f = r.next().unwrap().unwrap();
    let scores: Vec<f64> = f.objects.iter().map(|o| o.score).collect();
    assert_eq!(scores, [0.5, 0.9, 0.7]);
    assert_eq!(f.relations.len(), 1);
    assert_eq!((f.relations[0].subject, f.relations[0].object), (1, 2));
    assert_eq!(r.dropped().counts["objects over the per-frame cap"], 1);
    // REACT dumps too.
    let torch = r#"{"classes": ["a"], "boxes": [[0,0,1,1],[0,0,1,1],[0,0,1,1],[0,0,1,1]], "pred_labels": [1,1,1,1], "pred_scores": [0.1,0.2,0.3,0.4]}"#;
    let got = read_opts(torch, opts(false)).unwrap_err().to_string();
    assert!(got.starts_with("line 1 (frame 0), boxes:"), "{got}");
}

#[test]
fn a_line_one_byte_over_the_cap_is_an_error() {
    let opts = ReaderOptions {
        max_line_bytes: 1000,
        ..Default::default()
    };
    let line = format!("{{\"frame\": 0{}}}\n", " ".repeat(1000 - 11));
    let got = read_opts(&line, opts).unwrap_err().to_string();
    assert!(got.starts_with("line 1: longer than the cap"), "{got}");
}

#[test]
fn a_caller_fps_that_is_not_a_positive_rate_is_an_error() {
    for fps in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let opts = ReaderOptions {
            fps: Some(fps),
            ..Default::default()
        };
        let got = read_opts("{\"frame\": 1}\n", opts.clone())
            .unwrap_err()
            .to_string();
        assert!(got.starts_with("line 1 (frame 1), t:"), "{fps}: {got}");
        // Frames with their own times need no rate.
        assert!(read_opts("{\"frame\": 1, \"t\": 0.1}\n", opts).is_ok());
    }
}

#[test]
fn numbers_read_exactly_so_written_frames_read_back_bit_for_bit() {
    // Found by the frames fuzz target: frame 7 at 30 fps has t = 7/30, which the native
    // writer prints as 0.23333333333333334; serde_json's default float parse read that
    // back one ULP off (0.23333333333333336), so a written stream did not read back equal.
    let (frames, vocab) = read(
        "{\"frame\": 1, \"objects\": [{\"label\": \"hand\", \"box\": [0, 0, 1, 1]}]}\n{\"frame\": 7}\n",
    )
    .unwrap();
    assert_eq!(frames[1].t, 7.0 / 30.0);
    let mut out = Vec::new();
    crate::output::write_jsonl(&mut out, None, &frames, &vocab).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains("0.23333333333333334"), "{text}");
    let (again, _) = read(&text).unwrap();
    assert_eq!(again, frames);
    assert_eq!(again[1].t.to_bits(), (7.0f64 / 30.0).to_bits());
    // Written by another program, the shortest round-trip form reads as that double too.
    let (f, _) = read("{\"frame\": 0, \"t\": 0.23333333333333334}\n").unwrap();
    assert_eq!(f[0].t.to_bits(), (7.0f64 / 30.0).to_bits());
}

#[test]
fn pushed_lines_read_as_a_streamed_input() {
    // The same lines, pushed one by one, give the same frames and the same messages.
    let (streamed, _) = read(DESIGN_EXAMPLE).unwrap();
    let mut r = FrameReader::new(std::io::empty(), ReaderOptions::default());
    let mut pushed = Vec::new();
    for line in DESIGN_EXAMPLE.lines() {
        if let Some(f) = r.push_line(line.as_bytes()).unwrap() {
            pushed.push(f);
        }
    }
    assert_eq!(pushed, streamed);
    assert_eq!(r.header().agent_classes.as_deref().map(<[_]>::len), Some(2));
    let bad = r#"{"frame": 5, "objects": [{"id": 1, "label": "cup", "box": [10, 0, 5, 10], "score": 0.9}]}"#;
    let e = r.push_line(bad.as_bytes()).unwrap_err().to_string();
    let text = format!("{DESIGN_EXAMPLE}{bad}\n");
    assert_eq!(e, err(&text));
    let mut small = FrameReader::new(
        std::io::empty(),
        ReaderOptions {
            max_line_bytes: 8,
            ..ReaderOptions::default()
        },
    );
    let e = small.push_line(b"{\"frame\": 0}").unwrap_err().to_string();
    assert!(
        e.starts_with("line 1") && e.contains("cap of 8 bytes"),
        "{e}"
    );
}

#[test]
fn unknown_keys_are_read_as_json_on_every_line() {
    // Found when the reader became one record and one builder: the old typed fast path
    // skipped an unknown key's value without serde_json's checks, so from the second
    // line of a strict native stream on, a number out of range, a lone surrogate or a
    // nesting past serde_json's limit there was accepted, while on the first line, or
    // with --lenient, the same line was refused as not JSON.
    let deep = format!("{}{}", "[".repeat(200), "]".repeat(200));
    for bad in ["1e999", "\"\\ud800\"", deep.as_str()] {
        let line = format!("{{\"frame\": 1, \"objects\": [], \"x\": {bad}}}");
        let inner = format!(
            "{{\"frame\": 1, \"objects\": [{{\"label\": \"a\", \"box\": [0, 0, 1, 1], \"x\": {bad}}}]}}"
        );
        for line in [line, inner] {
            for lenient in [false, true] {
                let opts = ReaderOptions {
                    lenient,
                    ..Default::default()
                };
                for text in [format!("{line}\n"), format!("{{\"frame\": 0}}\n{line}\n")] {
                    let got = read_opts(&text, opts.clone()).unwrap_err().to_string();
                    assert!(got.contains("not valid JSON"), "{text}: {got}");
                }
            }
        }
    }
}
