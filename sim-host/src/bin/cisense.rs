//! The `cisense` command line (see `cisense --help`).
fn main() -> std::process::ExitCode {
    // Log records (the runtime's too) to stderr, filtered by RUST_LOG (default: errors only).
    env_logger::init();
    cisense_sim_host::cli::main()
}
