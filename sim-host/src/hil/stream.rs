//! Byte-stream transports: child processes speaking the wire protocol on their stdin/stdout —
//! the `cisense-robot` program ([`StreamTransport::child_process`]) or the firmware under QEMU
//! ([`StreamTransport::qemu`]). One code path for both; one process for the whole team or one
//! per robot ([`Routing`]).
//!
//! Each [`Link`] owns a child, its stdin (requests are written whole and flushed), a reader
//! thread that feeds the child's stdout through a [`FrameReader`] and sends every decoded
//! [`Response`] (or [`DecodeError`], or end of stream) down a channel, and a stderr thread that
//! keeps the tail of the child's diagnostics for error messages. A receive waits on the
//! channel with a deadline, so:
//!
//! * no answer in time → the child is killed → [`HilError::Timeout`];
//! * end of stream (the child exited or closed stdout) → [`HilError::Dead`] with its exit
//!   status; a half-received frame at end of stream is [`HilError::Wire`] (`Truncated`);
//! * a frame that does not decode (COBS, CRC, postcard, unknown kind) → [`HilError::Wire`].
//!
//! With one process per robot, a phase's requests go to every robot first and the answers are
//! collected after, so the robots compute at the same time; a team process is asked one
//! request at a time.
use super::{HilError, Op, Transport};
use cisense_runtime::shield::Shield;
use cisense_runtime::wire::node::TEAM;
use cisense_runtime::wire::{
    Act, BeliefEstimates, BeliefStep, DecodeError, FrameReader, Request, Reset, Response,
    ShieldChunk, MAX_FRAME, PROTOCOL_VERSION,
};
use cisense_runtime::{Action, Detection, Frame, Message};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Timeouts of a byte-stream transport.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransportConfig {
    /// Longest wait for one response.
    pub timeout: Duration,
    /// Longest wait for the `Ready` of a `Reset` (includes the child's start-up).
    pub reset_timeout: Duration,
}

impl Default for TransportConfig {
    fn default() -> Self {
        TransportConfig {
            timeout: Duration::from_secs(10),
            reset_timeout: Duration::from_secs(60),
        }
    }
}

impl TransportConfig {
    /// `timeout` for every request; `Reset` waits at least 30 s (process start, QEMU boot).
    pub fn with_timeout(timeout: Duration) -> Self {
        TransportConfig {
            timeout,
            reset_timeout: timeout.max(Duration::from_secs(30)),
        }
    }
}

// One event per frame; a response is large, but so is every frame it came from.
#[allow(clippy::large_enum_variant)]
enum Event {
    Frame(Result<Response, DecodeError>),
    Eof,
}

const STDERR_TAIL: usize = 2000;

/// One robot's conversation over a child's stdin/stdout.
pub struct Link {
    child: Child,
    stdin: Option<ChildStdin>,
    rx: Receiver<Event>,
    stderr: Arc<Mutex<String>>,
    threads: Vec<JoinHandle<()>>,
    out: Box<[u8; MAX_FRAME]>,
}

impl Link {
    /// Spawns `cmd` with piped stdio (`robot` names it in errors).
    pub fn spawn(robot: u8, mut cmd: Command) -> Result<Link, HilError> {
        let prog = format!("{:?}", cmd.get_program());
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| HilError::Setup(format!("robot {robot}: cannot start {prog}: {e}")))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take();
        let stderr_pipe = child.stderr.take();
        let (tx, rx) = mpsc::channel();
        let mut threads = Vec::new();
        if let Some(mut stdout) = stdout {
            threads.push(std::thread::spawn(move || {
                let mut reader: Box<FrameReader> = Box::default();
                let mut buf = [0u8; 4096];
                loop {
                    match stdout.read(&mut buf) {
                        Ok(0) | Err(_) => {
                            if reader.pending() > 0 {
                                let _ = tx.send(Event::Frame(Err(DecodeError::Truncated)));
                            }
                            let _ = tx.send(Event::Eof);
                            return;
                        }
                        Ok(n) => {
                            for &b in &buf[..n] {
                                if let Some(body) = reader.push(b) {
                                    let r = body.and_then(Response::decode);
                                    if tx.send(Event::Frame(r)).is_err() {
                                        return;
                                    }
                                }
                            }
                        }
                    }
                }
            }));
        }
        let stderr = Arc::new(Mutex::new(String::new()));
        if let Some(pipe) = stderr_pipe {
            let tail = stderr.clone();
            threads.push(std::thread::spawn(move || {
                for line in BufReader::new(pipe).lines() {
                    let Ok(line) = line else { return };
                    let mut t = tail.lock().unwrap_or_else(|e| e.into_inner());
                    t.push_str(&line);
                    t.push('\n');
                    if t.len() > 2 * STDERR_TAIL {
                        let cut = t.len() - STDERR_TAIL;
                        let cut = (cut..t.len()).find(|&i| t.is_char_boundary(i)).unwrap_or(0);
                        t.drain(..cut);
                    }
                }
            }));
        }
        Ok(Link {
            child,
            stdin,
            rx,
            stderr,
            threads,
            out: Box::new([0u8; MAX_FRAME]),
        })
    }

    /// The tail of what the child wrote on stderr.
    pub fn stderr_tail(&self) -> String {
        let t = self.stderr.lock().unwrap_or_else(|e| e.into_inner());
        let start = t.len().saturating_sub(STDERR_TAIL);
        let start = (start..=t.len())
            .find(|&i| t.is_char_boundary(i))
            .unwrap_or(0);
        t[start..].to_string()
    }

    fn dead(&mut self, robot: u8, step: u32, op: Op) -> HilError {
        // Give the process a moment to finish exiting so its status can be reported.
        let t = Instant::now();
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break s.to_string(),
                Ok(None) if t.elapsed() < Duration::from_millis(500) => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                Ok(None) => break "still running, output closed".to_string(),
                Err(e) => break format!("status unknown: {e}"),
            }
        };
        // Let the stderr thread drain what the process said last.
        std::thread::sleep(Duration::from_millis(20));
        HilError::Dead {
            robot,
            step,
            op,
            status,
            stderr: self.stderr_tail(),
        }
    }

    /// Waits until the child's stderr contains `marker` (its "ready" line), or it dies, or
    /// `deadline` passes.
    fn wait_ready(&mut self, robot: u8, marker: &str, deadline: Instant) -> Result<(), HilError> {
        let start = Instant::now();
        loop {
            if self.stderr_tail().contains(marker) {
                return Ok(());
            }
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return Err(self.dead(robot, 0, Op::Reset));
            }
            if Instant::now() >= deadline {
                super::reap::kill_tree(&mut self.child);
                return Err(HilError::Timeout {
                    robot,
                    step: 0,
                    op: Op::Reset,
                    after: start.elapsed(),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Writes one request frame.
    pub fn send(&mut self, robot: u8, req: &Request, step: u32, op: Op) -> Result<(), HilError> {
        let bytes = req.encode(&mut self.out[..]).map_err(|e| HilError::Send {
            robot,
            step,
            op,
            what: e.to_string(),
        })?;
        let ok = match self.stdin.as_mut() {
            Some(w) => w.write_all(bytes).and_then(|_| w.flush()).is_ok(),
            None => false,
        };
        if ok {
            Ok(())
        } else {
            Err(self.dead(robot, step, op))
        }
    }

    /// Waits for one response until `deadline`.
    pub fn recv(
        &mut self,
        robot: u8,
        deadline: Instant,
        step: u32,
        op: Op,
    ) -> Result<Response, HilError> {
        let wait = deadline.saturating_duration_since(Instant::now());
        match self.rx.recv_timeout(wait) {
            Ok(Event::Frame(Ok(r))) => Ok(r),
            Ok(Event::Frame(Err(error))) => Err(HilError::Wire {
                robot,
                step,
                op,
                error,
            }),
            Ok(Event::Eof) | Err(RecvTimeoutError::Disconnected) => Err(self.dead(robot, step, op)),
            Err(RecvTimeoutError::Timeout) => {
                super::reap::kill_tree(&mut self.child);
                Err(HilError::Timeout {
                    robot,
                    step,
                    op,
                    after: wait,
                })
            }
        }
    }

    /// Closes stdin and waits up to `timeout` for the child to exit (killing it after).
    fn finish(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        self.stdin = None;
        let t = Instant::now();
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) => return Some(s),
                Ok(None) if t.elapsed() < timeout => std::thread::sleep(Duration::from_millis(2)),
                _ => {
                    super::reap::kill_tree(&mut self.child);
                    return None;
                }
            }
        }
    }
}

/// How long dropping a link waits for its reader threads once the child is gone. The child's
/// descendants are killed with it ([`super::reap`]), so the pipes close; where they cannot be
/// found (no `/proc`, or a process that left the tree with `setsid` and a double fork) a
/// reader blocked in `read` is left behind, detached, instead of holding the host past its
/// timeout.
const READER_GRACE: Duration = Duration::from_millis(200);

impl Drop for Link {
    fn drop(&mut self) {
        self.stdin = None;
        if !matches!(self.child.try_wait(), Ok(Some(_))) {
            super::reap::kill_tree(&mut self.child);
        }
        let t0 = Instant::now();
        while self.threads.iter().any(|t| !t.is_finished()) && t0.elapsed() < READER_GRACE {
            std::thread::sleep(Duration::from_millis(2));
        }
        for t in self.threads.drain(..) {
            if t.is_finished() {
                let _ = t.join();
            }
        }
    }
}

/// How a robot's process is started: robot index (or [`TEAM`] for a team process) → command.
pub type Spawner = Box<dyn Fn(u8) -> Command + Send>;

/// Which robots a process serves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Routing {
    /// One process for the whole team (`Reset.robot = TEAM`): the firmware's `serve` mode,
    /// one emulated computer per team. Requests are strictly one at a time.
    #[default]
    Team,
    /// One process per robot (`Reset.robot = i`), as robots with their own computers; a
    /// phase's requests go to all robots before the answers are read.
    PerRobot,
}

/// Robots behind child processes' stdin/stdout.
pub struct StreamTransport {
    name: String,
    spawn: Spawner,
    cfg: TransportConfig,
    routing: Routing,
    links: Vec<Link>,
    robots: u8,
    rtts: Vec<u32>,
    rtt_ops: Vec<Op>,
    blob_fnv: Option<u32>,
    ready_marker: Option<String>,
}

/// FNV-1a (32-bit) of a blob, as the firmware reports the blob it links
/// (`cisense-fw: blob=… blob_fnv=0x…` on its stderr).
pub fn fnv1a(bytes: &[u8]) -> u32 {
    let mut h = 0x811C_9DC5u32;
    for &b in bytes {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

/// The `cisense-robot` program next to the current executable (or one folder up, for test
/// binaries in `target/<profile>/deps`), if there.
pub fn robot_bin_near_exe() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    let name = format!("cisense-robot{}", std::env::consts::EXE_SUFFIX);
    [dir.join(&name), dir.parent()?.join(&name)]
        .into_iter()
        .find(|p| p.is_file())
}

/// The QEMU command line of the firmware's `serve` mode on the Cortex-M4F board (see
/// [`super::board::Board::qemu_command`] for the others): `-serial stdio` rather than
/// `-nographic`, so the monitor does not eat `0x01` bytes of the binary stream.
pub fn qemu_command(firmware: &Path) -> Command {
    super::board::Board::Mps2An386.qemu_command(firmware, "serve")
}

fn us(t: Instant) -> u32 {
    t.elapsed().as_micros().min(u128::from(u32::MAX)) as u32
}

impl StreamTransport {
    /// Robots started by `spawn` at `reset` (once per robot, or once for the team).
    pub fn new(name: &str, spawn: Spawner, routing: Routing, cfg: TransportConfig) -> Self {
        StreamTransport {
            name: name.to_string(),
            spawn,
            cfg,
            routing,
            links: Vec::new(),
            robots: 0,
            rtts: Vec::new(),
            rtt_ops: Vec::new(),
            blob_fnv: None,
            ready_marker: None,
        }
    }

    /// `robot_bin --blob BLOB [extra…]` (the `cisense-robot` program).
    pub fn child_process(
        robot_bin: &Path,
        blob: &Path,
        extra: Vec<String>,
        routing: Routing,
        cfg: TransportConfig,
    ) -> Self {
        let bin = robot_bin.to_path_buf();
        let blob = blob.to_path_buf();
        Self::new(
            "process",
            Box::new(move |_robot| {
                let mut c = Command::new(&bin);
                c.arg("--blob").arg(&blob).args(&extra);
                c
            }),
            routing,
            cfg,
        )
    }

    /// The firmware ELF under `qemu-system-arm` (mps2-an386) in `serve` mode. The policy is
    /// the blob linked into the firmware at build time.
    pub fn qemu(firmware: &Path, routing: Routing, cfg: TransportConfig) -> Self {
        Self::qemu_board(super::board::Board::Mps2An386, firmware, routing, cfg)
    }

    /// The firmware ELF built for `board`, under QEMU in `serve` mode.
    pub fn qemu_board(
        board: super::board::Board,
        firmware: &Path,
        routing: Routing,
        cfg: TransportConfig,
    ) -> Self {
        let fw = firmware.to_path_buf();
        Self::new(
            "qemu",
            Box::new(move |_robot| board.qemu_command(&fw, "serve")),
            routing,
            cfg,
        )
    }

    /// After `Reset`, require the robots to report (on stderr, as the firmware does:
    /// `blob_fnv=0x…`) that they link exactly `blob`; a different blob is a setup error, so a
    /// firmware built with other weights is never compared as if it ran the host's.
    pub fn expect_blob(mut self, blob: &[u8]) -> Self {
        self.blob_fnv = Some(fnv1a(blob));
        self
    }

    fn check_blob(&self) -> Result<(), HilError> {
        let Some(want) = self.blob_fnv else {
            return Ok(());
        };
        for (i, link) in self.links.iter().enumerate() {
            let t = Instant::now();
            let got = loop {
                let tail = link.stderr_tail();
                let found = tail
                    .rsplit("blob_fnv=0x")
                    .next()
                    .filter(|_| tail.contains("blob_fnv=0x"));
                if let Some(hex) = found {
                    let hex: String = hex.chars().take_while(char::is_ascii_hexdigit).collect();
                    break u32::from_str_radix(&hex, 16).ok();
                }
                if t.elapsed() > Duration::from_secs(2) {
                    break None;
                }
                std::thread::sleep(Duration::from_millis(10));
            };
            match got {
                Some(g) if g == want => {}
                Some(g) => {
                    return Err(HilError::Setup(format!(
                        "robot process {i} links a different weight blob (fnv {g:#010x}, host blob {want:#010x}); rebuild the firmware with CISENSE_BLOB"
                    )))
                }
                None => {
                    return Err(HilError::Setup(format!(
                        "robot process {i} did not report its weight blob (no `blob_fnv=` on stderr)"
                    )))
                }
            }
        }
        Ok(())
    }

    /// What the robot processes wrote on stderr (diagnostics; QEMU: the firmware's).
    pub fn stderr_tails(&self) -> Vec<String> {
        self.links.iter().map(Link::stderr_tail).collect()
    }

    fn link(&mut self, robot: u8, step: u32, op: Op) -> Result<&mut Link, HilError> {
        let i = match self.routing {
            Routing::Team => 0,
            Routing::PerRobot => usize::from(robot),
        };
        self.links.get_mut(i).ok_or(HilError::Unexpected {
            robot,
            step,
            op,
            what: "no such robot (reset first)".into(),
        })
    }

    fn unexpected(robot: u8, step: u32, op: Op, r: &Response) -> HilError {
        match r {
            Response::Error(reply) => HilError::Rejected {
                robot,
                step,
                op,
                reply: *reply,
            },
            other => HilError::Unexpected {
                robot,
                step,
                op,
                what: format!("response kind 0x{:02x}", other.kind()),
            },
        }
    }

    /// One request per `(robot, request)`, answered in order. Per-robot processes get all their
    /// requests before any answer is read; a team process gets them one at a time, so every
    /// round trip is timed alone.
    fn round(
        &mut self,
        reqs: &[(u8, Request)],
        step: u32,
        op: Op,
        timeout: Duration,
    ) -> Result<Vec<Response>, HilError> {
        let mut out = Vec::with_capacity(reqs.len());
        if self.routing == Routing::Team {
            for (robot, req) in reqs {
                let t = Instant::now();
                let link = self.link(*robot, step, op)?;
                link.send(*robot, req, step, op)?;
                out.push(link.recv(*robot, t + timeout, step, op)?);
                self.rtts.push(us(t));
                self.rtt_ops.push(op);
            }
            return Ok(out);
        }
        let mut sent = Vec::with_capacity(reqs.len());
        for (robot, req) in reqs {
            self.link(*robot, step, op)?.send(*robot, req, step, op)?;
            sent.push(Instant::now());
        }
        for ((robot, _), t) in reqs.iter().zip(sent) {
            let r = self
                .link(*robot, step, op)?
                .recv(*robot, t + timeout, step, op)?;
            self.rtts.push(us(t));
            self.rtt_ops.push(op);
            out.push(r);
        }
        Ok(out)
    }
}

impl Transport for StreamTransport {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(
        &mut self,
        robots: u8,
        reset: &Reset,
        shield: Option<&Shield>,
    ) -> Result<(), HilError> {
        let procs = match self.routing {
            Routing::Team => 1,
            Routing::PerRobot => robots,
        };
        if self.links.len() != usize::from(procs) {
            self.links.clear();
            for r in 0..procs {
                let who = if self.routing == Routing::Team {
                    TEAM
                } else {
                    r
                };
                let cmd = (self.spawn)(who);
                self.links.push(Link::spawn(r, cmd)?);
            }
            if let Some(marker) = self.ready_marker.clone() {
                let deadline = Instant::now() + self.cfg.reset_timeout;
                for (r, link) in self.links.iter_mut().enumerate() {
                    link.wait_ready(r as u8, &marker, deadline)?;
                }
            }
        }
        self.robots = robots;
        let reqs: Vec<(u8, Request)> = (0..procs)
            .map(|r| {
                let mut x = reset.clone();
                x.robot = if self.routing == Routing::Team {
                    TEAM
                } else {
                    r
                };
                (r, Request::Reset(x))
            })
            .collect();
        let timeout = self.cfg.reset_timeout;
        let resps = self.round(&reqs, 0, Op::Reset, timeout)?;
        // Start-up is not a round trip of the episode.
        self.rtts.clear();
        self.rtt_ops.clear();
        for (i, resp) in resps.iter().enumerate() {
            let robot = i as u8;
            match resp {
                Response::Ready(ready) => {
                    let bad = |what: String| HilError::Unexpected {
                        robot,
                        step: 0,
                        op: Op::Reset,
                        what,
                    };
                    if ready.version != PROTOCOL_VERSION {
                        return Err(bad(format!("protocol version {}", ready.version)));
                    }
                    if !ready.policy {
                        return Err(bad("the robot has no policy loaded".into()));
                    }
                    if ready.humans != reset.limits.humans {
                        return Err(bad(format!("tracks {} humans", ready.humans)));
                    }
                }
                other => return Err(Self::unexpected(robot, 0, Op::Reset, other)),
            }
        }
        // The wall map, chunk by chunk, to every process; each ack must count the bytes so far,
        // and the last one the whole map.
        for c in shield.iter().flat_map(|s| ShieldChunk::split(*s)) {
            let reqs: Vec<(u8, Request)> = (0..procs)
                .map(|r| (r, Request::Shield(c.clone())))
                .collect();
            let resps = self.round(&reqs, 0, Op::Shield, timeout)?;
            let want = c.offset as usize + c.bits.len();
            let last = want == shield.map_or(0, |s| s.map.bits().len());
            for (i, resp) in resps.iter().enumerate() {
                match resp {
                    Response::ShieldAck(ack)
                        if ack.received as usize == want
                            && (!last || ack.received == ack.total) => {}
                    other => return Err(Self::unexpected(i as u8, 0, Op::Shield, other)),
                }
            }
        }
        self.rtts.clear();
        self.rtt_ops.clear();
        self.check_blob()
    }

    fn observe(&mut self, robot: u8, frame: &Frame) -> Result<Message, HilError> {
        let timeout = self.cfg.timeout;
        let r = self.round(
            &[(robot, Request::Observe(frame.clone()))],
            frame.step,
            Op::Observe,
            timeout,
        )?;
        check_message(robot, frame.step, r.first())
    }

    fn act(&mut self, robot: u8, step: u32, messages: &[Message]) -> Result<Action, HilError> {
        let req = act_request(robot, step, messages)?;
        let timeout = self.cfg.timeout;
        let r = self.round(&[(robot, req)], step, Op::Act, timeout)?;
        check_action(robot, step, r.first())
    }

    fn observe_team(&mut self, frames: &[Frame]) -> Result<Vec<Message>, HilError> {
        let step = frames.first().map_or(0, |f| f.step);
        let reqs: Vec<(u8, Request)> = frames
            .iter()
            .enumerate()
            .map(|(i, f)| (i as u8, Request::Observe(f.clone())))
            .collect();
        let timeout = self.cfg.timeout;
        let resps = self.round(&reqs, step, Op::Observe, timeout)?;
        frames
            .iter()
            .enumerate()
            .map(|(i, f)| check_message(i as u8, f.step, resps.get(i)))
            .collect()
    }

    fn act_team(&mut self, step: u32, messages: &[Message]) -> Result<Vec<Action>, HilError> {
        let reqs = (0..messages.len())
            .map(|i| Ok((i as u8, act_request(i as u8, step, messages)?)))
            .collect::<Result<Vec<_>, HilError>>()?;
        let timeout = self.cfg.timeout;
        let resps = self.round(&reqs, step, Op::Act, timeout)?;
        (0..messages.len())
            .map(|i| check_action(i as u8, step, resps.get(i)))
            .collect()
    }

    fn belief(&mut self, step: u32, detections: &[Detection]) -> Result<BeliefEstimates, HilError> {
        let mut d = heapless::Vec::new();
        for x in detections {
            d.push(*x).map_err(|_| HilError::Send {
                robot: 0,
                step,
                op: Op::Belief,
                what: format!(
                    "{} team detections exceed the wire's capacity",
                    detections.len()
                ),
            })?;
        }
        let req = Request::Belief(BeliefStep {
            step,
            detections: d,
        });
        let timeout = self.cfg.timeout;
        let r = self.round(&[(0, req)], step, Op::Belief, timeout)?;
        match r.into_iter().next() {
            Some(Response::BeliefEstimates(b)) if b.step == step => Ok(b),
            Some(Response::BeliefEstimates(b)) => Err(HilError::Unexpected {
                robot: 0,
                step,
                op: Op::Belief,
                what: format!("estimates of step {}", b.step),
            }),
            Some(other) => Err(Self::unexpected(0, step, Op::Belief, &other)),
            None => Err(HilError::Unexpected {
                robot: 0,
                step,
                op: Op::Belief,
                what: "no response".into(),
            }),
        }
    }

    fn shutdown(&mut self) -> Result<(), HilError> {
        let n = self.links.len();
        let reqs: Vec<(u8, Request)> = (0..n).map(|i| (i as u8, Request::Shutdown(0))).collect();
        let timeout = self.cfg.timeout;
        let resps = self.round(&reqs, 0, Op::Shutdown, timeout)?;
        // The shutdown round is not part of the episode.
        self.rtts.truncate(self.rtts.len().saturating_sub(n));
        self.rtt_ops.truncate(self.rtts.len());
        for (i, r) in resps.iter().enumerate() {
            if !matches!(r, Response::Stats(_)) {
                return Err(Self::unexpected(i as u8, 0, Op::Shutdown, r));
            }
        }
        for (i, link) in self.links.iter_mut().enumerate() {
            match link.finish(timeout) {
                Some(s) if s.success() => {}
                Some(s) => {
                    return Err(HilError::Dead {
                        robot: i as u8,
                        step: 0,
                        op: Op::Shutdown,
                        status: s.to_string(),
                        stderr: link.stderr_tail(),
                    })
                }
                None => {
                    return Err(HilError::Timeout {
                        robot: i as u8,
                        step: 0,
                        op: Op::Shutdown,
                        after: timeout,
                    })
                }
            }
        }
        self.links.clear();
        Ok(())
    }

    fn rtts_us(&self) -> &[u32] {
        &self.rtts
    }

    fn rtt_ops(&self) -> &[Op] {
        &self.rtt_ops
    }
}

/// `Act` for `robot`: the team's messages with `robot`'s own first (a team process answers
/// for the robot of the first message; a robot's own process accepts any order).
fn act_request(robot: u8, step: u32, messages: &[Message]) -> Result<Request, HilError> {
    let mut m = heapless::Vec::new();
    let own = messages.iter().filter(|x| x.robot == robot);
    let rest = messages.iter().filter(|x| x.robot != robot);
    for x in own.chain(rest) {
        m.push(x.clone()).map_err(|_| HilError::Send {
            robot,
            step,
            op: Op::Act,
            what: format!("{} messages exceed the team capacity", messages.len()),
        })?;
    }
    Ok(Request::Act(Act { step, messages: m }))
}

fn check_message(robot: u8, step: u32, r: Option<&Response>) -> Result<Message, HilError> {
    let Some(r) = r else {
        return Err(no_response(robot, step, Op::Observe));
    };
    match r {
        Response::Message(m) if m.robot == robot && m.step == step => Ok(m.clone()),
        Response::Message(m) => Err(HilError::Unexpected {
            robot,
            step,
            op: Op::Observe,
            what: format!("message of robot {} step {}", m.robot, m.step),
        }),
        other => Err(StreamTransport::unexpected(robot, step, Op::Observe, other)),
    }
}

fn check_action(robot: u8, step: u32, r: Option<&Response>) -> Result<Action, HilError> {
    let Some(r) = r else {
        return Err(no_response(robot, step, Op::Act));
    };
    match r {
        Response::Action(a) if a.robot == robot && a.step == step => Ok(a.action),
        Response::Action(a) => Err(HilError::Unexpected {
            robot,
            step,
            op: Op::Act,
            what: format!("action of robot {} step {}", a.robot, a.step),
        }),
        other => Err(StreamTransport::unexpected(robot, step, Op::Act, other)),
    }
}

fn no_response(robot: u8, step: u32, op: Op) -> HilError {
    HilError::Unexpected {
        robot,
        step,
        op,
        what: "no response".into(),
    }
}
