//! `Learner` and `learn_file`: grasp-learn's streaming Phase I (paper III: multi-layer and
//! continuous scene graphs, Algorithm 1), read by grasp-core's frame reader, with the
//! parameters, messages and outputs of `grasp learn`.

use crate::frame::{PyDe, PyDeError};
use crate::signals;
use grasp_core::input::{Format, FrameReader, FrameRecord, ReaderOptions};
use grasp_core::{LayerTable, Vocab};
use grasp_learn::model::Merge;
use grasp_learn::options::report_extra;
use grasp_learn::{ActionModel, InputRecord, LearnConfig, LearnOptions, Pipeline};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

/// What a learner is made of before its first frame.
struct Setup {
    config: LearnConfig,
    table: LayerTable,
    /// The header's agent classes apply (none were given, as in `grasp learn`).
    header_agents: bool,
    name: String,
    opts: ReaderOptions,
}

fn bad(m: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(m.to_string())
}

fn format_of(s: &str) -> PyResult<Option<Format>> {
    Ok(match s {
        "auto" => None,
        "native" => Some(Format::Native),
        "react-torch" | "react_torch" => Some(Format::ReactTorch),
        "react-onnx" | "react_onnx" => Some(Format::ReactOnnx),
        other => {
            return Err(bad(format!(
            "format = {other:?}: expected \"auto\", \"native\", \"react-torch\" or \"react-onnx\""
        )))
        }
    })
}

/// Defaults, then the TOML file `config`, then `options` (a JSON object of `grasp learn`'s
/// flag names), checked as the command line checks them.
fn setup(
    options: &str,
    format: &str,
    fps: Option<f64>,
    lenient: bool,
    layers: Option<PathBuf>,
    config: Option<PathBuf>,
    name: String,
) -> PyResult<Setup> {
    // The error names the key (`lift: unknown variant ...`), as a flag's error names it.
    let opts: LearnOptions =
        serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(options))
            .map_err(|e| match e.path().to_string() {
                p if p == "." => bad(e.inner()),
                p => bad(format!("{p}: {}", e.inner())),
            })?;
    let mut c = match &config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| bad(format!("reading {}: {e}", p.display())))?;
            toml::from_str(&text).map_err(|e| bad(format!("{}: {e}", p.display())))?
        }
        None => LearnConfig::default(),
    };
    opts.apply(&mut c);
    c.validate().map_err(bad)?;
    if let Some(f) = fps {
        if !(f.is_finite() && f > 0.0) {
            return Err(bad(format!(
                "fps = {f}: expected a positive, finite frame rate"
            )));
        }
    }
    let table = match &layers {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| bad(format!("reading {}: {e}", p.display())))?;
            LayerTable::from_toml(&text).map_err(|e| bad(format!("{}: {e}", p.display())))?
        }
        None => LayerTable::default_table(),
    };
    Ok(Setup {
        header_agents: opts.agent_classes.is_none() && config.is_none(),
        config: c,
        table,
        name,
        opts: ReaderOptions {
            format: format_of(format)?,
            fps,
            lenient,
            ..ReaderOptions::default()
        },
    })
}

/// One stream being learned: the reader (its line count, header and vocabulary) and
/// the Phase I pipeline `grasp learn` drives (the header's rules applied at the first
/// frame as there).
struct Session<R> {
    setup: Setup,
    reader: FrameReader<R>,
    pipeline: Pipeline<'static>,
    label: String,
    started: Instant,
    /// The record pushed dicts are read into, reused from frame to frame.
    record: FrameRecord,
}

impl<R: BufRead> Session<R> {
    fn new(setup: Setup, input: R, label: String) -> Self {
        let reader = FrameReader::new(input, setup.opts.clone());
        let pipeline = Pipeline::new(setup.config.clone(), setup.table.clone())
            .agent_classes_given(!setup.header_agents);
        Self {
            setup,
            reader,
            pipeline,
            label,
            started: Instant::now(),
            record: FrameRecord::new(),
        }
    }

    /// Feeds one frame; returns how many actions it emitted.
    fn push(&mut self, mut frame: grasp_core::Frame) -> Result<usize, String> {
        if self.pipeline.learner().is_none() {
            self.pipeline.header(self.reader.header());
        }
        self.pipeline
            .push(&mut frame, self.reader.vocab_mut())
            .map(<[_]>::len)
            .map_err(|e| format!("{}: {e}", self.label))
    }

    /// The last `n` actions as action-stream records (JSON).
    fn stream(&self, n: usize) -> Vec<String> {
        self.pipeline
            .emitted_stream(n, self.reader.vocab())
            .iter()
            .map(|a| serde_json::to_string(a).unwrap_or_default())
            .collect()
    }

    /// Ends the stream: the four outputs of `grasp learn`, as text.
    fn finish(self) -> Result<PyLearnResult, String> {
        if self.pipeline.learner().is_none() {
            return Err(format!("{}: no frames", self.label));
        }
        let finished = self
            .pipeline
            .finish(self.reader.vocab())
            .map_err(|e| format!("{}: {e}", self.label))?;
        let (learned, config) = (finished.learned, finished.config);
        let elapsed = self.started.elapsed();
        let inputs = vec![InputRecord::new(
            &self.label,
            self.reader.format().map(Format::as_str),
            &learned,
            &self.reader.dropped().counts,
        )];
        let warnings = self
            .reader
            .dropped()
            .counts
            .iter()
            .map(|(kind, n)| {
                format!(
                    "{}: dropped {n} {kind} (first: {})",
                    self.label,
                    self.reader.dropped().first[kind]
                )
            })
            .collect();
        let vocab: Vocab = self.reader.into_vocab();
        let merge = Merge::Exact;
        let model = ActionModel::build_with(
            std::slice::from_ref(&learned),
            &vocab,
            &self.setup.name,
            merge,
            &config.model,
        );
        let extra = report_extra(inputs, merge, elapsed.as_secs_f64(), &config);
        Ok(PyLearnResult {
            domain: model.domain.to_string(),
            problem: model.problem.to_string(),
            ontology_json: pretty(&model.ontology()),
            report_json: pretty(&model.report_lazy(&vocab, extra)),
            warnings,
        })
    }
}

/// Pretty JSON and a newline, as `grasp learn` writes its JSON files.
fn pretty<T: serde::Serialize>(v: &T) -> String {
    let mut s = serde_json::to_string_pretty(v).unwrap_or_default();
    s.push('\n');
    s
}

/// The streaming learner (`grasp.Learner` wraps it).
#[pyclass(module = "grasp._native", name = "Learner")]
pub struct PyLearner {
    // A Python object may be shared between threads; the methods take `&mut self`, so
    // the lock is never contended (`get_mut`).
    session: Mutex<Option<Session<std::io::Empty>>>,
}

impl PyLearner {
    fn session(&mut self) -> &mut Option<Session<std::io::Empty>> {
        self.session
            .get_mut()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[pymethods]
impl PyLearner {
    #[new]
    #[pyo3(signature = (options="{}", format="auto", fps=None, lenient=false, layers=None, config=None, name="grasp".to_owned(), label="<frames>".to_owned()))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        options: &str,
        format: &str,
        fps: Option<f64>,
        lenient: bool,
        layers: Option<PathBuf>,
        config: Option<PathBuf>,
        name: String,
        label: String,
    ) -> PyResult<Self> {
        let s = setup(options, format, fps, lenient, layers, config, name)?;
        Ok(Self {
            session: Mutex::new(Some(Session::new(s, std::io::empty(), label))),
        })
    }

    /// Feeds one line of the stream (a frame, or the header first); returns the actions
    /// emitted at this frame as action-stream JSON records.
    fn push_line(&mut self, py: Python<'_>, line: &[u8]) -> PyResult<Vec<String>> {
        let s = self
            .session()
            .as_mut()
            .ok_or_else(|| bad("the learner is finished"))?;
        let r: Result<Vec<String>, String> = py.detach(|| {
            let frame = match s.reader.push_line(line) {
                Ok(Some(f)) => f,
                Ok(None) => return Ok(Vec::new()),
                Err(e) => return Err(format!("{}: {e}", s.label)),
            };
            let n = s.push(frame)?;
            Ok(s.stream(n))
        });
        r.map_err(|e| {
            // A rejected frame ends the stream, as it ends `grasp learn`.
            *self.session() = None;
            bad(e)
        })
    }

    /// Feeds one frame given as a Python object (a dict in the native contract, numpy
    /// values in it taken; a header dict first is allowed), read straight into the
    /// reader's record (no JSON text); returns the actions emitted at this frame as
    /// action-stream JSON records. A `TypeError` for what `json.dumps` could not write,
    /// which leaves the stream as it was; any other fault ends it.
    fn push(&mut self, py: Python<'_>, frame: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
        let s = self
            .session()
            .as_mut()
            .ok_or_else(|| bad("the learner is finished"))?;
        // A REACT dump is read as a JSON value; a native frame as a record.
        let mut rec = std::mem::take(&mut s.record);
        let filled = rec.fill(PyDe::new(frame));
        let value = match filled {
            Ok(()) if s.reader.builder().wants_value(&rec) => {
                Some(serde::Deserialize::deserialize(PyDe::new(frame)))
            }
            Ok(()) => None,
            Err(e) => Some(Err(e)),
        };
        let value: Option<Result<serde_json::Value, PyDeError>> = value;
        let r: Result<Vec<String>, String> = match value {
            Some(Err(PyDeError::Py(e))) => {
                s.record = rec;
                return Err(e);
            }
            Some(Err(PyDeError::Json(m))) => {
                let e = s.reader.builder_mut().push_invalid_json(m);
                Err(format!("{}: {e}", s.label))
            }
            Some(Ok(v)) => py.detach(|| match s.reader.builder_mut().push_value(&v) {
                Ok(Some(f)) => s.push(f).map(|n| s.stream(n)),
                Ok(None) => Ok(Vec::new()),
                Err(e) => Err(format!("{}: {e}", s.label)),
            }),
            None => py.detach(|| match s.reader.builder_mut().push_record(&rec) {
                Ok(Some(f)) => s.push(f).map(|n| s.stream(n)),
                Ok(None) => Ok(Vec::new()),
                Err(e) => Err(format!("{}: {e}", s.label)),
            }),
        };
        if let Some(s) = self.session().as_mut() {
            s.record = rec;
        }
        r.map_err(|e| {
            // A rejected frame ends the stream, as it ends `grasp learn`.
            *self.session() = None;
            bad(e)
        })
    }

    /// Frames learned from so far.
    #[getter]
    fn frames(&mut self) -> u64 {
        self.session().as_ref().map_or(0, |s| s.pipeline.frames())
    }

    /// Ends the stream and returns the outputs.
    fn finish(&mut self, py: Python<'_>) -> PyResult<PyLearnResult> {
        let s = self
            .session()
            .take()
            .ok_or_else(|| bad("the learner is finished"))?;
        py.detach(|| s.finish()).map_err(bad)
    }
}

/// What `grasp learn` writes, as text: `domain.pddl`, `problem.pddl`, `ontology.json`,
/// `report.json`; and the warnings it prints.
#[pyclass(module = "grasp._native", name = "LearnResult", frozen, get_all)]
pub struct PyLearnResult {
    /// `domain.pddl`.
    pub domain: String,
    /// `problem.pddl`.
    pub problem: String,
    /// `ontology.json`.
    pub ontology_json: String,
    /// `report.json`.
    pub report_json: String,
    /// What a lenient reader dropped, one line per kind.
    pub warnings: Vec<String>,
}

#[pymethods]
impl PyLearnResult {
    /// Writes the four files into `out` (created if missing), whole or not at all.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<Vec<PathBuf>> {
        py.detach(|| {
            let w = |s: &str| {
                let s = s.to_owned();
                move |w: &mut dyn std::io::Write| w.write_all(s.as_bytes())
            };
            let (d, p, o, r) = (
                w(&self.domain),
                w(&self.problem),
                w(&self.ontology_json),
                w(&self.report_json),
            );
            let files: [grasp_core::files::OutputFile<'_>; 4] = [
                ("domain.pddl", &d),
                ("problem.pddl", &p),
                ("ontology.json", &o),
                ("report.json", &r),
            ];
            grasp_core::files::write_all_atomic(&out, &files)
        })
        .map_err(|e| PyOSError::new_err(format!("writing into {}: {e}", out.display())))
    }
}

/// Learns from a whole file of frames, the GIL released throughout; Ctrl-C while a read
/// waits (a FIFO) raises `KeyboardInterrupt` within a moment.
#[pyfunction]
#[pyo3(signature = (path, options="{}", format="auto", fps=None, lenient=false, layers=None, config=None, name="grasp".to_owned()))]
#[allow(clippy::too_many_arguments)]
pub fn learn_file(
    py: Python<'_>,
    path: PathBuf,
    options: &str,
    format: &str,
    fps: Option<f64>,
    lenient: bool,
    layers: Option<PathBuf>,
    config: Option<PathBuf>,
    name: String,
) -> PyResult<PyLearnResult> {
    let s = setup(options, format, fps, lenient, layers, config, name)?;
    let label = path.display().to_string();
    // Ctrl-C while a read (or the open of a FIFO) waits: the exception Python's handler
    // raised, which ends the read and is raised in place of the reader's error.
    let raised = signals::Raised::default();
    let r: Result<PyLearnResult, PyErr> = py.detach(|| {
        let f = signals::open(&path, &raised)
            .map_err(|e| PyOSError::new_err(format!("opening {label}: {e}")))?;
        let input = BufReader::with_capacity(1 << 16, signals::SignalRead::new(f, &raised));
        let mut sess = Session::new(s, input, label);
        while let Some(frame) = sess.reader.next() {
            let frame = frame.map_err(|e| bad(format!("{}: {e}", sess.label)))?;
            sess.push(frame).map_err(bad)?;
        }
        sess.finish().map_err(bad)
    });
    let raised = raised
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    match raised {
        Some(e) => Err(e),
        None => r,
    }
}

/// The default parameters (the paper's where it gives one) as TOML, the layout of
/// `grasp learn --print-config`.
#[pyfunction]
pub fn default_config() -> PyResult<String> {
    toml::to_string_pretty(&LearnConfig::default()).map_err(bad)
}
