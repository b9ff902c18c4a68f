//! The native reader allocates nothing per frame once warm, when the caller recycles
//! its frame (`FrameReader::next_into`): blocks that live one frame, between the few
//! that live long, grew glibc's heap with the length of a stream (issue 16).
//!
//! The counting allocator is `unsafe` by its trait; it hands every call to `System`.

#![allow(unsafe_code)]

use grasp_core::input::{FrameReader, ReaderOptions};
use grasp_core::Frame;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Counts the allocations of the threads that ask for it (the test's, not the
/// harness's).
struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every method is `System`'s, called with the caller's arguments; counting
// allocates nothing (an atomic and a thread-local `Cell<bool>` with a const initialiser).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's layout, as `GlobalAlloc::alloc` requires.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from this allocator, that is from `System`, with layout `l`.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: as `dealloc`, and `n` is the caller's valid new size.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// A frame with ids, both kinds of relation, both kinds of distribution and unknown
/// keys (a line with one is read by serde_json rather than the scanner: into the same
/// reused record, its unknown values read through without a buffer).
fn line(i: usize) -> String {
    let objects: Vec<String> = (0..12)
        .map(|k| {
            format!(
                r#"{{"id": {}, "label": "item{}", "box": [{}.5, 1, {}.25, 9], "score": 0.{}}}"#,
                k + 1,
                k % 4,
                k,
                k + 3,
                5 + k % 4
            )
        })
        .collect();
    let relations = [
        r#"{"subject": 1, "object": 2, "predicate": "on", "score": 0.8, "layer": "Topological"}"#
            .to_owned(),
        r#"{"subject": 2, "object": 3, "scores": {"near": 0.5, "on": 0.25, "in": 0.125}}"#
            .to_owned(),
        format!(
            r#"{{"subject": 3, "object": 4, "scores": [0.{}, 0.5, 0.25]}}"#,
            i % 10
        ),
        // Unknown keys on odd frames (the scanner leaves those lines to serde_json).
        if i % 2 == 1 {
            r#"{"subject": 4, "object": 1, "predicate": "holding", "note": "x", "n": [1, 2]}"#
        } else {
            r#"{"subject": 4, "object": 1, "predicate": "holding"}"#
        }
        .to_owned(),
    ];
    format!(
        r#"{{"frame": {i}, "t": {}, "objects": [{}], "relations": [{}]}}"#,
        i as f64 / 30.0,
        objects.join(", "),
        relations.join(", ")
    )
}

#[test]
fn no_allocation_per_frame() {
    let mut text = String::from(r#"{"header": {"fps": 30, "predicates": ["on", "near", "in"]}}"#);
    text.push('\n');
    for i in 0..400 {
        text.push_str(&line(i));
        text.push('\n');
    }
    let mut reader = FrameReader::new(text.as_bytes(), ReaderOptions::default());
    let mut frame = Frame::default();
    // Warm: the first frames size the buffers and intern the names.
    for _ in 0..10 {
        assert!(reader.next_into(&mut frame).unwrap());
    }
    COUNTING.with(|c| c.set(true));
    let before = ALLOCS.load(Ordering::Relaxed);
    let mut n = 0;
    while reader.next_into(&mut frame).unwrap() {
        n += 1;
        // What the learner does with the frame in between.
        frame.retain_objects(|o| o.score >= 0.5);
    }
    let allocs = ALLOCS.load(Ordering::Relaxed) - before;
    COUNTING.with(|c| c.set(false));
    assert_eq!(n, 390);
    assert_eq!(frame.objects.len(), 12);
    assert_eq!(frame.relations.len(), 4);
    assert_eq!(allocs, 0, "{allocs} allocations in {n} frames");
}
