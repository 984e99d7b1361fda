//! The `zoo` command line.

fn main() -> std::process::ExitCode {
    zoo::cli::main_with(std::env::args_os())
}
