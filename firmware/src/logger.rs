//! The firmware's `log` logger: records from the runtime (rejected frames and requests with
//! their typed errors, the weights loaded with dimensions and CRC, shield replacements) go to
//! semihosting stderr as `cisense-fw: [LEVEL] target: message`, like the firmware's own
//! diagnostics (never to UART0, which carries only frames). The level filter is `Info` at run
//! time (shield replacements are `Debug`); the `log-off` feature compiles every record out.
use crate::hw::semi::heprintln;
use log::{LevelFilter, Log, Metadata, Record};

struct Semihosting;

impl Log for Semihosting {
    fn enabled(&self, m: &Metadata) -> bool {
        m.level() <= log::max_level()
    }

    fn log(&self, r: &Record) {
        if self.enabled(r.metadata()) {
            heprintln!("cisense-fw: [{}] {}: {}", r.level(), r.target(), r.args());
        }
    }

    fn flush(&self) {}
}

static LOGGER: Semihosting = Semihosting;

/// Installs the logger; call once at boot, before anything logs.
pub fn init() {
    // SAFETY: called once at boot on the only core with interrupts unused, before any other
    // code touches the logger (ARMv6-M and RV32IMC have no atomic swap for `set_logger`).
    unsafe {
        let _ = log::set_logger_racy(&LOGGER);
        log::set_max_level_racy(LevelFilter::Info);
    }
}
