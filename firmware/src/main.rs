//! cisense robot firmware for Cortex-M0+/M3/M4F/M7/M33/M55 and RV32IMAC, run under QEMU on
//! the boards of `boards/` (mps2-an385/386/500, mps2-an505, mps3-an547, riscv32 `virt`).
//!
//! Modes, chosen by the semihosting command line (QEMU: `-append MODE`):
//!
//! * `selftest` (default, also `cargo run --release`): built-in inputs checked against expected
//!   values (`selftest.rs`); exits 0 on success, 1 on the first failure.
//! * `serve`: the wire protocol (`cisense_runtime::wire`) on UART0. Each request frame read
//!   from the UART is answered with one response frame; `Shutdown(code)` answers `Stats` and
//!   exits with `code == 0 ? success : failure`. Plain-text diagnostics go to semihosting
//!   stderr (`:tt` opened for append, which QEMU maps to its own stderr), never the UART.
//! * `bench`: the golden demo belief episode with a 5-robot team's policy steps (each robot
//!   sees 5 humans: the default case), with instruction-count markers around each belief step,
//!   each `Observe` and each `Act` (`markers.rs`; every `Act` behind the wall shield of a
//!   default-size map), then prints the stack high-water mark and
//!   the policy's MACs per robot-step (`arch::macs`) for the footprint script.
//!
//! The firmware emulates the whole team's computers in one process: one policy per robot
//! index (up to `MAX_ROBOTS` = 10) in a static array (`policy_slot.rs`); `Reset` with
//! `robot = TEAM` (255) serves them all (see `cisense_runtime::wire::node`).
//!
//! The stack is painted at boot; `Stats` responses and the final report carry the high-water
//! mark (`stack.rs`).
#![no_std]
#![no_main]

mod hw;
mod logger;
mod markers;
mod once;
mod policy_slot;
mod selftest;
mod stack;
#[cfg(target_arch = "arm")]
mod uart_cmsdk;
#[cfg(target_arch = "riscv32")]
mod uart_ns16550;

use cisense_runtime::action::{DEFAULT_SPEEDS, DEFAULT_TURNS};
use cisense_runtime::config::LIDAR_RAYS;
use cisense_runtime::policy::arch;
use cisense_runtime::shield::Kinematics;
use cisense_runtime::wire::node::{Node, TEAM};
use cisense_runtime::wire::{
    golden, Act, FrameReader, Request, Response, ShieldChunk, MAX_FRAME, SHIELD_CHUNK,
};
use cisense_runtime::{Detection, Frame};
use hw::semi::{debug, heprintln, nr};
use once::singleton;
use policy_slot::TeamPolicy;

/// The node over the static team of policies.
pub type TeamNode = Node<&'static mut TeamPolicy>;

/// Robots and visible humans per robot in the bench's policy steps (the default case).
const BENCH_ROBOTS: u8 = 5;
const BENCH_HUMANS: usize = 5;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    SelfTest,
    Serve,
    Bench,
}

/// Reads the semihosting command line and picks the mode from its last word.
fn mode() -> Mode {
    let mut buf = [0u8; 128];
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: SYS_GET_CMDLINE writes at most block[1] bytes into buf and the length back.
    let rc = unsafe { hw::semi::syscall(nr::GET_CMDLINE, &mut block) };
    if rc != 0 {
        return Mode::SelfTest;
    }
    let line = buf.get(..block[1].min(buf.len())).unwrap_or(&[]);
    let last = line
        .split(|&b| b == b' ')
        .rfind(|w| !w.is_empty())
        .unwrap_or(&[]);
    match last {
        b"serve" => Mode::Serve,
        b"bench" => Mode::Bench,
        _ => Mode::SelfTest,
    }
}

fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        hw::idle();
    }
}

fn report(tag: &str) {
    heprintln!(
        "cisense-fw: {}: board={} stack_used={} stack_size={} weight_bytes={}",
        tag,
        hw::board::NAME,
        stack::used(),
        stack::size(),
        policy_slot::WEIGHT_BYTES
    );
}

fn report_blob() {
    heprintln!(
        "cisense-fw: blob={} blob_bytes={} blob_fnv={:#010x}",
        policy_slot::BLOB_PATH,
        policy_slot::WEIGHT_BYTES,
        policy_slot::BLOB_FNV
    );
}

#[cfg_attr(target_arch = "arm", cortex_m_rt::entry)]
#[cfg_attr(target_arch = "riscv32", riscv_rt::entry)]
fn main() -> ! {
    stack::paint();
    logger::init();
    let mode = mode();
    report_blob();
    let Some((node, reader, out)) = init() else {
        exit(false)
    };
    match mode {
        Mode::SelfTest => {
            let r = selftest::run(node, reader, out);
            match r {
                Ok(()) => heprintln!("cisense-fw: selftest passed"),
                Err(what) => heprintln!("cisense-fw: selftest FAILED: {}", what),
            }
            report("selftest");
            exit(r.is_ok())
        }
        Mode::Bench => {
            bench(node);
            report("bench");
            exit(true)
        }
        Mode::Serve => serve(node, reader, out),
    }
}

/// The weights view, the team's policies, the node and the serial buffers, built in their
/// statics. Own frame: the values are built on the stack before they are moved into their
/// statics (the team ≈ 12 KiB, the node ≈ 10 KiB), and those temporaries must not stay under
/// every later frame (inlined into `main` they did: a 21 KiB frame under the whole run).
#[inline(never)]
fn init() -> Option<(
    &'static mut TeamNode,
    &'static mut FrameReader,
    &'static mut [u8; MAX_FRAME],
)> {
    let Ok(weights) = policy_slot::weights() else {
        heprintln!("cisense-fw: policy blob rejected");
        return None;
    };
    let team = policy_slot::team(weights)?;
    Some((
        singleton!(TeamNode = Node::new(team))?,
        singleton!(FrameReader = FrameReader::new())?,
        singleton!([u8; MAX_FRAME] = [0; MAX_FRAME])?,
    ))
}

/// Robot `r`'s frame at step `t` of the bench: a valid pose inside the demo world and
/// `BENCH_HUMANS` detections around it (values from integers, identical on every target).
fn bench_frame(r: u8, t: u32) -> Frame {
    let mut f = Frame {
        robot: r,
        step: t,
        x: 8.0 + 14.0 * f32::from(r) + (t % 7) as f32 * 0.5,
        y: 12.0 + (t % 5) as f32,
        heading: (t % 13) as f32 * 0.25 - 1.5,
        speed: (t % 3) as f32 * 0.5,
        lidar: [0.0; LIDAR_RAYS],
        ..Frame::default()
    };
    for (k, l) in f.lidar.iter_mut().enumerate() {
        *l = 1.0 + ((k as u32 * 7 + t) % 9) as f32;
    }
    for j in 0..BENCH_HUMANS {
        let d = Detection {
            id: (j * 3 + usize::from(r)) as u16 % golden::HUMANS as u16,
            x: f.x + 1.0 + j as f32,
            y: f.y + (j as f32 - 2.0) * 0.75,
            heading: j as f32 * 0.5 - 1.0,
            speed: 0.25 * j as f32,
        };
        let _ = f.detections.push(d);
    }
    f
}

/// The bench's wall map, sent to the node chunk by chunk: the default building's 320 × 160
/// cells of 0.25 m with walls on its border and a wall line every 10 m in x and y (so the
/// bench robots, which drive near x = 10, 20, … m, have actions for the shield to replace).
/// Each `Act` of the bench then runs through the shield, as it does when the host sends a map.
fn bench_shield(node: &mut TeamNode) {
    const NX: usize = 320;
    const NY: usize = 160;
    let wall = |i: usize| {
        let (ix, iy) = (i % NX, i / NX);
        ix == 0 || iy == 0 || ix == NX - 1 || iy == NY - 1 || ix % 40 == 0 || iy % 40 == 0
    };
    let Ok(kin) = Kinematics::new(1.0, DEFAULT_SPEEDS, DEFAULT_TURNS, 2.0, 1.0, 0.3) else {
        exit(false)
    };
    let total = NX * NY / 8;
    let mut offset = 0;
    while offset < total {
        let mut bits = heapless::Vec::new();
        for b in offset..total.min(offset + SHIELD_CHUNK) {
            let byte = (0..8).fold(0u8, |acc, k| acc | (u8::from(wall(8 * b + k)) << k));
            let _ = bits.push(byte);
        }
        let n = bits.len();
        let req = Request::Shield(ShieldChunk {
            nx: NX as u16,
            ny: NY as u16,
            cell: 0.25,
            kin,
            offset: offset as u32,
            bits,
        });
        if !matches!(node.handle(&req), Response::ShieldAck(_)) {
            heprintln!("cisense-fw: bench shield chunk rejected");
            exit(false);
        }
        offset += n;
    }
}

/// The golden demo episode with markers around each belief step, and the team's policy
/// steps (`BENCH_ROBOTS` robots, `BENCH_HUMANS` humans each) with markers around each
/// `Observe` and `Act` (behind the wall shield, [`bench_shield`]).
// Own frame: the bench's and the server's requests (an `Act` is ≈ 6.6 KiB) stay apart.
#[inline(never)]
fn bench(node: &mut TeamNode) {
    bench_shield(node);
    let mut ep = golden::GoldenEpisode::new(golden::GOLDEN_SEED);
    // The host-fed belief steps first (the golden episode), then a fresh episode of policy
    // steps: each `Act` fuses the team's messages (the bench frames' detections) into the
    // shared belief, so the two must not share steps.
    let _ = node.handle(&Request::Reset(ep.reset(TEAM)));
    let mut detections = 0usize;
    for _ in 0..golden::GOLDEN_STEPS {
        let req = Request::Belief(ep.next_step());
        if let Request::Belief(s) = &req {
            detections += s.detections.len();
        }
        markers::begin(&req);
        let r = node.handle(&req);
        markers::end(&req);
        if matches!(r, Response::Error(_)) {
            heprintln!("cisense-fw: bench step rejected");
            exit(false);
        }
    }
    let _ = node.handle(&Request::Reset(ep.reset(TEAM)));
    for t in 0..golden::GOLDEN_STEPS {
        let mut act = Act {
            step: t,
            messages: heapless::Vec::new(),
        };
        for robot in 0..BENCH_ROBOTS {
            let req = Request::Observe(bench_frame(robot, t));
            markers::begin(&req);
            let r = node.handle(&req);
            markers::end(&req);
            let Response::Message(m) = r else {
                heprintln!("cisense-fw: bench observe rejected: {:?}", r);
                exit(false)
            };
            let _ = act.messages.push(m);
        }
        for robot in 0..usize::from(BENCH_ROBOTS) {
            // Robot `robot`'s Act: its own message first.
            act.messages.swap(0, robot);
            let req = Request::Act(act);
            markers::begin(&req);
            let r = node.handle(&req);
            markers::end(&req);
            let Request::Act(a) = req else { exit(false) };
            act = a;
            act.messages.swap(0, robot);
            if !matches!(r, Response::Action(ref a) if usize::from(a.robot) == robot) {
                heprintln!("cisense-fw: bench act rejected: {:?}", r);
                exit(false);
            }
        }
    }
    // The human tokens a policy step reads: a belief-mode blob one per human of the team
    // belief (the golden episode's `golden::HUMANS`), a paper-mode one each frame's detections.
    let tokens = if policy_slot::BLOB_BELIEF_MODE {
        golden::HUMANS
    } else {
        BENCH_HUMANS
    };
    heprintln!(
        "cisense-fw: bench: belief_steps={} detections={} policy_robots={} policy_humans={} policy_tokens={} policy_macs={} dense_macs={}",
        golden::GOLDEN_STEPS,
        detections,
        BENCH_ROBOTS,
        BENCH_HUMANS,
        tokens,
        arch::macs(tokens, usize::from(BENCH_ROBOTS)),
        arch::dense_macs(tokens, usize::from(BENCH_ROBOTS))
    );
}

// Own frame: the bench's and the server's requests (an `Act` is ≈ 6.6 KiB) stay apart.
#[inline(never)]
fn serve(node: &mut TeamNode, reader: &mut FrameReader, out: &mut [u8; MAX_FRAME]) -> ! {
    // SAFETY: UART0 is used by nothing else.
    let mut uart = unsafe { hw::Uart::new(hw::board::UART0) };
    heprintln!("cisense-fw: serving on UART0 of {}", hw::board::NAME);
    loop {
        let byte = uart.read_byte();
        let Some(body) = reader.push(byte) else {
            continue;
        };
        let req = body.and_then(Request::decode);
        let (resp, shutdown) = match &req {
            Ok(r) => {
                if matches!(r, Request::Stats | Request::Shutdown(_)) {
                    node.set_stack(stack::used(), stack::size());
                }
                markers::begin(r);
                let resp = node.handle(r);
                markers::end(r);
                let code = match r {
                    Request::Shutdown(c) => Some(*c),
                    _ => None,
                };
                (resp, code)
            }
            Err(e) => (node.handle_body(Err(*e)), None),
        };
        match resp.encode(out) {
            Ok(bytes) => uart.write_all(bytes),
            Err(_) => heprintln!("cisense-fw: response does not fit the frame buffer"),
        }
        if let Some(code) = shutdown {
            report("serve");
            exit(code == 0);
        }
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    heprintln!("cisense-fw: PANIC: {}", info);
    exit(false)
}
