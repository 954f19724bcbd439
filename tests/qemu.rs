//! Host ≡ emulated target: the robot firmware (`firmware/`) runs under QEMU on every board of
//! [`Board::ALL`] (Cortex-M4F mps2-an386, M7 mps2-an500, M33 mps2-an505, M55 mps3-an547, M3
//! mps2-an385, the M0+ build on mps2-an385, RV32IMAC `virt`; `CISENSE_BOARDS=a,b` picks
//! some) and must pass its self-test and answer a streamed belief episode and a policy
//! episode with responses byte-identical to the in-process [`TeamBelief`] and `Team`.
//!
//! The firmware is built here for each board (`cisense_tests::firmware_for`: `cargo build
//! --release --target … --features <board>` in `firmware/`). Without the board's emulator
//! (`qemu-system-arm`, `qemu-system-riscv32`) its runs are skipped with a message — unless
//! `CI` is set, where a missing QEMU fails them (`scripts/test.sh` installs both).
//!
//! QEMU is started with `-display none -monitor none -serial stdio` rather than `-nographic`:
//! `-nographic` multiplexes the monitor onto stdio, which would eat the `0x01` (Ctrl-A) bytes
//! of a binary stream. The firmware prints diagnostics on semihosting stderr, so stdout carries
//! only UART0's frames.
use cisense_runtime::policy::{synth, Weights};
use cisense_runtime::wire::node::{Node, Team, TEAM};
use cisense_runtime::wire::{
    golden, Act, BeliefEstimates, BeliefStep, ErrorClass, FrameReader, Request, Response, Stats,
    MAX_FRAME,
};
use cisense_runtime::{Detection, TeamBelief, ZoneMap};
use cisense_tests::{boards, firmware_for, qemu_or_skip, Board};
use std::io::{BufReader, Read, Write};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const TIMEOUT: Duration = Duration::from_secs(120);

/// The weight blob the firmware linked (build-time choice, `firmware/build.rs`): the
/// firmware prints its path and FNV-1a at boot; the host reads the same file and checks the
/// digest, so host and target run the same bytes.
fn linked_blob() -> &'static [u8] {
    static BLOB: OnceLock<Vec<u8>> = OnceLock::new();
    BLOB.get_or_init(|| {
        let out = qemu(Board::Mps2An386, "selftest")
            .output()
            .expect("run qemu");
        let err = String::from_utf8_lossy(&out.stderr);
        let field = |k: &str| {
            err.split_whitespace()
                .find_map(|w| w.strip_prefix(k))
                .unwrap_or_else(|| panic!("firmware did not print {k}: {err}"))
                .to_string()
        };
        let bytes = std::fs::read(field("blob=")).expect("read the linked blob");
        let mut h = 0x811C_9DC5u32;
        for &b in &bytes {
            h = (h ^ u32::from(b)).wrapping_mul(0x0100_0193);
        }
        assert_eq!(
            format!("{h:#010x}"),
            field("blob_fnv="),
            "blob changed since the build"
        );
        bytes
    })
}

/// The firmware built for `board`, under QEMU in `mode` (`Board::qemu_command`: UART0 on
/// stdio, semihosting on stderr).
fn qemu(board: Board, mode: &str) -> Command {
    board.qemu_command(firmware_for(board), mode)
}

/// Kills `pid` after [`TIMEOUT`] unless `done` is set first.
fn watchdog(pid: u32, done: std::sync::Arc<std::sync::atomic::AtomicBool>) {
    std::thread::spawn(move || {
        let start = Instant::now();
        while start.elapsed() < TIMEOUT {
            if done.load(std::sync::atomic::Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        eprintln!("qemu timed out after {TIMEOUT:?}: killing pid {pid}");
        let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
    });
}

fn enc_req(r: &Request) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME];
    r.encode(&mut out).expect("encode").to_vec()
}

fn enc_resp(r: &Response) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME];
    r.encode(&mut out).expect("encode").to_vec()
}

#[test]
fn firmware_selftest_passes_under_qemu() {
    if !qemu_or_skip("firmware_selftest_passes_under_qemu") {
        return;
    }
    for board in boards() {
        eprintln!(
            "firmware_selftest_passes_under_qemu: board {board} ({})",
            board.core()
        );
        firmware_selftest_passes_under_qemu_on(board);
    }
}

fn firmware_selftest_passes_under_qemu_on(board: Board) {
    let out = qemu(board, "selftest").output().expect("run qemu");
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!("{err}");
    assert!(out.status.success(), "self-test failed: {err}");
    assert!(err.contains("selftest passed"));
}

/// What the host sends, and how the host expects it to be answered.
enum Expect {
    /// Exactly these bytes.
    Bytes(Vec<u8>),
    /// A `Stats` frame equal to this one but for the stack fields (the host has no stack
    /// measurement).
    Stats(Stats),
}

#[test]
fn belief_episode_is_byte_identical_on_target() {
    if !qemu_or_skip("belief_episode_is_byte_identical_on_target") {
        return;
    }
    for board in boards() {
        eprintln!(
            "belief_episode_is_byte_identical_on_target: board {board} ({})",
            board.core()
        );
        belief_episode_is_byte_identical_on_target_on(board);
    }
}

fn belief_episode_is_byte_identical_on_target_on(board: Board) {
    // ---- the script: a golden episode with bad input mixed in ------------------------------
    let mut ep = golden::GoldenEpisode::new(99);
    let reset = ep.reset(0);
    let mut direct: TeamBelief = TeamBelief::new(
        reset.config,
        ZoneMap::new(reset.zones, &reset.rects).expect("zones"),
        &reset.initial,
    )
    .expect("belief");
    let w = Weights::from_bytes(linked_blob()).expect("linked blob");
    let mut node = Node::new(Team::<10>::new(&w));
    let mut stream = vec![0u8]; // a leading delimiter flushes nothing: allowed
    let mut expect = Vec::new();
    fn push(stream: &mut Vec<u8>, expect: &mut Vec<Expect>, req: Request, e: Expect) {
        stream.extend(enc_req(&req));
        expect.push(e);
    }
    let r = Request::Reset(reset.clone());
    let e = Expect::Bytes(enc_resp(&node.handle(&r)));
    push(&mut stream, &mut expect, r, e);
    let bad = |s: &BeliefStep, f: &dyn Fn(&mut Detection)| {
        let mut s = s.clone();
        if let Some(d) = s.detections.first_mut() {
            f(d);
        }
        Request::Belief(s)
    };
    let mut rejected = 0;
    for t in 0..80u32 {
        let s = ep.next_step();
        if t % 10 == 3 {
            // Bad input: each gets a typed error, and the state must be unchanged after.
            let cases: [&dyn Fn(&mut Detection); 5] = [
                &|d| d.x = f32::NAN,
                &|d| d.speed = f32::INFINITY,
                &|d| d.y = -50.0,
                &|d| d.speed = 30.0,
                &|d| d.id = 200,
            ];
            for f in cases {
                let req = bad(&s, f);
                let resp = node.handle(&req);
                assert!(matches!(resp, Response::Error(_)));
                rejected += 1;
                push(
                    &mut stream,
                    &mut expect,
                    req,
                    Expect::Bytes(enc_resp(&resp)),
                );
            }
            // Line noise and a corrupted frame: dropped, answered with a decode error.
            let mut corrupt = enc_req(&Request::Belief(s.clone()));
            corrupt[5] ^= 0x10;
            stream.extend_from_slice(&corrupt);
            let resp = node.handle_body(Err(cisense_runtime::wire::DecodeError::BadCrc));
            expect.push(Expect::Bytes(enc_resp(&resp)));
        }
        // The reference: TeamBelief driven directly, independent of the node.
        let rewards = direct.update(s.step, &s.detections).expect("valid step");
        let want = Response::BeliefEstimates(BeliefEstimates::of(&direct, s.step, rewards));
        let via_node = node.handle(&Request::Belief(s.clone()));
        assert_eq!(via_node, want, "node ≠ direct belief at step {}", s.step);
        push(
            &mut stream,
            &mut expect,
            Request::Belief(s),
            Expect::Bytes(enc_resp(&want)),
        );
    }
    let Response::Stats(stats) = node.handle(&Request::Shutdown(0)) else {
        panic!("stats")
    };
    push(
        &mut stream,
        &mut expect,
        Request::Shutdown(0),
        Expect::Stats(stats),
    );

    // ---- run it on the target -------------------------------------------------------------
    let mut child = qemu(board, "serve")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn qemu");
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    watchdog(child.id(), done.clone());
    let mut stdin = child.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || {
        // Odd-sized chunks so frames straddle writes.
        for chunk in stream.chunks(1000) {
            stdin.write_all(chunk).expect("write to qemu");
        }
        stdin
    });
    let mut got: Vec<Vec<u8>> = Vec::new();
    let mut raw = Vec::new();
    let stdout = BufReader::new(child.stdout.take().expect("stdout"));
    for b in stdout.bytes() {
        let b = b.expect("read qemu stdout");
        raw.push(b);
        if b == 0 {
            got.push(std::mem::take(&mut raw));
        }
    }
    let status = child.wait().expect("wait qemu");
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(writer.join());
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    eprintln!("{err}");
    assert!(status.success(), "firmware exited with {status}");
    assert!(raw.is_empty(), "trailing bytes after the last frame");

    // ---- compare ----------------------------------------------------------------------------
    assert_eq!(got.len(), expect.len(), "one response per request");
    let mut estimates = 0;
    for (i, (g, e)) in got.iter().zip(&expect).enumerate() {
        match e {
            Expect::Bytes(want) => {
                assert_eq!(g, want, "response {i} differs from the host's");
                estimates += usize::from(g.len() > 100);
            }
            Expect::Stats(want) => {
                let mut reader: FrameReader = FrameReader::new();
                let mut resp = None;
                for &b in g {
                    if let Some(body) = reader.push(b) {
                        resp = Some(body.and_then(Response::decode).expect("stats frame"));
                    }
                }
                let Some(Response::Stats(s)) = resp else {
                    panic!("response {i} is not Stats")
                };
                assert_eq!(
                    (s.requests, s.errors, s.dropped),
                    (want.requests, want.errors, want.dropped)
                );
                assert!(s.stack_used > 0 && s.stack_used < s.stack_size, "{s:?}");
                eprintln!(
                    "target stack high-water mark: {} of {} bytes",
                    s.stack_used, s.stack_size
                );
            }
        }
    }
    assert_eq!(estimates, 80);
    assert_eq!(rejected, 40);
    let errors_seen = expect.len() - 80 - 2;
    assert_eq!(
        stats.errors as usize, errors_seen,
        "every bad request answered with an error"
    );
    let _ = ErrorClass::Frame;
}

/// Serve a 10-robot team (the firmware's capacity) through `Reset { robot: TEAM }`: every
/// robot's Observe and Act (own message first) over 30 synthetic steps, answered
/// byte-identically to the in-process node over the same blob; reports the serve-mode stack
/// high-water mark with 10 robots.
#[test]
fn team_policy_episode_is_byte_identical_on_target() {
    if !qemu_or_skip("team_policy_episode_is_byte_identical_on_target") {
        return;
    }
    for board in boards() {
        eprintln!(
            "team_policy_episode_is_byte_identical_on_target: board {board} ({})",
            board.core()
        );
        team_policy_episode_is_byte_identical_on_target_on(board);
    }
}

fn team_policy_episode_is_byte_identical_on_target_on(board: Board) {
    const ROBOTS: usize = 10;
    const HUMANS: usize = 12;
    let w = Weights::from_bytes(linked_blob()).expect("linked blob");
    let mut node = Node::new(Team::<ROBOTS>::new(&w));
    let mut reset = golden::GoldenEpisode::new(5).reset(TEAM);
    reset.limits.robots = ROBOTS as u8;
    reset.limits.humans = HUMANS as u16;
    reset.initial.truncate(HUMANS);
    let mut reqs = vec![Request::Reset(reset)];
    assert!(matches!(node.handle(&reqs[0]), Response::Ready(_)));
    for step in synth::episode(77, ROBOTS, HUMANS, 30) {
        let mut act = Act {
            step: step.frames[0].step,
            messages: Default::default(),
        };
        for f in step.frames {
            let req = Request::Observe(f);
            let Response::Message(m) = node.handle(&req) else {
                panic!("observe rejected on the host")
            };
            reqs.push(req);
            act.messages.push(m).expect("fits");
        }
        for r in 0..ROBOTS {
            let mut a = act.clone();
            a.messages.swap(0, r);
            reqs.push(Request::Act(a));
        }
    }
    reqs.push(Request::Shutdown(0));
    let stream: Vec<u8> = reqs.iter().flat_map(enc_req).collect();
    // Re-run the host node from scratch for the exact expected responses in order.
    let mut node = Node::new(Team::<ROBOTS>::new(&w));
    let want: Vec<Response> = reqs.iter().map(|r| node.handle(r)).collect();

    let mut child = qemu(board, "serve")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn qemu");
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    watchdog(child.id(), done.clone());
    let mut stdin = child.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || {
        stdin.write_all(&stream).expect("write to qemu");
        stdin
    });
    let mut reader: FrameReader = FrameReader::new();
    let mut got = Vec::new();
    for b in BufReader::new(child.stdout.take().expect("stdout")).bytes() {
        if let Some(body) = reader.push(b.expect("read")) {
            got.push(body.and_then(Response::decode).expect("response frame"));
        }
    }
    let status = child.wait().expect("wait qemu");
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(writer.join());
    assert!(status.success(), "firmware exited with {status}");
    assert_eq!(got.len(), want.len(), "one response per request");
    let last = got.len() - 1;
    for (i, (g, e)) in got.iter().zip(&want).enumerate().take(last) {
        assert_eq!(g, e, "response {i} differs from the host's");
    }
    let Response::Stats(s) = &got[last] else {
        panic!("no stats")
    };
    assert!(s.stack_used > 0 && s.stack_used < s.stack_size, "{s:?}");
    eprintln!(
        "serve, {ROBOTS} robots: stack high-water mark {} of {} bytes",
        s.stack_used, s.stack_size
    );
}
