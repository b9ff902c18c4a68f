//! The checks of the `frames` fuzz target (`fuzz/` at the top of the repository), shared with
//! the stable-toolchain replay of its corpus
//! (`crates/grasp-test-support/tests/fuzz_corpus.rs`). Not a public API.

use crate::input::{Format, FrameReader, Header, InputError, ReaderOptions};
use crate::model::{BBox, Dist, Frame, Object, RelScores, Relation};
use crate::output::write_jsonl;
use crate::vocab::Vocab;

/// Reads `data[1..]` as a frame stream, with the options picked by `data[0]`: bits 0-1 the
/// format (auto, native, REACT torch, REACT ONNX), bit 2 lenient, bit 3 a cap of two
/// objects per frame. Panics when a check fails:
///
/// * every error names a line of the input (`line N` leads its message);
/// * a native stream read without error, written back with
///   [`write_jsonl`](crate::output::write_jsonl) and read again (strictly), gives the
///   same frames and header. The writer does not write a header's `label_base` and
///   `image_size` (REACT settings, meaningless to native frames), so those are not
///   compared; distributions are compared as sets (the writer writes them as a JSON
///   object, whose keys come back in name order);
/// * the scanner changes nothing: read again with serde_json alone filling the
///   records, the stream gives the same frames, vocabulary and error message; and so
///   does a reader whose caller recycles one frame through `next_into`.
pub fn frames(data: &[u8]) {
    let Some((&sel, input)) = data.split_first() else {
        return;
    };
    let format = match sel & 3 {
        0 => None,
        1 => Some(Format::Native),
        2 => Some(Format::ReactTorch),
        _ => Some(Format::ReactOnnx),
    };
    let opts = ReaderOptions {
        format,
        lenient: sel & 4 != 0,
        max_objects: if sel & 8 != 0 {
            2
        } else {
            crate::input::MAX_OBJECTS_PER_FRAME
        },
        ..ReaderOptions::default()
    };
    same_without_scanner(input, &opts);
    let mut reader = FrameReader::new(input, opts);
    let mut frames = Vec::new();
    for r in reader.by_ref() {
        match r {
            Ok(f) => frames.push(f),
            Err(e) => {
                check_located(&e, input);
                return;
            }
        }
    }
    if reader.format() != Some(Format::Native) {
        return;
    }
    let mut out = Vec::new();
    write_jsonl(&mut out, Some(reader.header()), &frames, reader.vocab())
        .expect("writing to memory");
    let mut again = FrameReader::new(
        &out[..],
        ReaderOptions {
            format: Some(Format::Native),
            ..ReaderOptions::default()
        },
    );
    let back: Vec<Frame> = again
        .by_ref()
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| {
            panic!(
                "the writer's output does not read back: {e}\n{}",
                String::from_utf8_lossy(&out)
            )
        });
    assert_eq!(
        back.len(),
        frames.len(),
        "frame count changed in the round trip"
    );
    for (a, b) in frames.iter().zip(&back) {
        assert_eq!(
            named(a, reader.vocab()),
            named(b, again.vocab()),
            "frame {} changed in the round trip\n{}",
            a.index,
            String::from_utf8_lossy(&out)
        );
    }
    assert_eq!(
        written(reader.header()),
        written(again.header()),
        "header changed in the round trip"
    );
}

/// Reads `input` with and without the scanner: the same frames, class and predicate
/// names in the same order, and the same error (or none) after them.
fn same_without_scanner(input: &[u8], opts: &ReaderOptions) {
    let read = |scan: bool| {
        let mut r = FrameReader::new(input, opts.clone());
        if !scan {
            r = r.without_scanner();
        }
        let mut frames = Vec::new();
        let mut err = None;
        for x in r.by_ref() {
            match x {
                Ok(f) => frames.push(f),
                Err(e) => err = Some(e.to_string()),
            }
        }
        let v = r.vocab();
        (
            frames,
            err,
            v.classes.names().to_vec(),
            v.predicates.names().to_vec(),
        )
    };
    let (fast, seeds) = (read(true), read(false));
    assert_eq!(fast.1, seeds.1, "the scanner changed the error");
    assert_eq!(fast.0, seeds.0, "the scanner changed the frames");
    assert_eq!(
        (&fast.2, &fast.3),
        (&seeds.2, &seeds.3),
        "the scanner changed the vocabulary"
    );
    // One frame recycled through `next_into`, left changed by its user in between
    // (as the learner filters and annotates it): the same frames and error.
    let mut r = FrameReader::new(input, opts.clone());
    let mut frame = Frame::default();
    let mut recycled = Vec::new();
    let mut err = None;
    loop {
        match r.next_into(&mut frame) {
            Ok(true) => recycled.push(frame.clone()),
            Ok(false) => break,
            Err(e) => {
                err = Some(e.to_string());
                break;
            }
        }
        frame
            .objects
            .push(frame.objects.first().cloned().unwrap_or(Object {
                id: Some(7),
                class: 3,
                bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
                score: 0.5,
            }));
        frame.relations.push(Relation {
            subject: 9,
            object: 8,
            scores: RelScores::Dist(Dist::from_pairs(vec![(5, 0.25); 3])),
        });
    }
    assert_eq!(err, fast.1, "recycling the frame changed the error");
    assert_eq!(recycled, fast.0, "recycling the frame changed the frames");
}

/// The error has a location, on a line of the input, and its message starts with it.
fn check_located(e: &InputError, input: &[u8]) {
    let at = e
        .location()
        .unwrap_or_else(|| panic!("error without a location: {e}"));
    let lines = input.split(|&b| b == b'\n').count();
    assert!(
        at.line >= 1 && at.line <= lines,
        "error names line {} of {lines}: {e}",
        at.line
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("line {}", at.line)),
        "message does not lead with its line: {msg}"
    );
}

/// The parts of a header the native writer writes.
fn written(h: &Header) -> Header {
    Header {
        label_base: None,
        image_size: None,
        ..h.clone()
    }
}

/// A relation with names for interned ids: subject, object, scores, layer.
type NamedRelation = (usize, usize, Vec<(String, f64)>, Option<String>);
/// An object with names for interned ids: id, class, box, score.
type NamedObject = (Option<u64>, String, [f64; 4], f64);

/// A frame with its class and predicate ids replaced by names (two readers intern in
/// their own order), distributions sorted by name.
fn named(f: &Frame, v: &Vocab) -> (u64, f64, Vec<NamedObject>, Vec<NamedRelation>) {
    let objects = f
        .objects
        .iter()
        .map(|o| {
            (
                o.id,
                v.class_name(o.class).to_owned(),
                o.bbox.to_array(),
                o.score,
            )
        })
        .collect();
    let relations = f
        .relations
        .iter()
        .map(|r| match &r.scores {
            RelScores::Single {
                predicate,
                score,
                layer,
            } => (
                r.subject,
                r.object,
                vec![(v.predicate_name(*predicate).to_owned(), *score)],
                layer.map(|l| l.as_str().to_owned()),
            ),
            RelScores::Dist(d) => {
                let mut d: Vec<(String, f64)> = d
                    .iter()
                    .map(|(p, x)| (v.predicate_name(p).to_owned(), x))
                    .collect();
                d.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
                (r.subject, r.object, d, Some("dist".to_owned()))
            }
        })
        .collect();
    (f.index, f.t, objects, relations)
}
