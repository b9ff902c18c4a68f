//! `grasp learn`: Phase I on a stream of frames.

use crate::progress;
use crate::BadInput;
use crate::{write_json, OutputFile};
use anyhow::{anyhow, Context, Result};
use clap::ValueEnum;
use grasp_core::files::write_all_atomic;
use grasp_core::input::{Format, FrameReader, ReaderOptions};
use grasp_core::LayerTable;
use grasp_domain::ReportAction;
use grasp_graph::QsrRules;
use grasp_learn::model::Merge;
use grasp_learn::options::report_extra;
use grasp_learn::{
    ActionModel, ExtractMode, Finished, FromPlace, Grouping, Hint, InputRecord, JsonLines,
    LearnConfig, LearnOptions, Learned, Lift, Pipeline, PipelineError, TimelineOptions,
};
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Clone, Copy, ValueEnum)]
pub enum FormatArg {
    /// Recognize the format from the first frame line.
    Auto,
    /// grasp's JSON Lines frames.
    Native,
    /// REACT / SGG-Benchmark PyTorch post-processor dumps, one JSON per line.
    ReactTorch,
    /// REACT ONNX dumps, one JSON per line.
    ReactOnnx,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum GroupingArg {
    /// One tracker for all detections (class-agnostic OC-SORT).
    All,
    /// One tracker for agents, one for objects.
    AgentsApart,
    /// One tracker per class.
    PerClass,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum MergeArg {
    Exact,
    Sam,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum LiftArg {
    /// The moved object typed by its kind (`?o - movable`): one schema for every class.
    Kind,
    /// The moved object typed by its class (`?o - knife`), as the paper lifts.
    Class,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum FromPlaceArg {
    /// Drop the place an object is taken from when objects of its kind were taken from two
    /// places of the destination's group.
    Any,
    /// Drop it for a destination reached from two places.
    Destination,
    /// Keep it: a schema applies only from the place it was seen taken from.
    Observed,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum QsrRulesArg {
    /// The paper's rules when an agent class is a human's (hand, person), the container
    /// rules otherwise (a robot's gripper).
    Auto,
    /// The paper's (IV-C): one reference object (the best-scored of --reference-class in
    /// each frame), holding by IoU (--holding-iou).
    Paper,
    /// A robot scene's: objects placed in the containers that enclose them (the
    /// reference class and every class seen enclosing another object; each container
    /// an instance, kept by track id), holding by the share of the object's own area the
    /// agent's box covers (--holding-cover), containers never held.
    Containers,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// One action per functional-relation episode (onset to end).
    Episode,
    /// Algorithm 1 literally, at every frame (identical actions merged).
    Literal,
}

/// Learn a PDDL domain from one demonstration.
///
/// Reads frames (detections, optionally with relation scores), builds the
/// multi-layer and continuous scene graphs, extracts actions with Algorithm 1, and
/// writes domain.pddl, problem.pddl, ontology.json and report.json into --out. Nothing
/// is written when the input has an error.
#[derive(clap::Args)]
pub struct Args {
    /// Frames to learn from: a file, or - for standard input. Several demonstrations of one
    /// task: give several files; their actions are merged (see --merge), and the problem and
    /// the report's actions come from the first.
    #[arg(required_unless_present = "print_config")]
    pub frames: Vec<PathBuf>,

    /// How grounded actions become schemas: exact (one schema per distinct lifted action) or
    /// sam (one per lifted effect; preconditions intersected, effects united over all
    /// observations, as safe action-model learning does) [default: exact for one file, sam for several].
    #[arg(long, value_enum)]
    pub merge: Option<MergeArg>,

    /// How schemas are typed: kind (`?o - movable`, class types kept as its subtypes) or class
    /// (`?o - knife`, the paper's lifting) [default: kind].
    #[arg(long, value_enum)]
    pub lift: Option<LiftArg>,

    /// When the place an object is taken from stops being a precondition [default: any].
    #[arg(long, value_enum)]
    pub from_place: Option<FromPlaceArg>,

    /// Delete only the relations seen to end, not the other members of the added
    /// relation's mutex group (the relations towards one reference object that exclude each
    /// other: left_of, right_of, inside, below the plate).
    #[arg(long)]
    pub no_mutex_deletes: bool,

    /// Do not require an add effect to be absent before the action.
    #[arg(long)]
    pub no_negative_preconditions: bool,

    /// Keep the agent `?a` as a schema parameter, although no precondition or effect names
    /// it (the paper's actions have it; the trigger comment names the agent either way).
    #[arg(long)]
    pub agent_parameter: bool,

    /// The paper's settings: --lift class --from-place observed --no-mutex-deletes
    /// --no-negative-preconditions --agent-parameter --slack 0 (flags given too override it).
    #[arg(long)]
    pub paper: bool,

    /// Folder for the outputs (created if missing).
    #[arg(long, short, required_unless_present = "print_config")]
    pub out: Option<PathBuf>,

    /// Input format.
    #[arg(long, value_enum, default_value = "auto")]
    pub format: FormatArg,

    /// Frames per second, when frames carry no time "t" (default: the header's, else 30).
    #[arg(long)]
    pub fps: Option<f64>,

    /// Drop bad objects, relations and out-of-order frames with a warning instead of failing (with --model: keep the 4,096 best detections of a frame that has more, and the frames of a video cut short).
    #[arg(long)]
    pub lenient: bool,

    /// Parameters from a TOML file (the layout of `grasp learn --print-config`); flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,

    /// Print the effective parameters as TOML and exit (FRAMES and --out are not needed).
    #[arg(long)]
    pub print_config: bool,

    /// Object detection score threshold alpha [paper: 0.194].
    #[arg(long)]
    pub alpha: Option<f64>,

    /// State refinement window theta: a change of state is accepted after this many equal observations in a row [paper: 3].
    #[arg(long)]
    pub theta: Option<u32>,

    /// Confidence gain sigma per second since a relation was last seen [paper: 0.5].
    #[arg(long)]
    pub sigma: Option<f64>,

    /// Look-back / look-ahead window zeta of Algorithm 1, in frames [paper: 10].
    #[arg(long)]
    pub zeta: Option<u64>,

    /// Frames Algorithm 1 may look past its zeta windows when the held object has no relation at their edge (episode mode) [default: 30; 0 gives the paper's fixed windows].
    #[arg(long)]
    pub slack: Option<u64>,

    /// Minimum score of the winning predicate of a layer for an edge to exist [default: 0.1].
    #[arg(long)]
    pub rel_threshold: Option<f64>,

    /// Confidence lost per second while a relation is not observed [default: 0.5].
    #[arg(long)]
    pub decay: Option<f64>,

    /// Relations whose confidence falls below this are removed [default: 0.1].
    #[arg(long)]
    pub remove_below: Option<f64>,

    /// Seconds an undetected node is kept before it is removed [default: 2].
    #[arg(long)]
    pub node_ttl: Option<f64>,

    /// Classes whose nodes are agents, comma-separated [default: person,hand; or the header's agent_classes].
    #[arg(long, value_delimiter = ',')]
    pub agent_classes: Option<Vec<String>>,

    /// Which QSR rules make the relations of detection-only input (docs/perception.md, "Relations from boxes") [default: auto].
    #[arg(long, value_enum)]
    pub qsr_rules: Option<QsrRulesArg>,

    /// QSR's reference class: the paper's rules place every object relative to one object of it; the container rules take it as a class of containers from the first frame; "" for none [default: plate].
    #[arg(long)]
    pub reference_class: Option<String>,

    /// QSR's paper rules: an agent holds an object when the IoU of their boxes is at least this [default: 0.1].
    #[arg(long)]
    pub holding_iou: Option<f64>,

    /// QSR's container rules: an agent holds an object when its box covers at least this share of the object's own box [default: 0.5].
    #[arg(long)]
    pub holding_cover: Option<f64>,

    /// Predicate-to-layer table (TOML; see data/layers.toml) [default: the shipped IndoorVG-style table].
    #[arg(long)]
    pub layers: Option<PathBuf>,

    /// How Algorithm 1 is applied.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,

    /// Tracking (streams without ids): which detections share a tracker [default: per-class: one tracker per class].
    #[arg(long, value_enum)]
    pub tracker_grouping: Option<GroupingArg>,

    /// Tracking: detections above this score start tracks [default: 0.5].
    #[arg(long)]
    pub tracker_det_thresh: Option<f64>,

    /// Tracking: frames a lost track is kept [default: 60; at most 10000].
    #[arg(long)]
    pub tracker_max_age: Option<u32>,

    /// Tracking: matches before a new track is output [default: 3; at most 10000].
    #[arg(long)]
    pub tracker_min_hits: Option<u32>,

    /// Also write each action as a JSON line the moment it is emitted (zeta frames after its trigger ends), to a file or - for standard output; for consumers that act while the demonstration is still read.
    #[arg(long)]
    pub actions_jsonl: Option<PathBuf>,

    /// Also write DIR/timeline.jsonl for `grasp view`: the continuous scene graph's refined states with their confidence (run-length encoded), the tracks' boxes every 5 frames when they moved, and each action with its episode and windows; written as the stream is read, with flat memory (several FRAMES: the first demonstration's).
    #[arg(long)]
    pub timeline: bool,

    /// Name of the PDDL domain.
    #[arg(long, default_value = "grasp")]
    pub name: String,

    #[command(flatten)]
    pub perception: crate::cmd::perceive::PerceptionArgs,

    /// No progress bar, no summary on stdout.
    #[arg(long, short)]
    pub quiet: bool,
}

impl Args {
    /// Defaults, then the config file, then the flags.
    pub fn learn_config(&self) -> Result<LearnConfig> {
        let mut c = match &self.config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| BadInput(anyhow!("reading {}: {e}", p.display())))?;
                toml::from_str(&text).map_err(|e| BadInput(anyhow!("{}: {e}", p.display())))?
            }
            None => LearnConfig::default(),
        };
        LearnOptions {
            alpha: self.alpha,
            theta: self.theta,
            sigma: self.sigma,
            zeta: self.zeta,
            slack: self.slack,
            rel_threshold: self.rel_threshold,
            decay: self.decay,
            remove_below: self.remove_below,
            node_ttl: self.node_ttl,
            agent_classes: self.agent_classes.clone(),
            mode: self.mode.map(|m| match m {
                ModeArg::Episode => ExtractMode::Episode,
                ModeArg::Literal => ExtractMode::Literal,
            }),
            tracker_grouping: self.tracker_grouping.map(|g| match g {
                GroupingArg::All => Grouping::All,
                GroupingArg::AgentsApart => Grouping::AgentsApart,
                GroupingArg::PerClass => Grouping::PerClass,
            }),
            tracker_det_thresh: self.tracker_det_thresh,
            tracker_max_age: self.tracker_max_age,
            tracker_min_hits: self.tracker_min_hits,
            paper: self.paper.then_some(true),
            lift: self.lift.map(|l| match l {
                LiftArg::Kind => Lift::Kind,
                LiftArg::Class => Lift::Class,
            }),
            from_place: self.from_place.map(|f| match f {
                FromPlaceArg::Any => FromPlace::Any,
                FromPlaceArg::Destination => FromPlace::Destination,
                FromPlaceArg::Observed => FromPlace::Observed,
            }),
            mutex_deletes: self.no_mutex_deletes.then_some(false),
            negative_preconditions: self.no_negative_preconditions.then_some(false),
            agent_parameter: self.agent_parameter.then_some(true),
            qsr_rules: self.qsr_rules.map(|r| match r {
                QsrRulesArg::Auto => QsrRules::Auto,
                QsrRulesArg::Paper => QsrRules::Paper,
                QsrRulesArg::Containers => QsrRules::Containers,
            }),
            reference_class: self.reference_class.clone(),
            holding_iou: self.holding_iou,
            holding_cover: self.holding_cover,
        }
        .apply(&mut c);
        c.validate().map_err(|e| BadInput(anyhow!("{e}")))?;
        Ok(c)
    }
}

pub fn run(a: Args) -> Result<()> {
    let mut config = a.learn_config()?;
    if a.print_config {
        print!("{}", toml::to_string_pretty(&config)?);
        return Ok(());
    }
    let out_dir = a
        .out
        .clone()
        .ok_or_else(|| BadInput(anyhow!("--out is required")))?;
    if let Some(fps) = a.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(BadInput(anyhow!(
                "--fps {fps}: expected a positive, finite frame rate"
            ))
            .into());
        }
    }
    let table = match &a.layers {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| BadInput(anyhow!("reading {}: {e}", p.display())))?;
            LayerTable::from_toml(&text).map_err(|e| BadInput(anyhow!("{}: {e}", p.display())))?
        }
        None => LayerTable::default_table(),
    };
    let format = match a.format {
        FormatArg::Auto => None,
        FormatArg::Native => Some(Format::Native),
        FormatArg::ReactTorch => Some(Format::ReactTorch),
        FormatArg::ReactOnnx => Some(Format::ReactOnnx),
    };
    let mut online: Option<Box<dyn std::io::Write + Send>> = match &a.actions_jsonl {
        None => None,
        Some(p) if p.as_os_str() == "-" => Some(Box::new(std::io::stdout())),
        Some(p) => Some(Box::new(
            File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
    };
    // The timeline is the first demonstration's, the one the report's actions are from.
    let mut timeline = match a.timeline {
        true => Some(crate::stream_file(&out_dir.join("timeline.jsonl"))?),
        false => None,
    };
    // The header's agent classes apply unless the user named them.
    let agents_given = a.agent_classes.is_some() || a.config.is_some();
    let started = Instant::now();
    let mut vocab = grasp_core::Vocab::default();
    let mut demos: Vec<Learned> = Vec::new();
    let mut inputs = Vec::new();
    let mut hints = Vec::new();
    for (i, path) in a.frames.iter().enumerate() {
        let mut pipeline =
            Pipeline::new(config.clone(), table.clone()).agent_classes_given(agents_given);
        if let (0, Some(t)) = (i, timeline.as_mut()) {
            pipeline = pipeline.timeline(t, TimelineOptions::default());
        }
        if let Some(w) = online.as_mut() {
            pipeline = pipeline.sink(JsonLines(w));
        }
        let (finished, info) = if a.perception.model.is_some() {
            // --model: FRAMES are videos or images, perceived and learned in one stream.
            crate::cmd::perceive::learn_input(
                path,
                &a.perception,
                a.fps,
                a.quiet,
                a.lenient,
                pipeline,
                &mut vocab,
            )?
        } else {
            learn_file(path, &a, format, pipeline, &mut vocab)?
        };
        // The problem is the first demonstration's: only its goal can be empty.
        if let Some(h) = finished.hint {
            if i == 0 || !matches!(h, Hint::EmptyGoal { .. }) {
                hints.push((info.input.clone(), h));
            }
        }
        // A header's agent classes stay for the next input, and the report records them.
        config = finished.config;
        inputs.push(info);
        demos.push(finished.learned);
    }
    let elapsed = started.elapsed();
    let learned = &demos[0];
    let merge = match a.merge {
        Some(MergeArg::Exact) => Merge::Exact,
        Some(MergeArg::Sam) => Merge::Sam,
        None if demos.len() > 1 => Merge::Sam,
        None => Merge::Exact,
    };
    let vocab = &vocab;
    let model = ActionModel::build_with(&demos, vocab, &a.name, merge, &config.model);
    for c in &model.conflicts {
        eprintln!("warning: conflicting observations: {c}");
    }
    for (input, h) in &hints {
        eprintln!("hint: {input}: {h}");
    }
    let extra = report_extra(inputs, merge, elapsed.as_secs_f64(), &config);
    let domain = model.domain.to_string();
    let problem = model.problem.to_string();
    let w_domain = |w: &mut dyn std::io::Write| w.write_all(domain.as_bytes());
    let w_problem = |w: &mut dyn std::io::Write| w.write_all(problem.as_bytes());
    let ontology = model.ontology();
    let report = model.report_lazy(vocab, extra);
    let w_onto = |w: &mut dyn std::io::Write| write_json(w, &ontology);
    let w_report = |w: &mut dyn std::io::Write| write_json(w, &report);
    let files: [OutputFile; 4] = [
        ("domain.pddl", &w_domain),
        ("problem.pddl", &w_problem),
        ("ontology.json", &w_onto),
        ("report.json", &w_report),
    ];
    let mut written = write_all_atomic(&out_dir, &files)
        .with_context(|| format!("writing into {}", out_dir.display()))?;
    if let Some(f) = timeline {
        let path = f.path().to_owned();
        written.push(
            f.commit()
                .with_context(|| format!("writing {}", path.display()))?,
        );
    }

    if !a.quiet {
        // With the action stream on standard output, stdout carries JSON lines only.
        let stream_on_stdout = a
            .actions_jsonl
            .as_ref()
            .is_some_and(|p| p.as_os_str() == "-");
        let mut summary = String::new();
        use std::fmt::Write as _;
        if demos.len() > 1 {
            let merge = match merge {
                Merge::Exact => "exact",
                Merge::Sam => "sam",
            };
            let _ = writeln!(
                summary,
                "{} demonstrations ({} frames, {} actions in all) merged ({merge}) into {} schemas; the first demonstration's actions:",
                demos.len(),
                demos.iter().map(|d| d.frames).sum::<u64>(),
                demos.iter().map(|d| d.actions.len()).sum::<usize>(),
                model.schemas.len()
            );
        }
        let _ = writeln!(
            summary,
            "{} frames, {}, {} ({:.2} s)",
            learned.frames,
            crate::count(model.actions.len(), "action"),
            crate::count(model.schemas.len(), "schema"),
            elapsed.as_secs_f64()
        );
        for i in 0..model.actions.len() {
            let a = model.report_action(i, vocab);
            let _ = writeln!(summary, "  {:>2}. {}", a.index + 1, describe(&a));
        }
        for p in &written {
            let _ = writeln!(summary, "wrote {}", p.display());
        }
        if stream_on_stdout {
            eprint!("{summary}");
        } else {
            print!("{summary}");
        }
    }
    Ok(())
}

/// `schema [frames a-b] trigger: pre -> add, not del` on one line.
pub fn describe(r: &ReportAction) -> String {
    let ts = |v: &[grasp_domain::Atom]| {
        v.iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let a = &r.action;
    let del = if a.del.is_empty() {
        String::new()
    } else {
        format!(", not {}", ts(&a.del))
    };
    format!(
        "{} [frames {}-{}] {}: {} -> {}{}",
        r.schema,
        a.start_frame,
        a.end_frame,
        a.trigger,
        ts(&a.pre),
        ts(&a.add),
        del
    )
}

/// Reads the frames of one FRAMES file (or standard input) into `pipeline`, with the
/// progress bar; returns what was learned and the input's record of the report.
fn learn_file(
    path: &std::path::Path,
    a: &Args,
    format: Option<Format>,
    mut pipeline: Pipeline<'_>,
    vocab: &mut grasp_core::Vocab,
) -> Result<(Finished, InputRecord)> {
    let stdin = path.as_os_str() == "-";
    let label = if stdin {
        "<stdin>".to_owned()
    } else {
        path.display().to_string()
    };
    let (input, total): (Box<dyn std::io::Read>, Option<u64>) = if stdin {
        (Box::new(std::io::stdin().lock()), None)
    } else {
        let f = File::open(path).map_err(|e| BadInput(anyhow!("opening {label}: {e}")))?;
        let n = f.metadata().ok().map(|m| m.len());
        (Box::new(f), n)
    };
    let pb = progress::bar(total, a.quiet);
    let input: Box<dyn BufRead> = Box::new(BufReader::with_capacity(1 << 16, pb.wrap_read(input)));
    let mut reader = FrameReader::with_vocab(
        input,
        ReaderOptions {
            format,
            fps: a.fps,
            lenient: a.lenient,
            ..ReaderOptions::default()
        },
        std::mem::take(vocab),
    );
    let read = pipeline.read(&mut reader, |p| {
        if p.emitted > 0 {
            pb.set_message(crate::count(p.actions, "action"));
        }
    });
    match read {
        Ok(()) => {}
        Err(e @ (PipelineError::Read(_) | PipelineError::Learn(_))) => {
            return Err(BadInput(anyhow!("{label}: {e}")).into())
        }
        Err(e) => return Err(e.into()),
    }
    pb.finish_and_clear();
    if pipeline.learner().is_none() {
        return Err(BadInput(anyhow!("{label}: no frames")).into());
    }
    let finished = pipeline.finish(reader.vocab())?;
    for (kind, n) in &reader.dropped().counts {
        eprintln!(
            "warning: {label}: dropped {n} {kind} (first: {})",
            reader.dropped().first[kind]
        );
    }
    let info = InputRecord::new(
        &label,
        reader.format().map(Format::as_str),
        &finished.learned,
        &reader.dropped().counts,
    );
    *vocab = reader.into_vocab();
    Ok((finished, info))
}
