//! Build script of the firmware (runs on the host):
//!
//! 1. resolves the board (a `mps2-an385`/… feature, else the target's default board), puts its
//!    memory map `boards/<board>.x` where the linker finds it as `memory.x`, passes `-Tlink.x`
//!    (cortex-m-rt's or riscv-rt's) and writes `$OUT_DIR/board.rs` (name, UART0 base);
//! 2. picks the weight blob to link: `$CISENSE_BLOB` (a path, relative to the workspace root or
//!    absolute) if set, else `weights/policies/marl-n5.cisw` (the shipped policy) if it exists,
//!    else the runtime's committed golden test blob `runtime/tests/data/policy.cisw`. The chosen
//!    path is exported as `CISENSE_BLOB_PATH` (absolute) for `include_bytes!`; the firmware
//!    prints it, so host-side tests (`tests/qemu.rs`) read the very same bytes;
//! 3. computes the self-test's expected policy outputs *on the host*: the runtime's
//!    `runtime/tests/data/frames.bin` (3 robots × 16 steps) through three independent
//!    `Policy`s over that blob → an FNV-1a digest of every `Message` and greedy `Action`
//!    (postcard bytes), written to `$OUT_DIR/golden_policy.rs`.
use cisense_runtime::policy::{Policy, Weights};
use cisense_runtime::wire::{golden, node::TEAM};
use cisense_runtime::{Frame, TeamBelief, ZoneMap};
use std::{env, fs, path::PathBuf};

/// Robots in `frames.bin` (see runtime/tests/golden.rs).
const GOLDEN_ROBOTS: usize = 3;

fn fnv(h: &mut u32, bytes: &[u8]) {
    for &b in bytes {
        *h ^= u32::from(b);
        *h = h.wrapping_mul(0x0100_0193);
    }
}

/// The boards: name (= cargo feature = `boards/<name>.x`), target triples it runs, UART0 base.
const BOARDS: &[(&str, &[&str], u32)] = &[
    (
        "mps2-an385",
        &["thumbv7m-none-eabi", "thumbv6m-none-eabi"],
        0x4000_4000,
    ),
    ("mps2-an386", &["thumbv7em-none-eabihf"], 0x4000_4000),
    ("mps2-an500", &["thumbv7em-none-eabihf"], 0x4000_4000),
    ("mps2-an505", &["thumbv8m.main-none-eabihf"], 0x5020_0000),
    ("mps3-an547", &["thumbv8m.main-none-eabihf"], 0x5930_3000),
    (
        "riscv-virt",
        &[
            "riscv32imac-unknown-none-elf",
            "riscv32imc-unknown-none-elf",
        ],
        0x1000_0000,
    ),
];

/// The board of this build: the one board feature, else the target's first board.
fn board(target: &str) -> (&'static str, u32) {
    let chosen: Vec<_> = BOARDS
        .iter()
        .filter(|(name, _, _)| {
            let f = format!("CARGO_FEATURE_{}", name.to_uppercase().replace('-', "_"));
            env::var_os(f).is_some()
        })
        .collect();
    let b = match chosen.as_slice() {
        [] => BOARDS
            .iter()
            .find(|(_, targets, _)| targets.contains(&target))
            .unwrap_or_else(|| panic!("no board for target {target}")),
        [one] => *one,
        _ => panic!("more than one board feature"),
    };
    assert!(
        b.1.contains(&target),
        "board {} runs {:?}, not {target}",
        b.0,
        b.1
    );
    (b.0, b.2)
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    let target = env::var("TARGET").expect("TARGET");
    let (board, uart0) = board(&target);
    let map = format!("boards/{board}.x");
    fs::copy(&map, out.join("memory.x")).expect("copy the board's memory map");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg=-Tlink.x");
    println!("cargo:rerun-if-changed={map}");
    println!("cargo:rerun-if-changed=build.rs");
    fs::write(
        out.join("board.rs"),
        format!(
            "/// The board this firmware was built for (`boards/{board}.x`).\n\
             pub const NAME: &str = \"{board}\";\n\
             /// Base address of UART0.\n\
             pub const UART0: usize = {uart0:#010x};\n"
        ),
    )
    .expect("write board.rs");

    // ---- the blob ---------------------------------------------------------------------------
    let root = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("manifest dir"))
        .join("..")
        .canonicalize()
        .expect("workspace root");
    println!("cargo:rerun-if-env-changed=CISENSE_BLOB");
    let shipped = root.join("weights/policies/marl-n5.cisw");
    // A missing file here makes cargo rerun this script on every build, so the shipped blob is
    // picked up as soon as it appears.
    println!("cargo:rerun-if-changed={}", shipped.display());
    let blob_path = match env::var_os("CISENSE_BLOB").filter(|v| !v.is_empty()) {
        Some(p) => root.join(p),
        None if shipped.exists() => shipped,
        None => root.join("runtime/tests/data/policy.cisw"),
    };
    let blob_path = blob_path
        .canonicalize()
        .unwrap_or_else(|e| panic!("weight blob {}: {e}", blob_path.display()));
    println!("cargo:rerun-if-changed={}", blob_path.display());
    println!("cargo:rustc-env=CISENSE_BLOB_PATH={}", blob_path.display());
    let blob = fs::read(&blob_path).expect("read blob");
    let w = Weights::from_bytes(&blob)
        .unwrap_or_else(|e| panic!("weight blob {} rejected: {e:?}", blob_path.display()));

    // ---- the golden policy outputs, computed here on the host -------------------------------
    let frames_path = root.join("runtime/tests/data/frames.bin");
    println!("cargo:rerun-if-changed={}", frames_path.display());
    let mut bytes: &[u8] = &fs::read(&frames_path).expect("frames.bin");
    let mut frames = Vec::new();
    while let [lo, hi, rest @ ..] = bytes {
        let n = usize::from(u16::from_le_bytes([*lo, *hi]));
        frames.push(postcard::from_bytes::<Frame>(&rest[..n]).expect("frame"));
        bytes = &rest[n..];
    }
    assert_eq!(frames.len() % GOLDEN_ROBOTS, 0);
    let mut policies: Vec<Policy> = (0..GOLDEN_ROBOTS).map(|_| Policy::new(&w)).collect();
    // The self-test's node observes with the team belief b(t−1): its reset's prior (golden
    // episode 1, 12 humans), then every step's messages fused as the node fuses each `Act`'s.
    let mut reset = golden::GoldenEpisode::new(1).reset(TEAM);
    reset.initial.truncate(12);
    let zones: ZoneMap = ZoneMap::new(reset.zones, &reset.rects).expect("golden zones");
    let mut belief: TeamBelief =
        TeamBelief::new(reset.config, zones, &reset.initial).expect("golden belief");
    let mut h = 0x811C_9DC5u32;
    let mut buf = [0u8; cisense_runtime::message::MESSAGE_MAX_BYTES];
    for step in frames.chunks(GOLDEN_ROBOTS) {
        let msgs: Vec<_> = policies
            .iter_mut()
            .zip(step)
            .map(|(p, f)| p.observe(f, &belief))
            .collect();
        for m in &msgs {
            fnv(&mut h, postcard::to_slice(m, &mut buf).expect("message"));
        }
        for p in &mut policies {
            let a = p.act(&msgs).expect("act");
            fnv(&mut h, postcard::to_slice(&a, &mut buf).expect("action"));
        }
        belief
            .fuse(step[0].step, GOLDEN_ROBOTS as u8, &msgs)
            .expect("golden messages fuse");
    }
    let mut blob_fnv = 0x811C_9DC5u32;
    fnv(&mut blob_fnv, &blob);
    fs::write(
        out.join("golden_policy.rs"),
        format!(
            "/// Robots per team step in the golden frames.\n\
             pub const GOLDEN_ROBOTS: usize = {GOLDEN_ROBOTS};\n\
             /// Team steps in the golden frames.\n\
             pub const GOLDEN_POLICY_STEPS: usize = {};\n\
             /// FNV-1a of every message and greedy action, computed on the host by build.rs.\n\
             pub const GOLDEN_POLICY_DIGEST: u32 = {h:#010x};\n\
             /// FNV-1a of the linked blob.\n\
             pub const BLOB_FNV: u32 = {blob_fnv:#010x};\n\
             /// Whether the linked blob reads the team belief (one token per human of the\n\
             /// belief) rather than the paper's observation (this frame's detections).\n\
             pub const BLOB_BELIEF_MODE: bool = {};\n",
            frames.len() / GOLDEN_ROBOTS,
            w.obs == cisense_runtime::policy::arch::Obs::Belief
        ),
    )
    .expect("write golden_policy.rs");
}
