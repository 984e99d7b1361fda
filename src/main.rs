//! The `zoo` command line.

// Counts allocations only while `zoo::memory` measures one env (the memory check of a run).
#[global_allocator]
static ALLOCATOR: zoo::memory::Counting = zoo::memory::Counting;

fn main() -> std::process::ExitCode {
    zoo::cli::main_with(std::env::args_os())
}
