//! Shared helpers for the workspace tests: finding QEMU and building the firmware once.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The emulator the firmware runs under (Debian's `qemu-system-arm`, machine `mps2-an386`).
pub const QEMU: &str = "qemu-system-arm";

/// Whether CI is set (then a missing QEMU is a failure, not a skip).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

/// `true` when QEMU is there; `false` (skip, with a message) when it is not and CI is not set.
pub fn qemu_or_skip(test: &str) -> bool {
    let ok = Command::new(QEMU)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            !in_ci(),
            "{QEMU} not found but CI is set: scripts/test.sh installs it (apt-get install qemu-system-arm)"
        );
        eprintln!("SKIPPED {test}: {QEMU} not found (apt-get install qemu-system-arm); set CI=true to make this a failure");
    }
    ok
}

/// Builds the firmware (release, its own target dir, the default blob: `CISENSE_BLOB` is
/// ignored so every test links the same bytes) once per test binary and returns the ELF.
pub fn firmware() -> &'static Path {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware");
        let target = dir.join("target");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(&dir)
            .args(["build", "--release", "--locked"])
            .env("CARGO_TARGET_DIR", &target)
            .env_remove("RUSTFLAGS")
            .env_remove("CARGO_BUILD_TARGET")
            .env_remove("CISENSE_BLOB")
            .status()
            .expect("run cargo for the firmware");
        assert!(status.success(), "firmware build failed");
        let elf = target.join("thumbv7em-none-eabihf/release/cisense-firmware");
        assert!(elf.exists(), "no firmware at {}", elf.display());
        elf
    })
}
