//! ONNX Runtime through `ort`, the shared library opened at run time.
//!
//! grasp is built with `ort`'s `load-dynamic`: nothing of ONNX Runtime is linked or
//! downloaded at build time, and a user picks the runtime: the library of the PyPI
//! `onnxruntime` wheel (`onnxruntime/capi/libonnxruntime.so.*`, CPU) or of
//! `onnxruntime-gpu` (CUDA), given by path or through `ORT_DYLIB_PATH`.

use crate::decode::{DecodeError, Detections, ReactDecoder, TensorView, YoloDecoder};
use crate::informative::InformativeTable;
use crate::letterbox::{Letterbox, Resampler};
use crate::meta::{json_names, ultralytics_names, Labels, MetaError};
use crate::source::Image;
use grasp_core::input::MAX_OBJECTS_PER_FRAME;
use ort::session::Session;
use ort::value::TensorRef;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};
use thiserror::Error;

/// What went wrong loading the runtime or a model, or running it.
#[derive(Debug, Error)]
pub enum RuntimeError {
    /// No library was given and `ORT_DYLIB_PATH` is not set.
    #[error("no ONNX Runtime library: pass --ort-lib PATH or set ORT_DYLIB_PATH to libonnxruntime.so (`pip install onnxruntime` ships it as onnxruntime/capi/libonnxruntime.so.*; onnxruntime-gpu for CUDA)")]
    NoLibrary,
    /// The library could not be opened.
    #[error("loading the ONNX Runtime library {path}: {msg}")]
    Library {
        /// The path tried.
        path: PathBuf,
        /// The loader's message.
        msg: String,
    },
    /// The runtime was already loaded from another library in this process.
    #[error("ONNX Runtime is already loaded from {loaded}; cannot load {asked} too")]
    OtherLibrary {
        /// The library in use.
        loaded: PathBuf,
        /// The library asked for.
        asked: PathBuf,
    },
    /// The execution provider is not in this runtime.
    #[error("the {provider} execution provider is not available in {lib}: {msg} (for CUDA use the onnxruntime-gpu wheel's library and a GPU with its CUDA and cuDNN libraries)")]
    Provider {
        /// Provider name.
        provider: &'static str,
        /// The library in use.
        lib: PathBuf,
        /// The runtime's message.
        msg: String,
    },
    /// The model file could not be loaded.
    #[error("loading model {path}: {msg}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// The runtime's message.
        msg: String,
    },
    /// The model's inputs or outputs are not those of a supported export.
    #[error("model {path}: {what}")]
    Signature {
        /// The model file.
        path: PathBuf,
        /// What was wrong.
        what: String,
    },
    /// A metadata value is missing or malformed. (Its text is in the message, so it
    /// is not also the error's `source`: a printer of the chain would say it twice.)
    #[error("model {path}: {error}")]
    Meta {
        /// The model file.
        path: PathBuf,
        /// The metadata problem.
        error: MetaError,
    },
    /// Running the model failed.
    #[error("running the model: {0}")]
    Run(String),
    /// An output did not have its layout (the message names the output, row and
    /// column).
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

/// Where the model runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    /// ONNX Runtime's CPU provider.
    Cpu,
    /// The CUDA provider (onnxruntime-gpu), device 0; an error when it is missing.
    Cuda,
}

/// The loaded ONNX Runtime (one per process).
pub struct Runtime {
    env: ort::environment::Environment,
    lib: PathBuf,
}

static RUNTIME: OnceLock<Runtime> = OnceLock::new();
static LOADING: Mutex<()> = Mutex::new(());

impl Runtime {
    /// Opens the ONNX Runtime library at `lib` (else `ORT_DYLIB_PATH`). Once per
    /// process: later calls return the runtime already loaded when the path is the
    /// same, and an error naming both when it is another. A failed load is not kept.
    ///
    /// # Errors
    ///
    /// [`RuntimeError::NoLibrary`] when neither names a library (or `ORT_DYLIB_PATH` is
    /// empty), [`RuntimeError::Library`] when it cannot be opened,
    /// [`RuntimeError::OtherLibrary`] when another library is already loaded.
    pub fn load(lib: Option<&Path>) -> Result<&'static Runtime, RuntimeError> {
        let asked = match lib {
            Some(p) => p.to_path_buf(),
            None => std::env::var_os("ORT_DYLIB_PATH")
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
                .ok_or(RuntimeError::NoLibrary)?,
        };
        let _guard = LOADING.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(rt) = RUNTIME.get() {
            return if rt.lib == asked {
                Ok(rt)
            } else {
                Err(RuntimeError::OtherLibrary {
                    loaded: rt.lib.clone(),
                    asked,
                })
            };
        }
        let fail = |msg: String| RuntimeError::Library {
            path: asked.clone(),
            msg,
        };
        if !asked.is_file() {
            return Err(fail("no such file".into()));
        }
        let env = ort::init_from(&asked)
            .map_err(|e| fail(e.to_string()))?
            .with_name("grasp")
            .build()
            .map_err(|e| fail(e.to_string()))?;
        Ok(RUNTIME.get_or_init(|| Runtime {
            env,
            lib: asked.clone(),
        }))
    }

    /// The library this runtime was loaded from.
    pub fn library(&self) -> &Path {
        &self.lib
    }
}

/// Thresholds and options of the decoders.
#[derive(Debug, Clone)]
pub struct PerceiveOptions {
    /// Detection score threshold [REACT demo: 0.4; YOLO: 0.25 when None].
    pub box_threshold: Option<f32>,
    /// Relation (triplet score) threshold [REACT demo: 0.05].
    pub rel_threshold: f32,
    /// NMS IoU threshold of detector outputs [Ultralytics: 0.7].
    pub nms_iou: f32,
    /// Boxes per image at most (detector outputs) (default 300).
    pub max_det: usize,
    /// Where the model runs.
    pub device: Device,
    /// Threads of the CPU provider (0: the runtime's choice).
    pub threads: usize,
    /// Informative Selection of relations (REACT++), when given.
    pub informative: Option<InformativeTable>,
    /// Relations kept per frame by Informative Selection.
    pub informative_top: usize,
    /// Objects one frame may have at most, after the thresholds and NMS (default
    /// [`MAX_OBJECTS_PER_FRAME`], the cap of `grasp learn`'s readers: the tracker's
    /// cost grows with the square of it).
    pub max_objects: usize,
    /// A frame with more than `max_objects` objects keeps the best-scoring ones
    /// (counted in [`Model::capped`]) instead of being an error.
    pub lenient: bool,
}

impl Default for PerceiveOptions {
    fn default() -> Self {
        Self {
            box_threshold: None,
            rel_threshold: 0.05,
            nms_iou: 0.7,
            max_det: 300,
            device: Device::Cpu,
            threads: 0,
            informative: None,
            informative_top: 20,
            max_objects: MAX_OBJECTS_PER_FRAME,
            lenient: false,
        }
    }
}

/// What kind of export a model is, recognised from its outputs.
#[derive(Debug, Clone)]
pub enum ModelKind {
    /// A REACT / REACT++ scene-graph export; `dist` names the optional predicate
    /// distribution output.
    React {
        /// The decoder.
        decoder: ReactDecoder,
        /// The distribution output's name, when the model has one.
        dist: Option<String>,
    },
    /// An Ultralytics YOLO detection export.
    Yolo {
        /// The decoder.
        decoder: YoloDecoder,
        /// The output's name.
        output: String,
    },
}

/// Per-stage time of the frames run so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct Timings {
    /// Frames.
    pub frames: u64,
    /// Letterbox and normalisation.
    pub letterbox: Duration,
    /// The model itself (ONNX Runtime's `run`).
    pub model: Duration,
    /// Decoding, NMS, Informative Selection.
    pub post: Duration,
}

/// What a lenient model ([`PerceiveOptions::lenient`]) dropped from frames with more
/// objects than [`PerceiveOptions::max_objects`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Capped {
    /// Frames that had too many objects.
    pub frames: u64,
    /// Objects dropped from them (the lowest scores).
    pub objects: u64,
    /// The most objects one of them had.
    pub most: usize,
}

/// A loaded model with its decoder and a reusable input buffer.
pub struct Model {
    session: Session,
    input: String,
    size: u32,
    kind: ModelKind,
    buf: Vec<f32>,
    /// The letterbox tables of the last image size (a stream keeps its size).
    resampler: Option<Resampler>,
    opts: PerceiveOptions,
    /// Time spent per stage.
    pub timings: Timings,
    /// What the frames over the object cap lost (lenient models only).
    pub capped: Capped,
}

/// The largest side of a model's square input, in pixels (4,096: an input tensor of
/// 192 MiB, 3 x side x side floats, allocated when the model loads). REACT and
/// Ultralytics exports take 640, sometimes 1,280.
pub const MAX_INPUT_SIZE: u32 = 4096;

/// Input and output names REACT exports use (Scene-Graph-Benchmark's export).
const REACT_INPUT: &str = "images";
/// Names accepted for the optional predicate distribution output.
pub const DIST_OUTPUTS: [&str; 3] = ["rel_dists", "rel_scores", "pred_rel_scores"];

impl Model {
    /// Loads `path` on `rt`, recognises the export from its signature and reads the
    /// names from its metadata.
    ///
    /// # Errors
    ///
    /// [`RuntimeError::Model`] when the file cannot be loaded, [`RuntimeError::Provider`]
    /// when the device's execution provider is missing, [`RuntimeError::Signature`] when
    /// its inputs and outputs are not a REACT or YOLO export's (or its input is above the
    /// bound), [`RuntimeError::Meta`] when its names are missing or malformed.
    pub fn load(rt: &Runtime, path: &Path, opts: PerceiveOptions) -> Result<Model, RuntimeError> {
        let merr = |msg: String| RuntimeError::Model {
            path: path.to_path_buf(),
            msg,
        };
        if !path.is_file() {
            return Err(merr("no such file".into()));
        }
        let mut b = Session::builder(&rt.env).map_err(|e| merr(e.to_string()))?;
        if opts.threads > 0 {
            b = b
                .with_intra_threads(opts.threads)
                .map_err(|e| merr(e.to_string()))?;
        }
        if opts.device == Device::Cuda {
            let ep = ort::ep::CUDA::default().build().error_on_failure();
            b = b
                .with_execution_providers([ep])
                .map_err(|e| RuntimeError::Provider {
                    provider: "CUDA",
                    lib: rt.lib.clone(),
                    msg: e.to_string(),
                })?;
        }
        let session = b.commit_from_file(path).map_err(|e| merr(e.to_string()))?;
        let sig = |what: String| RuntimeError::Signature {
            path: path.to_path_buf(),
            what,
        };
        let outputs: Vec<String> = session
            .outputs()
            .iter()
            .map(|o| o.name().to_owned())
            .collect();
        let inputs = session.inputs();
        if inputs.len() != 1 {
            return Err(sig(format!(
                "expected one image input, found {} ({})",
                inputs.len(),
                inputs
                    .iter()
                    .map(|i| i.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let input = inputs[0].name().to_owned();
        let shape: Vec<i64> = inputs[0]
            .dtype()
            .tensor_shape()
            .map(|s| s.iter().copied().collect())
            .unwrap_or_default();
        let size = match shape.as_slice() {
            [_, 3, h, w] if *h > i64::from(MAX_INPUT_SIZE) && h == w => {
                return Err(sig(format!(
                    "input {input:?} has shape {shape:?}: a side of {h} pixels is above the bound of {MAX_INPUT_SIZE} (the input is 3 x side x side floats, allocated at load)"
                )))
            }
            [_, 3, h, w] if *h > 0 && h == w => *h as u32,
            [_, 3, -1, -1] => 640,
            s => {
                return Err(sig(format!(
                    "input {input:?} has shape {s:?}; expected (1, 3, S, S), a square RGB image"
                )))
            }
        };
        let meta = session.metadata().map_err(|e| merr(e.to_string()))?;
        let custom = |k: &str| meta.custom(k);
        let has = |n: &str| outputs.iter().any(|o| o == n);
        let kind = if has("boxes") && has("rels") {
            if input != REACT_INPUT {
                return Err(sig(format!(
                    "a REACT export's input is {REACT_INPUT:?}, found {input:?}"
                )));
            }
            let names = |key: &str| -> Result<Labels, RuntimeError> {
                let v = custom(key).ok_or_else(|| RuntimeError::Meta {
                    path: path.to_path_buf(),
                    error: MetaError {
                        key: key.to_owned(),
                        what: "missing (a REACT export stores its names there, as a JSON list)"
                            .into(),
                    },
                })?;
                json_names(key, &v)
                    .and_then(|n| Labels::one_based(key, n))
                    .map_err(|error| RuntimeError::Meta {
                        path: path.to_path_buf(),
                        error,
                    })
            };
            let dist = outputs
                .iter()
                .find(|o| DIST_OUTPUTS.contains(&o.as_str()))
                .cloned();
            let extra: Vec<&String> = outputs
                .iter()
                .filter(|o| !["boxes", "rels"].contains(&o.as_str()) && Some(*o) != dist.as_ref())
                .collect();
            if !extra.is_empty() {
                return Err(sig(format!(
                    "a REACT export has outputs boxes, rels and optionally one of {DIST_OUTPUTS:?}; also found {extra:?}"
                )));
            }
            ModelKind::React {
                decoder: ReactDecoder {
                    obj: names("obj_classes")?,
                    rel: names("rel_classes")?,
                    box_threshold: opts.box_threshold.unwrap_or(0.4),
                    rel_threshold: opts.rel_threshold,
                },
                dist,
            }
        } else if outputs.len() == 1 && custom("names").is_some() {
            let names =
                ultralytics_names(&custom("names").unwrap_or_default()).map_err(|error| {
                    RuntimeError::Meta {
                        path: path.to_path_buf(),
                        error,
                    }
                })?;
            ModelKind::Yolo {
                decoder: YoloDecoder {
                    names,
                    box_threshold: opts.box_threshold.unwrap_or(0.25),
                    nms_iou: opts.nms_iou,
                    max_det: opts.max_det,
                },
                output: outputs[0].clone(),
            }
        } else {
            return Err(sig(format!(
                "outputs {outputs:?}: expected a REACT export (outputs boxes (N,6) and rels (M,5), metadata obj_classes and rel_classes) or an Ultralytics YOLO export (one output (1, 4+nc, anchors), metadata names)"
            )));
        };
        drop(meta);
        Ok(Model {
            session,
            input,
            size,
            kind,
            buf: vec![0.0; 3 * (size as usize) * (size as usize)],
            resampler: None,
            opts,
            timings: Timings::default(),
            capped: Capped::default(),
        })
    }

    /// The kind of export and its decoder.
    pub fn kind(&self) -> &ModelKind {
        &self.kind
    }

    /// Class names, as [`crate::Detection::class`] indexes them.
    pub fn class_names(&self) -> Vec<String> {
        match &self.kind {
            ModelKind::React { decoder, .. } => decoder.class_names(),
            ModelKind::Yolo { decoder, .. } => decoder.names.clone(),
        }
    }

    /// Predicate names (none for a detector).
    pub fn predicate_names(&self) -> Vec<String> {
        match &self.kind {
            ModelKind::React { decoder, .. } => decoder.predicate_names(),
            ModelKind::Yolo { .. } => Vec::new(),
        }
    }

    /// Side of the square model input.
    pub fn input_size(&self) -> u32 {
        self.size
    }

    /// Runs the model on one RGB image.
    ///
    /// # Errors
    ///
    /// Those of [`Model::infer_rgb`].
    pub fn infer(&mut self, img: &Image) -> Result<Detections, RuntimeError> {
        self.infer_rgb(img.width, img.height, &img.rgb)
    }

    /// Runs the model on the RGB pixels of a `width` x `height` image (rows top to
    /// bottom, R, G, B interleaved): a camera frame borrowed from a request.
    ///
    /// # Errors
    ///
    /// [`RuntimeError::Run`] when the pixels do not fill the image or the runtime fails,
    /// [`RuntimeError::Decode`] when an output does not have its layout (naming the
    /// output, row and column) or holds more objects than the cap (unless lenient).
    pub fn infer_rgb(
        &mut self,
        width: u32,
        height: u32,
        rgb: &[u8],
    ) -> Result<Detections, RuntimeError> {
        let n = (width as usize)
            .checked_mul(height as usize)
            .and_then(|p| p.checked_mul(3));
        if width == 0 || height == 0 || n != Some(rgb.len()) {
            return Err(RuntimeError::Run(format!(
                "an image of {width} x {height} pixels needs {} RGB bytes, got {}",
                n.map_or("too many".into(), |n| n.to_string()),
                rgb.len()
            )));
        }
        let t0 = Instant::now();
        let lb = Letterbox::new(width, height, self.size);
        let resampler = match &mut self.resampler {
            Some(r) if *r.letterbox() == lb => r,
            r => r.insert(Resampler::new(lb)),
        };
        resampler.fill(rgb, &mut self.buf);
        let t1 = Instant::now();
        let s = self.size as usize;
        let tensor = TensorRef::from_array_view(([1usize, 3, s, s], &self.buf[..]))
            .map_err(|e| RuntimeError::Run(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![self.input.as_str() => tensor])
            .map_err(|e| RuntimeError::Run(e.to_string()))?;
        let t2 = Instant::now();
        let get = |name: &str| -> Result<(Vec<i64>, &[f32]), RuntimeError> {
            let v = outputs
                .get(name)
                .ok_or_else(|| RuntimeError::Run(format!("output {name:?} missing")))?;
            let (shape, data) = v
                .try_extract_tensor::<f32>()
                .map_err(|e| RuntimeError::Run(format!("output {name:?}: {e}")))?;
            Ok((shape.iter().copied().collect(), data))
        };
        let mut det = match &self.kind {
            ModelKind::React { decoder, dist } => {
                let (bs, bd) = get("boxes")?;
                let (rs, rd) = get("rels")?;
                let d = match dist {
                    Some(n) => Some(get(n)?),
                    None => None,
                };
                decoder.decode(
                    TensorView {
                        shape: &bs,
                        data: bd,
                    },
                    TensorView {
                        shape: &rs,
                        data: rd,
                    },
                    d.as_ref().map(|(s, v)| TensorView { shape: s, data: v }),
                    &lb,
                )?
            }
            ModelKind::Yolo { decoder, output } => {
                let (s, d) = get(output)?;
                decoder.decode(TensorView { shape: &s, data: d }, &lb)?
            }
        };
        drop(outputs);
        let (n, cap) = (det.objects.len(), self.opts.max_objects);
        if n > cap {
            if !self.opts.lenient {
                let output = match &self.kind {
                    ModelKind::React { .. } => "boxes",
                    ModelKind::Yolo { output, .. } => output.as_str(),
                };
                return Err(RuntimeError::Decode(DecodeError {
                    output: output.to_owned(),
                    what: format!("{n} objects, more than the cap of {cap} per frame"),
                }));
            }
            self.capped.frames += 1;
            self.capped.objects += det.keep_best(cap) as u64;
            self.capped.most = self.capped.most.max(n);
        }
        if let Some(table) = &self.opts.informative {
            let names = self.class_names();
            let preds = self.predicate_names();
            crate::informative::select(&mut det, table, &names, &preds, self.opts.informative_top);
        }
        let t3 = Instant::now();
        self.timings.frames += 1;
        self.timings.letterbox += t1 - t0;
        self.timings.model += t2 - t1;
        self.timings.post += t3 - t2;
        Ok(det)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 25 row 14: a wrapper whose message carries its source's text must not
    /// also be that text's `source`, or a printer of the chain (anyhow's `{:#}`) says
    /// it twice (`model output: output "boxes": ...: output "boxes": ...`).
    #[test]
    fn errors_say_their_cause_once() {
        let decode = RuntimeError::from(DecodeError {
            output: "boxes".into(),
            what: "expected a 2-D tensor".into(),
        });
        let meta = RuntimeError::Meta {
            path: "m.onnx".into(),
            error: MetaError {
                key: "rel_classes".into(),
                what: "missing".into(),
            },
        };
        for e in [decode, meta] {
            let mut chain = e.to_string();
            let mut cause = std::error::Error::source(&e);
            while let Some(c) = cause {
                chain = format!("{chain}: {c}");
                cause = c.source();
            }
            assert_eq!(chain, e.to_string());
        }
    }
}
