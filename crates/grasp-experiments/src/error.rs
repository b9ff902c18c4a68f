//! The error of every driver.

/// What can go wrong in an experiment.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A simulated demonstration could not be generated.
    #[error(transparent)]
    Sim(#[from] grasp_sim::SimError),
    /// Phase I failed on a demonstration.
    #[error(transparent)]
    Learn(#[from] grasp_learn::LearnError),
    /// Phase I's pipeline failed on a demonstration (a frame the learner rejected).
    #[error(transparent)]
    Pipeline(#[from] grasp_learn::PipelineError),
    /// Phase II (the orchestrator or its environment) failed.
    #[error(transparent)]
    Run(#[from] grasp_orchestrator::RunError),
    /// The simulated policy bank did not start.
    #[error("starting the bank: {0}")]
    BankStart(Box<dyn std::error::Error + Send + Sync>),
    /// The simulated robot's served episode failed (`grasp serve` refused or broke).
    #[error("served episode: {0}")]
    Robot(#[from] grasp_sim_robot::robot::RobotError),
    /// The simulated policy bank did not stop cleanly.
    #[error(transparent)]
    BankStop(#[from] grasp_openpi::ServerError),
    /// The true dinner-table domain did not parse.
    #[error("reference: {0}")]
    Reference(grasp_plan::ParseError),
    /// A learned domain could not be scored literal by literal (a bound of the scorer).
    #[error(transparent)]
    Score(#[from] grasp_eval::ScoreError),
    /// A learned domain could not be scored at the transition level.
    #[error(transparent)]
    Transitions(#[from] grasp_eval::TransitionError),
    /// The SAM baseline could not be run.
    #[error(transparent)]
    Sam(#[from] crate::sam::SamError),
    /// The report a child `grasp learn` wrote did not read.
    #[error(transparent)]
    Report(#[from] grasp_domain::ReportError),
    /// Too few objects for the synthetic stream (person, table, shelf and an item).
    #[error("{0} objects: need at least 4 (person, table, shelf, one item)")]
    TooFewObjects(usize),
    /// The stream did not read (the floor of the stream benchmark reads it in-process).
    #[error("reading the stream: {0}")]
    Input(#[from] grasp_core::input::InputError),
    /// The child `grasp learn` did not start.
    #[error("starting grasp learn: {0}")]
    Spawn(std::io::Error),
    /// Waiting for the child failed.
    #[error("wait4 failed: {0}")]
    Wait(std::io::Error),
    /// The child `grasp learn` exited with an error.
    #[error("grasp learn failed (status {0})")]
    ChildFailed(i32),
    /// An output file could not be created.
    #[error("creating {}: {source}", path.display())]
    Create {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file or the async runtime failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A worker task panicked or was cancelled.
    #[error("worker task: {0}")]
    Join(#[from] tokio::task::JoinError),
}

/// The result of a driver.
pub type Result<T, E = Error> = std::result::Result<T, E>;
