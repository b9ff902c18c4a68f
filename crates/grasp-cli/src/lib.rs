//! `grasp`: one subcommand per job. The libraries return typed errors; this crate
//! owns the messages and exit codes (0 success, 1 failure, 2 bad usage or input). The
//! binary (`main.rs`) calls [`main_from`]; the Python package's `grasp` command is this
//! binary, shipped as the `grasp-cli` wheel (`python/grasp-cli`).

mod cmd;
mod progress;

/// `n` and the noun, plural unless `n` is 1: `1 action`, `3 actions`.
pub(crate) fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "grasp",
    version,
    about = "Learn a task from one demonstration as a PDDL domain (GraSP-VLA Phase I) and reproduce it with a bank of skill policies (Phase II).",
    long_about = None,
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The built-in default: learn the simulated dinner-table demonstration end to end.
    Demo(cmd::demo::Args),
    /// Learn a PDDL domain, problem, ontology and action report from a stream of frames.
    Learn(Box<cmd::learn::Args>),
    /// Run a scene-graph or detector model (ONNX) on a video, images or an image stream: frames out.
    Perceive(Box<cmd::perceive::Args>),
    /// Track MOTChallenge detections with OC-SORT (det.txt in, tracks out).
    Track(cmd::track::Args),
    /// Write a simulated demonstration (frames) and its ground truth to files.
    Sim(cmd::sim::Args),
    /// Score learned actions (report.json) against the ground truth (truth.json).
    Eval(cmd::eval::Args),
    /// The policy bank: serve skill policies over the openpi protocol.
    Bank(cmd::bank::Args),
    /// Phase II: reproduce learned actions with the skills of a policy bank.
    Run(cmd::run::Args),
    /// Phase II on a real robot: serve the learned task as one policy on the openpi protocol.
    Serve(Box<cmd::serve::Args>),
    /// The simulated table as a robot driving `grasp serve`.
    SimRobot(cmd::sim_robot::Args),
    /// Plan with a learned domain (output for VAL's Validate; exit 11 when unsolvable).
    Plan(cmd::plan::Args),
    /// Measure speed and memory against a baseline in the same run.
    Bench(cmd::bench::Args),
    /// Write one self-contained HTML page of a run: scene graph timeline, actions, objects, domain, Phase II.
    View(cmd::view::Args),
}

/// Writes one output file whole or not at all (through a temporary file in its folder).
///
/// # Errors
///
/// [`BadInput`] when `path` names no file; the write's error, with the path, when the
/// temporary file cannot be written or renamed.
pub fn write_file(
    path: &std::path::Path,
    write: &dyn Fn(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| BadInput(anyhow::anyhow!("{}: not a file name", path.display())))?
        .to_string_lossy()
        .into_owned();
    grasp_core::files::write_all_atomic(dir, &[(&name, write)])
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Starts one output file written as a stream goes
/// ([`grasp_core::files::StreamFile`]: renamed into place at its commit, written
/// through when it is a device or FIFO).
///
/// # Errors
///
/// [`BadInput`] when `path` names no file; the error of creating it, with the path.
pub fn stream_file(path: &std::path::Path) -> anyhow::Result<grasp_core::files::StreamFile> {
    use anyhow::Context;
    if path.file_name().is_none() {
        return Err(BadInput(anyhow::anyhow!("{}: not a file name", path.display())).into());
    }
    grasp_core::files::StreamFile::create(path)
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes `value` as pretty JSON and a newline (the JSON outputs of every subcommand).
///
/// # Errors
///
/// The writer's error, or serde_json's when `value` cannot be serialized.
pub fn write_json<T: serde::Serialize>(
    w: &mut dyn std::io::Write,
    value: &T,
) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, value)?;
    w.write_all(b"\n")
}

/// One output file of a folder: its name and how to write it.
pub type OutputFile<'a> = (
    &'a str,
    &'a dyn Fn(&mut dyn std::io::Write) -> std::io::Result<()>,
);

/// An error whose exit code is 2: the input or the usage was wrong.
#[derive(Debug)]
pub struct BadInput(pub anyhow::Error);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&chain_text(&self.0))
    }
}

impl std::error::Error for BadInput {}

/// An error with its own exit code (`grasp plan`: 11 unsolvable, 12 limit reached).
#[derive(Debug)]
pub struct ExitWith(pub u8, pub anyhow::Error);

impl std::fmt::Display for ExitWith {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&chain_text(&self.1))
    }
}

/// An error and its causes on one line, `outer: inner: ...` as anyhow's `{:#}` prints
/// them, but each text once: a cause whose text its wrapper's message already ends with
/// (a `#[error("...: {source}")]` that is also the error's `source`) is left out.
pub fn chain_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if s.is_empty() || out.ends_with(&s) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&s);
    }
    out
}

impl std::error::Error for ExitWith {}

/// Checks the command line `args` (the program name first) against the `grasp` command's
/// subcommands and flags without running it. The guide's test runs every `grasp` command
/// that `README.md` and `docs/` show through it.
///
/// # Errors
///
/// The error clap would print for that command line (help and version requests too).
pub fn check_args<I, T>(args: I) -> Result<(), clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    Cli::try_parse_from(args).map(|_| ())
}

/// The `grasp` command's definition (subcommands, flags, help texts), for tools and tests
/// that read it: the guide's test checks every flag the pages name against it.
pub fn command() -> clap::Command {
    <Cli as clap::CommandFactory>::command()
}

/// Runs the command line `args` (the program name first) as the `grasp` binary does:
/// messages on standard output and error, the exit code returned.
pub fn main_from<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            // What `Cli::parse` does, without leaving the process: help and version on
            // standard output (exit 0), usage errors on standard error (exit 2).
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let result = match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Learn(a) => cmd::learn::run(*a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Perceive(a) => cmd::perceive::run(*a),
        Command::Track(a) => cmd::track::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Bank(a) => cmd::bank::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Plan(a) => cmd::plan::run(a),
        Command::View(a) => cmd::view::run(a),
        Command::Serve(a) => cmd::serve::run(*a),
        Command::SimRobot(a) => cmd::sim_robot::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", chain_text(&e));
            if let Some(ExitWith(code, _)) = e.downcast_ref::<ExitWith>() {
                *code
            } else if e.downcast_ref::<BadInput>().is_some() {
                2
            } else {
                1
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// As thiserror's `#[error("cannot read {path}: {source}")]` with a `source` field.
    #[derive(Debug)]
    struct Wrapper {
        path: &'static str,
        source: std::io::Error,
    }

    impl std::fmt::Display for Wrapper {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "cannot read {}: {}", self.path, self.source)
        }
    }

    impl std::error::Error for Wrapper {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    /// Issue 25 row 14: a wrapper whose message carries its source's text, and which
    /// is also the source, printed the clause twice through anyhow's `{:#}`.
    #[test]
    fn each_cause_is_printed_once() {
        let io = || std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(Wrapper {
            path: "d.pddl",
            source: io(),
        })
        .context("frame 3");
        assert_eq!(
            format!("{e:#}"),
            "frame 3: cannot read d.pddl: no such file: no such file"
        );
        assert_eq!(chain_text(&e), "frame 3: cannot read d.pddl: no such file");
        // Through BadInput, and causes that are not repeated are all kept.
        let e = anyhow::Error::new(BadInput(anyhow::Error::new(io()).context("opening x")))
            .context("input 1");
        assert_eq!(chain_text(&e), "input 1: opening x: no such file");
    }
}
