//! Host-in-the-loop: every robot's policy and the team belief behind a byte-stream transport
//! must give bit-identical messages, actions and belief estimates to the in-process run, and
//! transport faults must be typed errors naming the robot and the step, within the timeout.
//!
//! * `process_*`: the `cisense-robot` program (built here as `hil-robot`) on stdin/stdout.
//! * `faults_*`: `hil-robot --fault …` dies, garbles, truncates or hangs mid-episode.
//! * `qemu_*`: the firmware (`firmware/`) under QEMU — the full 500-step episode on the
//!   Cortex-M4F (mps2-an386), a 60-step one on every other board — built as
//!   `tests/qemu.rs` builds it. Without `qemu-system-arm` the test is skipped with a message —
//!   unless `CI` is set, where a missing QEMU fails it.
use cisense_runtime::shield::Shield;
use cisense_sim_host::episode::{run_episode, Env, EpisodeOptions, Sensing};
use cisense_sim_host::hil::stream::Routing;
use cisense_sim_host::hil::{
    run_hil, run_reference, HilError, HilReport, Op, RunError, StreamTransport, Transport,
    TransportConfig,
};
use cisense_sim_host::planners::marl::{Acting, MarlModel, MarlPlanner, PolicyWeights};
use cisense_sim_host::planners::shield::for_site;
use cisense_sim_host::scenario::Scenario;
use cisense_sim_host::world::Site;
use cisense_tests::{boards, firmware, firmware_for, qemu_or_skip, Board};
use std::path::{Path, PathBuf};

use std::sync::Arc;
use std::time::{Duration, Instant};

const ROBOT: &str = env!("CARGO_BIN_EXE_hil-robot");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The blob the firmware links by default (its build.rs): the shipped policy if it exists,
/// else the runtime's committed test blob. The host side uses the same bytes.
fn blob_path() -> PathBuf {
    let shipped = root().join("weights/policies/marl-n5.cisw");
    if shipped.exists() {
        shipped
    } else {
        root().join("runtime/tests/data/policy.cisw")
    }
}

fn setup(robots: usize) -> (Scenario, Arc<Site>, MarlModel) {
    let mut s = Scenario::default();
    s.robots.count = robots;
    s.validate().expect("scenario");
    let model = MarlModel::load(&blob_path()).expect("blob");
    model.check(&s).expect("blob fits the default scenario");
    let site = Site::generate(&s).expect("site");
    (s, site, model)
}

/// The site's wall shield: what `cisense eval`'s `marl` acts behind, sent to the robots.
fn shield(s: &Scenario, site: &Site) -> Option<Arc<Shield>> {
    Some(Arc::new(for_site(&site.map.grid, s).expect("shield")))
}

fn opts(steps: u32) -> EpisodeOptions {
    EpisodeOptions {
        steps: Some(steps),
        ..Default::default()
    }
}

fn process(extra: &[&str], routing: Routing, timeout: Duration) -> Box<dyn Transport> {
    Box::new(StreamTransport::child_process(
        Path::new(ROBOT),
        &blob_path(),
        extra.iter().map(|s| s.to_string()).collect(),
        routing,
        TransportConfig::with_timeout(timeout),
    ))
}

fn assert_identical(r: &HilReport) {
    assert_identical_steps(r, 500);
}

fn assert_identical_steps(r: &HilReport, steps: u32) {
    eprintln!(
        "{}: identical={} first_divergence={:?} rtt_us_median={} requests={} wall={:.2}s (reference {:.2}s)",
        r.target, r.identical, r.first_divergence, r.rtt_us_median, r.requests, r.wall_s, r.reference_wall_s
    );
    assert!(r.identical, "diverged at {:?}", r.first_divergence);
    assert!(r.digest_equal, "episode digests differ");
    assert!(
        r.belief_equal,
        "the robots' belief differs from Env::belief() at {:?}",
        r.belief_divergence
    );
    assert_eq!(r.steps, steps);
}

#[test]
fn reference_is_the_marl_planner() {
    // The in-process reference makes the calls MarlPlanner makes: same episode digest, with
    // the wall shield (`marl`) and without (`marl-raw`); and the shield changes the episode.
    let (s, site, model) = setup(5);
    let o = opts(200);
    let sh = shield(&s, &site);
    let run_marl = |p: &mut MarlPlanner| {
        let mut w = Env::new(&s, site.clone(), 3, vec![], Sensing::Team).unwrap();
        run_episode(&mut w, p, &o).unwrap().digest
    };
    let run_ref = |sh: Option<Arc<Shield>>| {
        let mut w = Env::new(&s, site.clone(), 3, vec![], Sensing::Team).unwrap();
        run_reference(&mut w, model, sh, &o).unwrap()
    };
    let raw = run_ref(None);
    assert_eq!(
        run_marl(&mut MarlPlanner::new(
            PolicyWeights::Quantised(model.weights),
            Acting::Greedy,
            None
        )),
        raw.result.digest
    );
    assert_eq!(raw.records.len(), 201);
    let shielded = run_ref(sh.clone());
    let marl = run_marl(&mut MarlPlanner::new(
        PolicyWeights::Quantised(model.weights),
        Acting::Shielded,
        sh,
    ));
    assert_eq!(marl, shielded.result.digest);
    assert_ne!(raw.result.digest, shielded.result.digest);
}

#[test]
fn process_team_is_bit_identical_over_a_full_episode() {
    let (s, site, model) = setup(5);
    let t = process(&[], Routing::Team, Duration::from_secs(10));
    let sh = shield(&s, &site);
    let r = run_hil(&s, site, 1, model, t, sh, &opts(500)).unwrap();
    assert_identical(&r);
    assert_eq!(
        r.requests,
        500 * 10 + 501,
        "5 observe + 5 act per step, 501 beliefs"
    );
}

#[test]
fn process_per_robot_is_bit_identical_over_a_full_episode() {
    let (s, site, model) = setup(5);
    let t = process(&[], Routing::PerRobot, Duration::from_secs(10));
    let sh = shield(&s, &site);
    let r = run_hil(&s, site, 2, model, t, sh, &opts(500)).unwrap();
    assert_identical(&r);
}

/// The robots' shared belief, fused on the robot from the team's messages, is the host's
/// `Env::belief()` bit for bit at every step — in process and in a robot process (the node
/// checks that the host's detections of a step are those the messages fused: unit tests in
/// `runtime/src/wire/node.rs`). Prints the messages' mean size (docs/wire.md's figures).
#[test]
fn robots_belief_is_env_belief_at_every_step() {
    use cisense_sim_host::hil::{run_transported, InProcess};
    let (s, site, model) = setup(5);
    let sh = shield(&s, &site);
    let o = opts(200);
    let transports: Vec<Box<dyn Transport>> = vec![
        Box::new(InProcess::new(model.weights)),
        process(&[], Routing::Team, Duration::from_secs(10)),
    ];
    for t in transports {
        let name = t.name().to_string();
        let mut env = Env::new(&s, site.clone(), 4, vec![], Sensing::Team).unwrap();
        let run = run_transported(&mut env, t, sh.clone(), &o).unwrap();
        assert_eq!(run.belief_divergence, None, "{name}");
        assert_eq!(run.records.len(), 201);
        let seen: usize = run
            .records
            .iter()
            .flat_map(|r| &r.messages)
            .map(|m| m.detections.len())
            .sum();
        assert!(
            seen > 0,
            "{name}: the messages carry the robots' detections"
        );
        let msgs: Vec<_> = run.records.iter().flat_map(|r| &r.messages).collect();
        let bytes: usize = msgs.iter().map(|m| m.encoded_len()).sum();
        let mean_with = |k: usize| {
            let v: Vec<usize> = msgs
                .iter()
                .filter(|m| m.detections.len() == k)
                .map(|m| m.encoded_len())
                .collect();
            (
                v.iter().sum::<usize>() as f64 / v.len().max(1) as f64,
                v.len(),
            )
        };
        // One team step on the host link: the framed Act (COBS, kind, CRC) of step 100.
        let mut req = cisense_runtime::wire::Act {
            step: 100,
            messages: Default::default(),
        };
        for m in &run.records[100].messages {
            req.messages.push(m.clone()).unwrap();
        }
        let mut buf = vec![0u8; cisense_runtime::wire::MAX_FRAME];
        let framed = cisense_runtime::wire::Request::Act(req)
            .encode(&mut buf)
            .unwrap()
            .len();
        eprintln!(
            "{name}: 200 steps, {seen} detections in {} messages ({:.2} per robot-step), \
             mean message {:.1} B postcard; with 0 detections {:.1} B ({} msgs), with 1 {:.1} B \
             ({} msgs), with 2 {:.1} B ({} msgs); bound {} B; step 100's framed Act {framed} B",
            msgs.len(),
            seen as f64 / msgs.len() as f64,
            bytes as f64 / msgs.len() as f64,
            mean_with(0).0,
            mean_with(0).1,
            mean_with(1).0,
            mean_with(1).1,
            mean_with(2).0,
            mean_with(2).1,
            cisense_runtime::message::MESSAGE_MAX_BYTES,
        );
    }
    // Fixed cameras send no messages: refused up front.
    let fixed = vec![cisense_sim_host::sensors::camera::Pose {
        x: 5.0,
        y: 5.0,
        theta: 0.0,
    }];
    let mut env = Env::new(&s, site.clone(), 4, fixed, Sensing::Team).unwrap();
    let r = run_transported(&mut env, Box::new(InProcess::new(model.weights)), None, &o);
    assert!(matches!(r, Err(RunError::Transport(HilError::Setup(_)))));
}

/// Runs a 40-step episode against a faulty robot; returns the error and how long it took.
fn faulty(fault: &str, robot: &str, routing: Routing, timeout: Duration) -> (HilError, Duration) {
    let (s, site, model) = setup(5);
    let t0 = Instant::now();
    let t = process(
        &["--fault", fault, "--fault-robot", robot],
        routing,
        timeout,
    );
    match run_hil(&s, site, 4, model, t, None, &opts(40)) {
        Ok(r) => panic!("a faulty robot ({fault}) gave a report: {r:?}"),
        Err(RunError::Transport(e)) => {
            eprintln!("{fault}: {e}");
            (e, t0.elapsed())
        }
        Err(e) => panic!("not a transport error: {e}"),
    }
}

#[test]
fn faults_dead_child_names_robot_and_step() {
    for routing in [Routing::Team, Routing::PerRobot] {
        let (e, _) = faulty("die-at=7", "2", routing, Duration::from_secs(10));
        match &e {
            HilError::Dead {
                robot: 2,
                step: 7,
                op: Op::Observe,
                status,
                stderr,
            } => {
                assert!(status.contains('3'), "{status}");
                assert!(stderr.contains("fault injected"), "{stderr}");
            }
            other => panic!("{routing:?}: {other:?}"),
        }
        assert!(e.to_string().contains("robot 2, step 7"), "{e}");
    }
}

#[test]
fn faults_garbled_frame_is_a_wire_error() {
    let (e, _) = faulty("garbage-at=3", "1", Routing::Team, Duration::from_secs(10));
    assert!(
        matches!(
            e,
            HilError::Wire {
                robot: 1,
                step: 3,
                op: Op::Observe,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn faults_truncated_frame_is_a_wire_error() {
    let (e, _) = faulty(
        "truncate-at=4",
        "3",
        Routing::PerRobot,
        Duration::from_secs(10),
    );
    assert!(
        matches!(
            e,
            HilError::Wire {
                robot: 3,
                step: 4,
                op: Op::Observe,
                error: cisense_runtime::wire::DecodeError::Truncated,
            }
        ),
        "{e:?}"
    );
}

#[test]
fn faults_hung_child_times_out() {
    let timeout = Duration::from_millis(400);
    let (e, took) = faulty("hang-at=5", "4", Routing::Team, timeout);
    assert!(
        matches!(
            e,
            HilError::Timeout {
                robot: 4,
                step: 5,
                op: Op::Observe,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(took < Duration::from_secs(10), "took {took:?}");
}

// ---- QEMU -------------------------------------------------------------------------------------

#[test]
fn qemu_team_is_bit_identical_over_a_full_episode() {
    if !qemu_or_skip("qemu_team_is_bit_identical_over_a_full_episode") {
        return;
    }
    let (s, site, model) = setup(5);
    let blob = std::fs::read(blob_path()).unwrap();
    let t = StreamTransport::qemu(
        firmware(),
        Routing::Team,
        TransportConfig::with_timeout(Duration::from_secs(30)),
    )
    .expect_blob(&blob);
    let t0 = Instant::now();
    let sh = shield(&s, &site);
    let r = run_hil(&s, site, 1, model, Box::new(t), sh, &opts(500)).unwrap();
    eprintln!("qemu episode: {:.1} s wall", t0.elapsed().as_secs_f64());
    assert_identical(&r);
}

/// Steps of the HIL episode on the boards other than the M4 (CI time: the M4 runs all 500).
const OTHER_BOARD_STEPS: u32 = 60;

#[test]
fn qemu_team_is_bit_identical_on_every_board() {
    if !qemu_or_skip("qemu_team_is_bit_identical_on_every_board") {
        return;
    }
    let (s, site, model) = setup(5);
    let blob = std::fs::read(blob_path()).unwrap();
    for board in boards().into_iter().filter(|b| *b != Board::Mps2An386) {
        let t = StreamTransport::qemu_board(
            board,
            firmware_for(board),
            Routing::Team,
            TransportConfig::with_timeout(Duration::from_secs(30)),
        )
        .expect_blob(&blob);
        let t0 = Instant::now();
        let sh = shield(&s, &site);
        let r = run_hil(
            &s,
            site.clone(),
            1,
            model.clone(),
            Box::new(t),
            sh,
            &opts(OTHER_BOARD_STEPS),
        )
        .unwrap();
        eprintln!(
            "qemu episode on {board} ({}): {OTHER_BOARD_STEPS} steps, {:.1} s wall",
            board.core(),
            t0.elapsed().as_secs_f64()
        );
        assert_identical_steps(&r, OTHER_BOARD_STEPS);
    }
}

#[test]
fn compare_finds_the_first_flipped_bit() {
    use cisense_sim_host::hil::compare;
    let (s, site, model) = setup(3);
    let run = || {
        let mut w = Env::new(&s, site.clone(), 5, vec![], Sensing::Team).unwrap();
        run_reference(&mut w, model, None, &opts(30))
            .unwrap()
            .records
    };
    let want = run();
    assert_eq!(compare(&want, &run()), None);
    let mut got = run();
    let h = &mut got[12].messages[1].h_ego[7];
    *h = cisense_runtime::q::Q15::from_bits(h.to_bits() ^ 1);
    let d = compare(&want, &got).unwrap();
    assert_eq!((d.step, d.robot, d.what.as_str()), (12, Some(1), "message"));
    let mut got = run();
    let p = &mut got[9].belief.as_mut().unwrap().positions[0][1];
    *p = f32::from_bits(p.to_bits() ^ 1);
    let d = compare(&want, &got).unwrap();
    assert_eq!(
        (d.step, d.robot, d.what.as_str()),
        (9, None, "belief.positions")
    );
    let mut got = run();
    got.pop();
    assert_eq!(compare(&want, &got).unwrap().what, "missing step");
}
