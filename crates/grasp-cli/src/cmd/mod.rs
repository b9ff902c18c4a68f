pub mod bank;
pub mod bench;
pub mod demo;
pub mod eval;
pub mod learn;
pub mod perceive;
pub mod plan;
pub mod run;
pub mod serve;
pub mod sim;
pub mod sim_robot;
pub mod track;
pub mod view;

/// The simulated skills' outcomes of `--perfect-skills` (every skill works) or the
/// simulator's default success rates, for the commands that serve the `sim` backend.
pub(crate) fn sim_outcomes(perfect_skills: bool) -> grasp_sim::OutcomeModel {
    if perfect_skills {
        grasp_sim::OutcomeModel::perfect()
    } else {
        grasp_sim::OutcomeModel::default()
    }
}
