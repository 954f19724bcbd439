//! `cisense-robot`: one team's robot computers as a std process speaking the wire protocol on
//! stdin/stdout (see `cisense_sim_host::hil::robot`).
fn main() -> std::process::ExitCode {
    // Log records (the runtime's too) to stderr, filtered by RUST_LOG (default: errors only).
    env_logger::init();
    cisense_sim_host::hil::robot::main()
}
