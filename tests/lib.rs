//! Shared helpers for the workspace tests: finding QEMU and building the firmware once.
use std::path::Path;
use std::process::Command;
use std::sync::Mutex;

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

pub use cisense_sim_host::hil::board::Board;

/// The boards the tests run the firmware on: `CISENSE_BOARDS` (comma-separated names) if set,
/// else every board whose emulator is installed (all of them in CI, where a missing one fails).
pub fn boards() -> Vec<Board> {
    let list: Vec<Board> = match std::env::var("CISENSE_BOARDS") {
        Ok(v) if !v.is_empty() => v
            .split(',')
            .map(|n| {
                *Board::ALL
                    .iter()
                    .find(|b| b.name() == n.trim())
                    .unwrap_or_else(|| panic!("CISENSE_BOARDS: no board {n}"))
            })
            .collect(),
        _ => Board::ALL.to_vec(),
    };
    list.into_iter()
        .filter(|b| {
            let ok = Command::new(b.qemu())
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success());
            if !ok {
                assert!(!in_ci(), "{} not found but CI is set", b.qemu());
                eprintln!("SKIPPED board {b}: {} not found", b.qemu());
            }
            ok
        })
        .collect()
}

/// Builds the firmware for the reference board (mps2-an386) once per test binary; see
/// [`firmware_for`].
pub fn firmware() -> &'static Path {
    firmware_for(Board::Mps2An386)
}

/// Builds the firmware for `board` (release, `firmware/target`, the default blob: `CISENSE_BLOB`
/// is ignored so every test links the same bytes) once per test binary, copies it to
/// [`Board::elf`] (boards share cargo's output path) and returns that ELF. Builds are
/// serialised (one cargo at a time, and the copy before the next build).
pub fn firmware_for(board: Board) -> &'static Path {
    static ELVES: Mutex<Vec<(Board, &'static Path)>> = Mutex::new(Vec::new());
    let mut elves = ELVES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = elves.iter().find(|(b, _)| *b == board) {
        return p;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("firmware");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = board
        .cargo_build(&cargo)
        .current_dir(&dir)
        .env_remove("CISENSE_BLOB")
        .status()
        .expect("run cargo for the firmware");
    assert!(status.success(), "firmware build for {board} failed");
    let built = dir.join(board.cargo_elf());
    let elf = root.join(board.elf());
    std::fs::create_dir_all(elf.parent().expect("boards dir")).expect("mkdir boards");
    std::fs::copy(&built, &elf).unwrap_or_else(|e| panic!("copy {}: {e}", built.display()));
    let elf: &'static Path = Box::leak(elf.into_boxed_path());
    elves.push((board, elf));
    elf
}
