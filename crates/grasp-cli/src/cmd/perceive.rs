//! `grasp perceive`: run a scene-graph or detector model on a video, images or an image
//! stream and write native JSONL frames; the perception half of `grasp learn --model`.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use clap::ValueEnum;
use grasp_core::input::Header;
use grasp_core::input::MAX_OBJECTS_PER_FRAME;
use grasp_core::{ClassId, Frame, PredId, Vocab};
use grasp_perceive::informative::InformativeTable;
use grasp_perceive::{Device, Model, PerceiveOptions, Runtime, RuntimeError, Source, SourceError};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Clone, Copy, ValueEnum)]
pub enum DeviceArg {
    /// ONNX Runtime's CPU provider.
    Cpu,
    /// The CUDA provider (needs onnxruntime-gpu's library and a GPU).
    Cuda,
}

/// The model flag and the runtime flags shared by `grasp perceive` and `grasp learn --model`.
#[derive(clap::Args, Clone)]
pub struct PerceptionArgs {
    /// An ONNX model: a REACT / REACT++ scene-graph export (outputs boxes and rels,
    /// metadata obj_classes and rel_classes) or an Ultralytics YOLO detection export
    /// (one output (1, 4+nc, anchors), metadata names). With `grasp learn`, FRAMES are
    /// then videos, image directories or globs, or - for a PNG / PPM stream.
    #[arg(long)]
    pub model: Option<PathBuf>,

    #[command(flatten)]
    pub run: ModelArgs,
}

/// How a model runs (runtime, device, thresholds): `grasp perceive`, `grasp learn
/// --model` and `grasp serve --perception`.
#[derive(clap::Args, Clone)]
pub struct ModelArgs {
    /// Where the model runs; cuda fails with a message when the runtime has no CUDA provider.
    #[arg(long, value_enum, default_value = "cpu")]
    pub device: DeviceArg,

    /// The ONNX Runtime shared library (libonnxruntime.so.*; the PyPI onnxruntime wheel
    /// ships it in onnxruntime/capi/, onnxruntime-gpu for CUDA) [default: $ORT_DYLIB_PATH].
    // Not clap's `env`: an empty ORT_DYLIB_PATH would be clap's "a value is required"
    // instead of the runtime's message saying how to get the library.
    #[arg(long)]
    pub ort_lib: Option<PathBuf>,

    /// Detections scoring below are dropped [default: 0.4 for REACT, as its demo; 0.25 for YOLO, as Ultralytics].
    #[arg(long)]
    pub box_threshold: Option<f32>,

    /// Relations whose triplet score is below are dropped [REACT demo: 0.05].
    #[arg(long, default_value_t = 0.05)]
    pub triplet_threshold: f32,

    /// IoU above which NMS merges two detections of one class (detector models) [Ultralytics: 0.7].
    #[arg(long, default_value_t = 0.7)]
    pub nms_iou: f32,

    /// Detections kept per image at most (detector models).
    #[arg(long, default_value_t = 300)]
    pub max_det: usize,

    /// Informative Selection (REACT++): a triplet table, lines `subject,predicate,object,informativeness`
    /// (`*` any name); relations are re-ranked by triplet score x informativeness x (1 + edge betweenness of the pair).
    #[arg(long)]
    pub informative: Option<PathBuf>,

    /// Relations kept per frame by Informative Selection.
    #[arg(long, default_value_t = 20)]
    pub informative_top: usize,

    /// Threads of ONNX Runtime's CPU provider [default: the runtime's choice].
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Run a scene-graph or detector model on a video, images or an image stream.
///
/// INPUT is a video file (decoded by ffmpeg; frame times are the video's timestamps), a
/// directory of images or a glob such as 'frames/*.png' (name order, timed by --fps),
/// an image file, or - for PNG / binary PPM images one after the other on standard
/// input. Writes native JSONL frames (a header naming the classes and predicates, then
/// one line per image: objects with boxes in the original image's pixels, scores,
/// relations) that `grasp learn` reads. Per-stage timings go to standard error at the
/// end. Nothing is written when the input or the model fails.
#[derive(clap::Args)]
pub struct Args {
    /// Video file, image directory, glob, image file, or - for an image stream on stdin.
    pub input: String,

    #[command(flatten)]
    pub perception: PerceptionArgs,

    /// Output frames (JSON Lines), or - for standard output (streamed frame by frame).
    #[arg(long, short)]
    pub out: PathBuf,

    /// Frame rate that times images (not videos) [default: 30].
    #[arg(long)]
    pub fps: Option<f64>,

    /// Keep what can be kept, with a warning, instead of failing: the 4,096 best-scoring
    /// detections of a frame that has more, the frames of a video that ends before the
    /// frames its container announces.
    #[arg(long)]
    pub lenient: bool,

    /// No progress bar, no summary.
    #[arg(long, short)]
    pub quiet: bool,
}

/// A loaded model with the vocabulary ids of its names.
pub struct Perceiver {
    pub model: Model,
    class_ids: Vec<ClassId>,
    pred_ids: Vec<PredId>,
    /// Time spent waiting for the next image (decoding).
    pub decode: Duration,
    /// Whether a video cut short ends the input with a warning instead of an error.
    lenient: bool,
    /// A video that ended before the frames its container announces (lenient only):
    /// the message, the frames decoded and announced.
    short: Option<(String, u64, u64)>,
}

impl Perceiver {
    /// Loads the runtime and the model named by `p`, interning its names into `vocab`;
    /// `lenient` as `--lenient` says.
    pub fn load(p: &PerceptionArgs, vocab: &mut Vocab, lenient: bool) -> Result<Perceiver> {
        let path = p
            .model
            .as_ref()
            .ok_or_else(|| BadInput(anyhow!("--model is required")))?;
        Perceiver::load_model(path, &p.run, vocab, lenient)
    }

    /// Loads the runtime and the model at `path`, run as `p` says, interning its
    /// names into `vocab`; `lenient` as `--lenient` says.
    pub fn load_model(
        path: &Path,
        p: &ModelArgs,
        vocab: &mut Vocab,
        lenient: bool,
    ) -> Result<Perceiver> {
        for (name, v) in [
            ("--triplet-threshold", p.triplet_threshold),
            ("--nms-iou", p.nms_iou),
            ("--box-threshold", p.box_threshold.unwrap_or(0.5)),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(BadInput(anyhow!("{name} {v}: expected a value in [0, 1]")).into());
            }
        }
        let informative = match &p.informative {
            None => None,
            Some(f) => {
                let text = std::fs::read_to_string(f)
                    .map_err(|e| BadInput(anyhow!("reading {}: {e}", f.display())))?;
                Some(
                    InformativeTable::parse(&text)
                        .map_err(|e| BadInput(anyhow!("{}: {e}", f.display())))?,
                )
            }
        };
        let rt = Runtime::load(p.ort_lib.as_deref())?;
        let opts = PerceiveOptions {
            box_threshold: p.box_threshold,
            rel_threshold: p.triplet_threshold,
            nms_iou: p.nms_iou,
            max_det: p.max_det,
            device: match p.device {
                DeviceArg::Cpu => Device::Cpu,
                DeviceArg::Cuda => Device::Cuda,
            },
            threads: p.threads.unwrap_or(0),
            informative,
            informative_top: p.informative_top,
            lenient,
            ..PerceiveOptions::default()
        };
        let model = Model::load(rt, path, opts).map_err(model_error)?;
        let class_ids = model
            .class_names()
            .iter()
            .map(|n| vocab.classes.intern(n))
            .collect();
        let pred_ids = model
            .predicate_names()
            .iter()
            .map(|n| vocab.predicates.intern(n))
            .collect();
        Ok(Perceiver {
            model,
            class_ids,
            pred_ids,
            decode: Duration::ZERO,
            lenient,
            short: None,
        })
    }

    /// The header of the frames this model writes.
    pub fn header(&self, fps: Option<f64>) -> Header {
        Header {
            source: Some("grasp perceive".into()),
            fps,
            classes: self.model.class_names(),
            predicates: self.model.predicate_names(),
            ..Header::default()
        }
    }

    /// The next frame of `src`, perceived, with the name of its image file; None at
    /// the end.
    pub fn next(&mut self, src: &mut Source) -> Result<Option<(Frame, Option<String>)>> {
        let t0 = Instant::now();
        let img = match src.next() {
            None => return Ok(None),
            Some(Err(e @ SourceError::Short { .. })) if self.lenient => {
                if let SourceError::Short {
                    decoded, announced, ..
                } = e
                {
                    self.short = Some((e.to_string(), decoded, announced));
                }
                return Ok(None);
            }
            Some(r) => r.map_err(|e| BadInput(anyhow!("{e}")))?,
        };
        self.decode += t0.elapsed();
        let det = self
            .model
            .infer(&img)
            .map_err(model_error)
            .with_context(|| match &img.name {
                Some(name) => format!("frame {} ({name})", img.index),
                None => format!("frame {}", img.index),
            })?;
        let frame = det.to_frame(img.index, img.t, &self.class_ids, &self.pred_ids);
        src.recycle(img.rgb);
        Ok(Some((frame, img.name)))
    }

    /// What `--lenient` dropped, one warning each (none when nothing was).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let c = &self.model.capped;
        if c.frames > 0 {
            out.push(format!(
                "dropped {} objects over the per-frame cap of {MAX_OBJECTS_PER_FRAME} ({} frames had more, the most {}); the best scores were kept",
                c.objects, c.frames, c.most
            ));
        }
        if let Some((msg, decoded, announced)) = &self.short {
            out.push(format!(
                "{msg}: kept the {decoded} frames, {} missing",
                announced - decoded
            ));
        }
        out
    }

    /// What `--lenient` dropped, by kind, for the report's input record (empty when
    /// nothing was).
    pub fn dropped(&self) -> std::collections::BTreeMap<String, u64> {
        let mut out = std::collections::BTreeMap::new();
        if self.model.capped.objects > 0 {
            out.insert(
                "objects over the per-frame cap".to_owned(),
                self.model.capped.objects,
            );
        }
        if let Some((_, decoded, announced)) = &self.short {
            out.insert(
                "frames the container announces but the video lacks".to_owned(),
                announced - decoded,
            );
        }
        out
    }

    /// Per-frame milliseconds of each stage, for the summary.
    pub fn summary(&self) -> String {
        let t = &self.model.timings;
        let n = t.frames.max(1) as f64;
        let ms = |d: Duration| d.as_secs_f64() * 1000.0 / n;
        format!(
            "{} frames; per frame: decode {:.2} ms, letterbox {:.2} ms, model {:.2} ms, post-processing {:.3} ms (all but the model: {:.2} ms)",
            t.frames,
            ms(self.decode),
            ms(t.letterbox),
            ms(t.model),
            ms(t.post),
            ms(self.decode + t.letterbox + t.post)
        )
    }
}

/// A model error with its exit code: 2 (bad input) for what the model file or its
/// outputs got wrong (not a model, not an export grasp reads, bad metadata, an output
/// out of its layout or bounds), 1 for the runtime and the machine.
fn model_error(e: RuntimeError) -> anyhow::Error {
    match e {
        RuntimeError::Model { .. }
        | RuntimeError::Signature { .. }
        | RuntimeError::Meta { .. }
        | RuntimeError::Decode(_) => BadInput(anyhow::Error::new(e)).into(),
        e => e.into(),
    }
}

/// A bar over frames (or a spinner when their number is unknown) with frames per second.
pub fn frame_bar(total: Option<u64>, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let (pb, tpl) = match total {
        Some(n) => (
            ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr()),
            "{spinner} {bar:40} {pos}/{len} frames {per_sec} {msg} ({eta})",
        ),
        None => (
            ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()),
            "{spinner} {pos} frames {per_sec} {msg} {elapsed}",
        ),
    };
    pb.set_style(ProgressStyle::with_template(tpl).expect("valid template"));
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// Opens an input for perception, with the --fps check.
pub fn open_source(input: &str, fps: Option<f64>) -> Result<Source> {
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0) {
            return Err(
                BadInput(anyhow!("--fps {f}: expected a positive, finite frame rate")).into(),
            );
        }
    }
    Source::open(input, fps).map_err(|e| BadInput(anyhow!("{e}")).into())
}

/// Writes the header and every perceived frame of `src` to `w`.
fn write_frames(
    w: &mut dyn Write,
    p: &mut Perceiver,
    src: &mut Source,
    header: &Header,
    vocab: &Vocab,
    pb: &ProgressBar,
    flush_each: bool,
) -> Result<()> {
    writeln!(w, "{}", grasp_core::output::header_line(header))?;
    while let Some((frame, name)) = p.next(src)? {
        let mut v = grasp_core::output::frame_value(&frame, vocab);
        if let Some(name) = &name {
            v["image"] = serde_json::json!(name);
        }
        serde_json::to_writer(&mut *w, &v)?;
        w.write_all(b"\n")?;
        if flush_each {
            w.flush()?;
        }
        pb.inc(1);
    }
    w.flush()?;
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let mut vocab = Vocab::default();
    let mut p = Perceiver::load(&a.perception, &mut vocab, a.lenient)?;
    let mut src = open_source(&a.input, a.fps)?;
    let header = p.header(src.fps());
    let pb = frame_bar(src.len_hint(), a.quiet);
    if a.out.as_os_str() == "-" {
        let stdout = std::io::stdout();
        write_frames(
            &mut stdout.lock(),
            &mut p,
            &mut src,
            &header,
            &vocab,
            &pb,
            true,
        )?;
    } else {
        // Whole or absent: the frames go to a temporary file renamed at the end.
        let mut f = crate::stream_file(&a.out)?;
        write_frames(&mut f, &mut p, &mut src, &header, &vocab, &pb, false)?;
        f.commit()
            .with_context(|| format!("writing {}", a.out.display()))?;
    }
    pb.finish_and_clear();
    for w in p.warnings() {
        eprintln!("warning: {}: {w}", a.input);
    }
    if !a.quiet {
        eprintln!("{}", p.summary());
    }
    Ok(())
}

/// `grasp learn --model`: perceives `input` and feeds each frame straight into
/// `pipeline` (its timeline and action sink as `grasp learn` set them), in one stream
/// (memory does not grow with the frames); `lenient` as `grasp learn --lenient`.
/// Returns what was learned and the input's entry of the report.
pub fn learn_input(
    input: &std::path::Path,
    p: &PerceptionArgs,
    fps: Option<f64>,
    quiet: bool,
    lenient: bool,
    mut pipeline: grasp_learn::Pipeline<'_>,
    vocab: &mut Vocab,
) -> Result<(grasp_learn::Finished, grasp_learn::InputRecord)> {
    let label = input.display().to_string();
    let mut per = Perceiver::load(p, vocab, lenient)?;
    let mut src = open_source(&label, fps)?;
    let pb = frame_bar(src.len_hint(), quiet);
    // The input's name in front, unless the message starts with it (a video's errors).
    let in_input = |e: anyhow::Error| {
        if crate::chain_text(&e).starts_with(&format!("{label}: ")) {
            e
        } else {
            e.context(label.clone())
        }
    };
    while let Some((mut frame, _img)) = per.next(&mut src).map_err(in_input)? {
        let emitted = match pipeline.push(&mut frame, vocab) {
            Ok(e) => e.len(),
            Err(e @ grasp_learn::PipelineError::Learn(_)) => {
                return Err(BadInput(anyhow!("{label}: {e}")).into())
            }
            Err(e) => return Err(e.into()),
        };
        if emitted > 0 {
            pb.set_message(crate::count(pipeline.actions(), "action"));
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    if per.model.timings.frames == 0 {
        return Err(BadInput(anyhow!("{label}: no frames")).into());
    }
    for w in per.warnings() {
        eprintln!("warning: {label}: {w}");
    }
    if !quiet {
        eprintln!("{label}: {}", per.summary());
    }
    let finished = pipeline.finish(vocab)?;
    let model = p.model.as_ref().map(|m| m.display().to_string());
    let info = grasp_learn::InputRecord::of_model(
        &label,
        model.as_deref().unwrap_or_default(),
        &finished.learned,
        per.dropped(),
    );
    Ok((finished, info))
}

/// `grasp serve --perception`: the loaded models, shared by every robot connection
/// ([`grasp_perceive::ModelPool`]: the default is one model, i.e. a mutex;
/// `--perception-sessions N` with `--threads` splits the cores between N robots).
pub struct PerceiverPool(grasp_perceive::ModelPool);

impl PerceiverPool {
    /// Loads `sessions` copies of the model at `path`; frames are timed at `fps`.
    pub fn load(path: &Path, p: &ModelArgs, sessions: usize, fps: f64) -> Result<PerceiverPool> {
        let mut vocab = Vocab::default();
        let models = (0..sessions.max(1))
            .map(|_| Perceiver::load_model(path, p, &mut vocab, false).map(|p| p.model))
            .collect::<Result<Vec<_>>>()?;
        Ok(PerceiverPool(grasp_perceive::ModelPool::new(models, fps)))
    }

    /// The model's class names.
    pub fn class_names(&self) -> Vec<String> {
        self.0.class_names()
    }

    /// The model's predicate names (none for a detector).
    pub fn predicate_names(&self) -> Vec<String> {
        self.0.predicate_names()
    }
}

impl grasp_serve::Perception for PerceiverPool {
    fn perceive(
        &self,
        img: grasp_serve::RgbImage<'_>,
        index: u64,
    ) -> std::result::Result<grasp_core::input::FrameRecord, grasp_serve::ModelError> {
        let f = self
            .0
            .perceive(img.width, img.height, img.rgb, index)
            .map_err(grasp_serve::ModelError::new)?;
        Ok(grasp_core::input::FrameRecord::from_frame(
            &f,
            self.0.vocab(),
        ))
    }
}
