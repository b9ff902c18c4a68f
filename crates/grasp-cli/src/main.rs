//! The `grasp` binary: the command line of [`grasp_cli`].

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(grasp_cli::main_from(std::env::args_os()))
}
