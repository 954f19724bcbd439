//! The emulated boards the firmware (`firmware/`) runs on under QEMU: for each, the rustc
//! target and cargo feature it is built with, where the ELF lands, and the QEMU command line.
//! One table, used by `cisense hil --target qemu --board …`, the workspace tests and (in bash)
//! `scripts/firmware-build.sh`.
use std::path::{Path, PathBuf};
use std::process::Command;

/// An emulated board (`firmware/boards/<name>.x` is its memory map).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Board {
    /// Cortex-M4F, `mps2-an386` (thumbv7em-none-eabihf): the reference board.
    #[cfg_attr(feature = "cli", value(name = "mps2-an386"))]
    Mps2An386,
    /// Cortex-M7, `mps2-an500` (thumbv7em-none-eabihf, the same memory map).
    #[cfg_attr(feature = "cli", value(name = "mps2-an500"))]
    Mps2An500,
    /// Cortex-M33, `mps2-an505` (thumbv8m.main-none-eabihf, `-C target-cpu=cortex-m33`),
    /// booting Secure.
    #[cfg_attr(feature = "cli", value(name = "mps2-an505"))]
    Mps2An505,
    /// Cortex-M55, `mps3-an547` (thumbv8m.main-none-eabihf, `-C target-cpu=cortex-m55`).
    #[cfg_attr(feature = "cli", value(name = "mps3-an547"))]
    Mps3An547,
    /// Cortex-M3, `mps2-an385` (thumbv7m-none-eabi, no FPU).
    #[cfg_attr(feature = "cli", value(name = "mps2-an385"))]
    Mps2An385,
    /// The Cortex-M0+ build (thumbv6m-none-eabi) run on `mps2-an385`'s M3: ARMv6-M code is a
    /// subset of ARMv7-M, so this executes the M0+ instruction stream (QEMU has no MPS2 M0+).
    #[cfg_attr(feature = "cli", value(name = "mps2-an385-v6m"))]
    Mps2An385V6m,
    /// RV32IMAC, `qemu-system-riscv32 -machine virt` (riscv32imac-unknown-none-elf).
    #[cfg_attr(feature = "cli", value(name = "riscv-virt"))]
    RiscvVirt,
}

impl Board {
    /// Every board.
    pub const ALL: [Board; 7] = [
        Board::Mps2An386,
        Board::Mps2An500,
        Board::Mps2An505,
        Board::Mps3An547,
        Board::Mps2An385,
        Board::Mps2An385V6m,
        Board::RiscvVirt,
    ];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Board::Mps2An386 => "mps2-an386",
            Board::Mps2An500 => "mps2-an500",
            Board::Mps2An505 => "mps2-an505",
            Board::Mps3An547 => "mps3-an547",
            Board::Mps2An385 => "mps2-an385",
            Board::Mps2An385V6m => "mps2-an385-v6m",
            Board::RiscvVirt => "riscv-virt",
        }
    }

    /// The core, in words.
    pub fn core(self) -> &'static str {
        match self {
            Board::Mps2An386 => "Cortex-M4F",
            Board::Mps2An500 => "Cortex-M7",
            Board::Mps2An505 => "Cortex-M33",
            Board::Mps3An547 => "Cortex-M55",
            Board::Mps2An385 => "Cortex-M3",
            Board::Mps2An385V6m => "Cortex-M0+ code on M3",
            Board::RiscvVirt => "RV32IMAC",
        }
    }

    /// The rustc target triple.
    pub fn target(self) -> &'static str {
        match self {
            Board::Mps2An386 | Board::Mps2An500 => "thumbv7em-none-eabihf",
            Board::Mps2An505 | Board::Mps3An547 => "thumbv8m.main-none-eabihf",
            Board::Mps2An385 => "thumbv7m-none-eabi",
            Board::Mps2An385V6m => "thumbv6m-none-eabi",
            Board::RiscvVirt => "riscv32imac-unknown-none-elf",
        }
    }

    /// The firmware's cargo feature (its memory map and UART).
    pub fn feature(self) -> &'static str {
        match self {
            Board::Mps2An385V6m => "mps2-an385",
            b => b.name(),
        }
    }

    /// RUSTFLAGS of the build: the M33's DSP extension (SMLAD) and the M55's vector unit need
    /// their CPU named (thumbv8m.main alone has neither).
    pub fn rustflags(self) -> &'static str {
        match self {
            Board::Mps2An505 => "-C target-cpu=cortex-m33",
            Board::Mps3An547 => "-C target-cpu=cortex-m55",
            _ => "",
        }
    }

    /// Cargo's target directory, relative to `firmware/`: builds with other RUSTFLAGS get
    /// their own, so switching boards does not rebuild the dependencies; the RISC-V board has
    /// its own too, so that `scripts/firmware-build.sh` builds it beside the Arm boards (cargo
    /// locks a target directory for one build at a time).
    pub fn target_dir(self) -> &'static str {
        match self {
            Board::Mps2An505 => "target/m33",
            Board::Mps3An547 => "target/m55",
            Board::RiscvVirt => "target/rv32",
            _ => "target",
        }
    }

    /// Where `scripts/firmware-build.sh` and the tests leave this board's ELF, relative to the
    /// repository root (boards sharing a target triple would overwrite cargo's own output).
    pub fn elf(self) -> PathBuf {
        PathBuf::from(format!("firmware/target/boards/{}.elf", self.name()))
    }

    /// The emulator.
    pub fn qemu(self) -> &'static str {
        match self {
            Board::RiscvVirt => "qemu-system-riscv32",
            _ => "qemu-system-arm",
        }
    }

    /// QEMU's `-machine` and `-cpu`.
    pub fn machine_cpu(self) -> (&'static str, &'static str) {
        match self {
            Board::Mps2An386 => ("mps2-an386", "cortex-m4"),
            Board::Mps2An500 => ("mps2-an500", "cortex-m7"),
            Board::Mps2An505 => ("mps2-an505", "cortex-m33"),
            Board::Mps3An547 => ("mps3-an547", "cortex-m55"),
            Board::Mps2An385 | Board::Mps2An385V6m => ("mps2-an385", "cortex-m3"),
            Board::RiscvVirt => ("virt", "rv32"),
        }
    }

    /// The firmware in `mode` (`selftest`, `serve`, `bench`) on this board: UART0 on stdio
    /// (`-serial stdio`, not `-nographic`, whose monitor would eat `0x01` bytes), semihosting
    /// (the firmware's diagnostics) on stderr.
    pub fn qemu_command(self, elf: &Path, mode: &str) -> Command {
        let (machine, cpu) = self.machine_cpu();
        let mut c = Command::new(self.qemu());
        c.args(["-machine", machine, "-cpu", cpu]);
        if self == Board::RiscvVirt {
            c.args(["-bios", "none"]);
        }
        c.args(["-display", "none", "-monitor", "none", "-serial", "stdio"])
            .args(["-semihosting-config", "enable=on,target=native"])
            .arg("-kernel")
            .arg(elf)
            .args(["-append", mode]);
        c
    }

    /// `cargo build` of this board's firmware, to run in `firmware/`; the ELF then lies at
    /// `firmware/<target_dir>/<target>/release/cisense-firmware` (copy it to [`Board::elf`]).
    pub fn cargo_build(self, cargo: &std::ffi::OsStr) -> Command {
        let mut c = Command::new(cargo);
        c.args(["build", "--release", "--locked", "--target", self.target()])
            .args(["--features", self.feature()])
            .env("CARGO_TARGET_DIR", self.target_dir())
            .env("RUSTFLAGS", self.rustflags())
            .env_remove("CARGO_ENCODED_RUSTFLAGS")
            .env_remove("CARGO_BUILD_TARGET");
        c
    }

    /// Cargo's output of [`Board::cargo_build`], relative to `firmware/`.
    pub fn cargo_elf(self) -> PathBuf {
        PathBuf::from(format!(
            "{}/{}/release/cisense-firmware",
            self.target_dir(),
            self.target()
        ))
    }
}

impl std::fmt::Display for Board {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `scripts/firmware-build.sh` repeats this table in bash; each board's target, feature,
    /// target directory and RUSTFLAGS must be these, string for string: cargo fingerprints
    /// RUSTFLAGS as written, so `-Ctarget-cpu=…` there against `-C target-cpu=…` here rebuilt
    /// the M33 and M55 firmware from scratch at every switch between the script and the tests.
    #[test]
    fn the_build_script_has_this_table() {
        let script = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/firmware-build.sh"),
        )
        .expect("read scripts/firmware-build.sh");
        let rows: Vec<(String, String)> = script
            .lines()
            .filter_map(|l| {
                let (name, rest) = l.trim().split_once(')')?;
                let name = name.trim();
                Board::ALL.iter().find(|b| b.name() == name)?;
                let spec = rest
                    .trim_start()
                    .strip_prefix("echo \"")?
                    .split_once('"')?
                    .0;
                Some((name.to_string(), spec.to_string()))
            })
            .collect();
        assert_eq!(rows.len(), Board::ALL.len(), "{rows:?}");
        for b in Board::ALL {
            let want = [b.target(), b.feature(), b.target_dir(), b.rustflags()]
                .iter()
                .filter(|s| !s.is_empty())
                .copied()
                .collect::<Vec<_>>()
                .join(" ");
            let got = rows.iter().find(|(n, _)| n == b.name());
            assert_eq!(got.map(|r| r.1.as_str()), Some(want.as_str()), "{b}");
        }
    }
}
