//! Perception for grasp: runs scene-graph and detector models on images and video and
//! turns their outputs into `grasp_core` frames, in the original image's pixels, so that
//! Phase I (and Phase II's live graph) read a camera instead of a dump.
//!
//! * [`letterbox`]: the 640 letterbox of REACT and YOLO exports (pad 114, RGB, /255) and
//!   its inverse for boxes.
//! * [`meta`]: class and predicate names from a model's metadata.
//! * [`decode`]: REACT / REACT++ outputs (`boxes`, `rels`, an optional predicate
//!   distribution) and Ultralytics YOLO outputs (`(1, 4+nc, anchors)`), with [`nms`].
//! * [`informative`]: REACT++'s Informative Selection of relations.
//! * [`pool`]: copies of a loaded model lent to several callers at once.
//! * [`runtime`]: ONNX Runtime through `ort`, the shared library loaded at run time.
//! * [`source`]: frames from a video (an `ffmpeg` subprocess), image files, or a stream
//!   of images on standard input.
//!
//! Nothing here links ONNX Runtime at build time: the library is opened when a model is
//! loaded ([`runtime::Runtime::load`]), so a build without a model needs none.

pub mod decode;
#[doc(hidden)]
pub mod fuzzing;
pub mod informative;
pub mod letterbox;
pub mod meta;
pub mod nms;
pub mod pool;
pub mod runtime;
pub mod source;

pub use decode::{Detection, Detections, RelationOut};
pub use letterbox::Letterbox;
pub use pool::ModelPool;
pub use runtime::{
    Capped, Device, Model, ModelKind, PerceiveOptions, Runtime, RuntimeError, Timings,
};
pub use source::{Image, Source, SourceError};
