//! Built-in checks with fixed inputs and expected values, run on the target itself. Each check
//! returns `Err(name)` on the first mismatch; `main` turns that into a semihosting failure exit.
use crate::policy_slot::{GOLDEN_POLICY_DIGEST, GOLDEN_POLICY_STEPS, GOLDEN_ROBOTS};
use crate::TeamNode;
use cisense_runtime::belief::StepReward;
use cisense_runtime::policy::RecurrentState;
use cisense_runtime::wire::node::{Node, PolicyPort, TEAM};
use cisense_runtime::wire::{
    golden, Act, BeliefStep, ErrorClass, ErrorReply, FrameReader, Request, Reset, Response,
    MAX_FRAME, PROTOCOL_VERSION,
};
use cisense_runtime::{BeliefConfig, Detection, Frame, FrameLimits, ZoneRect};

/// The runtime's golden frames (`runtime/tests/data/frames.bin`: u16 LE length + postcard).
static GOLDEN_FRAMES: &[u8] = include_bytes!("../../runtime/tests/data/frames.bin");
use heapless::Vec;

type Check = Result<(), &'static str>;

fn ensure(ok: bool, what: &'static str) -> Check {
    if ok {
        Ok(())
    } else {
        Err(what)
    }
}

/// The round trips' frame buffers: the server's statics (`main.rs`), lent to the self-test (a
/// second pair of its own cost 16 KiB of the 128 KiB RAM; on the stack they overflowed it).
pub struct Io<'a> {
    pub out: &'a mut [u8; MAX_FRAME],
    pub reader: &'a mut FrameReader,
}

/// Sends a request through the full wire path (encode → stream reader → decode), handles it,
/// and sends the response back the same way.
// Own frame: every check's requests (an `Act` is ≈ 6.6 KiB) must not add up in one.
#[inline(never)]
fn round_trip<P: PolicyPort>(
    io: &mut Io<'_>,
    node: &mut Node<P>,
    req: &Request,
) -> Result<Response, &'static str> {
    let Io { out, reader } = io;
    let bytes = req.encode(&mut out[..]).map_err(|_| "encode request")?;
    let mut resp = None;
    for &b in bytes {
        if let Some(body) = reader.push(b) {
            resp = Some(node.handle_body(body));
        }
    }
    let resp = resp.ok_or("no frame")?;
    let bytes = resp.encode(&mut out[..]).map_err(|_| "encode response")?;
    let mut back = None;
    for &b in bytes {
        if let Some(body) = reader.push(b) {
            back = Some(body.and_then(Response::decode));
        }
    }
    match back {
        Some(Ok(r)) if r == resp => Ok(r),
        Some(Ok(_)) => Err("response round trip: decoded differently"),
        Some(Err(_)) => Err("response round trip: does not decode"),
        None => Err("response round trip: no frame"),
    }
}

fn det(id: u16, x: f32, y: f32) -> Detection {
    Detection {
        id,
        x,
        y,
        heading: 0.0,
        speed: 0.0,
    }
}

/// The runtime's belief unit test, hand-worked, through the wire: zones 0 = [0,10]² ∪
/// [8,14]×[5,12], 1 = [20,30]×[0,10], corridor bin 2. On the team node (a `Reset` for robot 0:
/// the host-fed belief path needs no policy; a node of its own cost 10 KiB of RAM).
// Own frame: every check's requests (an `Act` is ≈ 6.6 KiB) must not add up in one.
#[inline(never)]
fn check_hand_worked(io: &mut Io<'_>, node: &mut TeamNode) -> Check {
    let rect = |x0, y0, x1, y1, zone| ZoneRect {
        x0,
        y0,
        x1,
        y1,
        zone,
    };
    let mut rects = Vec::new();
    for r in [
        rect(0.0, 0.0, 10.0, 10.0, 0),
        rect(8.0, 5.0, 14.0, 12.0, 0),
        rect(20.0, 0.0, 30.0, 10.0, 1),
    ] {
        rects.push(r).map_err(|_| "rects")?;
    }
    let mut initial = Vec::new();
    for p in [[1.0, 1.0], [25.0, 5.0], [17.0, 5.0]] {
        initial.push(p).map_err(|_| "initial")?;
    }
    let reset = Reset {
        version: PROTOCOL_VERSION,
        robot: 0,
        config: BeliefConfig::default(),
        limits: FrameLimits {
            humans: 3,
            ..FrameLimits::DEFAULT
        },
        zones: 2,
        rects,
        initial,
    };
    match round_trip(io, node, &Request::Reset(reset))? {
        Response::Ready(r) => ensure(r.humans == 3 && r.bins == 3, "ready")?,
        _ => return Err("reset"),
    }
    let mut s = BeliefStep {
        step: 1,
        detections: Vec::new(),
    };
    for d in [det(0, 4.0, 5.0), det(2, 21.0, 5.0), det(2, 23.0, 5.0)] {
        s.detections.push(d).map_err(|_| "dets")?;
    }
    let Response::BeliefEstimates(e) = round_trip(io, node, &Request::Belief(s))? else {
        return Err("step 1");
    };
    ensure(
        e.rewards
            == StepReward {
                tracking: 12.0,
                occupancy: 2.0,
                flow: 0.0,
            },
        "step 1 rewards",
    )?;
    ensure(e.positions.get(2) == Some(&[22.0, 5.0]), "step 1 mean")?;
    ensure(e.occupancy.as_slice() == [1, 2, 0], "step 1 occupancy")?;
    // Bad input: NaN, then an unknown id — typed errors, belief unchanged.
    let before = node.episode().cloned();
    let mut bad = BeliefStep {
        step: 2,
        detections: Vec::new(),
    };
    bad.detections
        .push(det(1, f32::NAN, 5.0))
        .map_err(|_| "d")?;
    let r = round_trip(io, node, &Request::Belief(bad.clone()))?;
    ensure(
        r == Response::Error(ErrorReply {
            class: ErrorClass::Frame,
            detail: 0x0001_0000,
        }),
        "NaN rejected",
    )?;
    bad.detections.clear();
    bad.detections.push(det(3, 5.0, 5.0)).map_err(|_| "d")?;
    let r = round_trip(io, node, &Request::Belief(bad))?;
    ensure(
        r == Response::Error(ErrorReply {
            class: ErrorClass::Frame,
            detail: 0x0009_0003,
        }),
        "unknown id rejected",
    )?;
    ensure(
        node.episode().cloned() == before,
        "state unchanged on error",
    )?;
    // Human 1 walks into zone 0: flow[1][0] = 1.
    let mut s = BeliefStep {
        step: 2,
        detections: Vec::new(),
    };
    s.detections.push(det(1, 5.0, 5.0)).map_err(|_| "d")?;
    let Response::BeliefEstimates(e) = round_trip(io, node, &Request::Belief(s))? else {
        return Err("step 2");
    };
    ensure(
        e.flow.get(3) == Some(&1) && e.rewards.flow == 1.0,
        "step 2 flow",
    )?;
    ensure(e.last_seen.as_slice() == [1, 2, 1], "step 2 last seen")?;
    Ok(())
}

/// The golden demo episode, bit for bit as on the host.
#[inline(never)]
fn check_golden() -> Check {
    let d = golden::episode_digest(golden::GOLDEN_SEED, golden::GOLDEN_STEPS);
    ensure(
        d == golden::GOLDEN_DIGEST,
        "golden episode digest differs from the host's",
    )
}

fn fnv(h: &mut u32, bytes: &[u8]) {
    for &b in bytes {
        *h ^= u32::from(b);
        *h = h.wrapping_mul(0x0100_0193);
    }
}

/// The next `u16 LE length ‖ body` record of `bytes`.
fn next_frame<'a>(bytes: &mut &'a [u8]) -> Option<&'a [u8]> {
    let [lo, hi, rest @ ..] = *bytes else {
        return None;
    };
    let n = usize::from(u16::from_le_bytes([*lo, *hi]));
    let (body, tail) = (rest.get(..n)?, rest.get(n..)?);
    *bytes = tail;
    Some(body)
}

fn team_states(node: &TeamNode) -> [RecurrentState; GOLDEN_ROBOTS] {
    let mut s = [RecurrentState::default(); GOLDEN_ROBOTS];
    for (r, o) in s.iter_mut().enumerate() {
        if let Some(st) = node.policy().state(r as u8) {
            *o = *st;
        }
    }
    s
}

/// The policy, through the wire in team mode: the runtime's golden frames (3 robots × 16
/// steps) → every robot's message and greedy action, digested, must equal the digest
/// `build.rs` computed on the host with three independent `Policy`s over the same blob.
/// Then bad requests are rejected with every robot's state unchanged, and a single-robot
/// reset serves only its robot.
// Own frame: every check's requests (an `Act` is ≈ 6.6 KiB) must not add up in one.
#[inline(never)]
fn check_policy(io: &mut Io<'_>, node: &mut TeamNode) -> Check {
    ensure(node.policy().loaded(), "policy loaded")?;
    let ep = golden::GoldenEpisode::new(1);
    let mut reset = ep.reset(TEAM);
    reset.limits.robots = GOLDEN_ROBOTS as u8;
    reset.limits.humans = 12;
    reset.initial.truncate(12);
    match round_trip(io, node, &Request::Reset(reset.clone()))? {
        Response::Ready(r) => ensure(r.policy, "ready with policy")?,
        _ => return Err("team reset"),
    }
    let mut bytes: &[u8] = GOLDEN_FRAMES;
    let mut h = 0x811C_9DC5u32;
    let mut buf = [0u8; cisense_runtime::message::MESSAGE_MAX_BYTES];
    let mut steps = 0usize;
    // One Act, reused step after step (each is ≈ 6.6 KiB; no copies of it on this frame): each
    // robot's Act puts its own message first, by a swap undone after the answer.
    let mut req = Request::Act(Act {
        step: 0,
        messages: Vec::new(),
    });
    while !bytes.is_empty() {
        let Request::Act(act) = &mut req else {
            return Err("act scratch");
        };
        act.messages.clear();
        for _ in 0..GOLDEN_ROBOTS {
            let body = next_frame(&mut bytes).ok_or("golden frames truncated")?;
            let f: Frame = postcard::from_bytes(body).map_err(|_| "golden frame")?;
            act.step = f.step;
            let Response::Message(m) = round_trip(io, node, &Request::Observe(f))? else {
                return Err("golden observe");
            };
            fnv(&mut h, postcard::to_slice(&m, &mut buf).map_err(|_| "msg")?);
            act.messages.push(m).map_err(|_| "messages")?;
        }
        for r in 0..GOLDEN_ROBOTS {
            swap_first(&mut req, r);
            let reply = round_trip(io, node, &req);
            swap_first(&mut req, r);
            let Response::Action(reply) = reply? else {
                return Err("golden act");
            };
            ensure(usize::from(reply.robot) == r, "act answered for robot")?;
            fnv(
                &mut h,
                postcard::to_slice(&reply.action, &mut buf).map_err(|_| "act")?,
            );
        }
        steps += 1;
    }
    ensure(steps == GOLDEN_POLICY_STEPS, "golden step count")?;
    ensure(
        h == GOLDEN_POLICY_DIGEST,
        "golden messages/actions differ from the host's",
    )?;

    // Rejected requests leave every robot's policy state as it was.
    let before = team_states(node);
    if let Request::Act(last) = &mut req {
        last.messages.truncate(2);
    }
    let r = round_trip(io, node, &req)?;
    ensure(
        matches!(
            r,
            Response::Error(ErrorReply {
                class: ErrorClass::Team,
                ..
            })
        ),
        "short team rejected",
    )?;
    let mut nan = Frame {
        robot: 1,
        x: f32::NAN,
        ..Frame::default()
    };
    let r = round_trip(io, node, &Request::Observe(nan.clone()))?;
    ensure(
        matches!(
            r,
            Response::Error(ErrorReply {
                class: ErrorClass::Frame,
                ..
            })
        ),
        "NaN frame rejected",
    )?;
    nan.robot = 7;
    nan.x = 5.0;
    nan.y = 5.0;
    let r = round_trip(io, node, &Request::Observe(nan))?;
    ensure(
        matches!(
            r,
            Response::Error(ErrorReply {
                class: ErrorClass::Frame,
                ..
            })
        ),
        "robot outside the team rejected",
    )?;
    ensure(
        team_states(node) == before,
        "policy state unchanged on error",
    )?;

    // One robot's computer: only robot 1's frames.
    reset.robot = 1;
    round_trip(io, node, &Request::Reset(reset))?;
    let f = Frame {
        robot: 0,
        x: 5.0,
        y: 5.0,
        ..Frame::default()
    };
    let r = round_trip(io, node, &Request::Observe(f))?;
    ensure(
        r == Response::Error(ErrorReply {
            class: ErrorClass::Team,
            detail: 0x0001_0000,
        }),
        "single-robot node refuses another robot's frame",
    )
}

/// Swaps an `Act` request's first message with its `r`-th (no-op for other requests).
fn swap_first(req: &mut Request, r: usize) {
    if let Request::Act(a) = req {
        if r < a.messages.len() {
            a.messages.swap(0, r);
        }
    }
}

/// The dispatching dense kernel (SMLAD on DSP cores) against the portable one, on random
/// shapes (1–24 rows × 1–200 columns; every second case one of the architecture's widths,
/// which run the unrolled kernels, one in four with 60–80 rows, past a block of sums), weight alignments
/// (offset 0–3), weights, int16 and int8 inputs (x shorter than a row too), biases and
/// requantisers: every output equal. The token kernel (`linear_tokens`, 2 to 5 inputs) too,
/// on different inputs, some maybe short.
#[inline(never)]
fn check_kernels() -> Check {
    use cisense_runtime::policy::kernels::linear::{
        linear, linear_portable, linear_tokens, QLinear,
    };
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    const ROWS: usize = 80;
    let mut wbuf = [0u8; ROWS * 200 + 3];
    let mut bias = [0u8; ROWS * 4];
    let mut mult = [0u8; ROWS * 2];
    let mut shift = [0u8; ROWS];
    let mut x16 = [0i16; 200];
    let mut x8 = [0i8; 200];
    for case in 0..200u32 {
        let rows = if case % 4 == 1 {
            60 + (next() % 21) as usize
        } else {
            1 + (next() % 24) as usize
        };
        let cols = if case % 2 == 1 {
            use cisense_runtime::policy::arch::{D, EGO_IN, GRU_IN, HUM_IN};
            [HUM_IN, EGO_IN, D, GRU_IN][(next() % 4) as usize]
        } else {
            1 + (next() % 200) as usize
        };
        let off = (next() % 4) as usize;
        let xlen = if case % 5 == 0 { cols / 2 } else { cols };
        wbuf.iter_mut().for_each(|b| *b = next() as u8);
        for r in 0..rows {
            let b = (next() as i32) >> (8 + next() % 16);
            bias.get_mut(4 * r..4 * r + 4)
                .ok_or("kernels: bias")?
                .copy_from_slice(&b.to_le_bytes());
            let m = (next() % 32768) as i16;
            mult.get_mut(2 * r..2 * r + 2)
                .ok_or("kernels: mult")?
                .copy_from_slice(&m.to_le_bytes());
            *shift.get_mut(r).ok_or("kernels: shift")? = 1 + (next() % 62) as u8;
        }
        x16.iter_mut().for_each(|v| *v = next() as i16);
        x8.iter_mut().for_each(|v| *v = next() as i8);
        let l = QLinear::checked(
            rows,
            cols,
            wbuf.get(off..off + rows * cols).ok_or("kernels: w")?,
            bias.get(..4 * rows).ok_or("kernels: bias")?,
            mult.get(..2 * rows).ok_or("kernels: mult")?,
            shift.get(..rows).ok_or("kernels: shift")?,
        )
        .ok_or("kernels: layer rejected")?;
        let (mut a, mut b) = ([0i64; ROWS], [0i64; ROWS]);
        let id = |v: i64| v;
        linear(&l, x16.get(..xlen).unwrap_or(&[]), &mut a, id);
        linear_portable(&l, x16.get(..xlen).unwrap_or(&[]), &mut b, id);
        ensure(a == b, "kernels: SMLAD ≠ portable (int16 inputs)")?;
        linear(&l, x8.get(..xlen).unwrap_or(&[]), &mut a, id);
        linear_portable(&l, x8.get(..xlen).unwrap_or(&[]), &mut b, id);
        ensure(a == b, "kernels: SMLAD ≠ portable (int8 inputs)")?;
        // Three inputs: x16 from 0, x16 reversed-offset views and the int16 view of x8.
        let xb: [i16; 200] = core::array::from_fn(|i| x8.get(i).map_or(0, |v| i16::from(*v) * 251));
        let xs = [
            x16.get(..xlen).unwrap_or(&[]),
            x16.get(200 - cols..).unwrap_or(&[]),
            xb.get(..cols).unwrap_or(&[]),
        ];
        let (mut c0, mut c1, mut c2) = ([0i64; ROWS], [0i64; ROWS], [0i64; ROWS]);
        linear_tokens(&l, xs, [&mut c0, &mut c1, &mut c2], id);
        for (x, c) in xs.iter().zip([&c0, &c1, &c2]) {
            linear_portable(&l, x, &mut b, id);
            ensure(*c == b, "kernels: linear_tokens (3) ≠ portable")?;
        }
        let [xa, xb2, xc] = xs;
        linear_tokens(&l, [xb2, xa], [&mut c0, &mut c1], id);
        for (x, c) in [xb2, xa].iter().zip([&c0, &c1]) {
            linear_portable(&l, x, &mut b, id);
            ensure(*c == b, "kernels: linear_tokens (2) ≠ portable")?;
        }
        // Four and five inputs (the unrolled kernel's widest groups): two more views.
        let xd = x16.get(cols / 3..).unwrap_or(&[]);
        let xe = xb.get(200 - cols..).unwrap_or(&[]);
        let (mut c3, mut c4) = ([0i64; ROWS], [0i64; ROWS]);
        linear_tokens(
            &l,
            [xd, xa, xc, xb2, xe],
            [&mut c0, &mut c1, &mut c2, &mut c3, &mut c4],
            id,
        );
        for (x, c) in [xd, xa, xc, xb2, xe].iter().zip([&c0, &c1, &c2, &c3, &c4]) {
            linear_portable(&l, x, &mut b, id);
            ensure(*c == b, "kernels: linear_tokens (5) ≠ portable")?;
        }
        linear_tokens(
            &l,
            [xe, xd, xb2, xa],
            [&mut c0, &mut c1, &mut c2, &mut c3],
            id,
        );
        for (x, c) in [xe, xd, xb2, xa].iter().zip([&c0, &c1, &c2, &c3]) {
            linear_portable(&l, x, &mut b, id);
            ensure(*c == b, "kernels: linear_tokens (4) ≠ portable")?;
        }
    }
    Ok(())
}

/// Runs every check; `Err` names the first failure. `out` and `reader` are the server's
/// buffers, idle in this mode.
// Own frame: every check's requests (an `Act` is ≈ 6.6 KiB) must not add up in one.
#[inline(never)]
pub fn run(node: &mut TeamNode, reader: &mut FrameReader, out: &mut [u8; MAX_FRAME]) -> Check {
    let mut io = Io { out, reader };
    check_kernels()?;
    check_hand_worked(&mut io, node)?;
    check_golden()?;
    check_policy(&mut io, node)?;
    Ok(())
}
