//! The `cisense` program against hostile input (issue 18): scenarios, forged shards, CLI
//! bounds, a stuck robot program. Every case must exit non-zero with a message naming the key
//! or argument, promptly, and leave nothing half-written.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const CISENSE: &str = env!("CARGO_BIN_EXE_cisense");
const ROBOT: &str = env!("CARGO_BIN_EXE_cisense-robot");

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn cisense(args: &[&str]) -> (Output, Duration) {
    let t = Instant::now();
    let out = Command::new(CISENSE)
        .args(args)
        .current_dir(repo())
        .output()
        .expect("run cisense");
    (out, t.elapsed())
}

/// Runs `cisense args`, expects failure within `limit`, returns stderr.
fn refused(args: &[&str], limit: Duration) -> String {
    let (out, took) = cisense(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        !out.status.success(),
        "{args:?} succeeded: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(took < limit, "{args:?} took {took:?}: {err}");
    err
}

fn scenario_file(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn hostile_scenarios_are_refused_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let poses: String = (0..70)
        .map(|i| {
            format!(
                "[[fixed_cameras.poses]]\nx = {}.0\ny = 5.0\nheading = 0.0\n",
                i % 70
            )
        })
        .collect();
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "goals",
            "[humans]\ngoals_per_room = 1000\n".into(),
            "humans.goals_per_room",
        ),
        (
            "goals-huge",
            "[humans]\ngoals_per_room = 4611686018427387904\n".into(),
            "humans.goals_per_room",
        ),
        (
            "km",
            "[map]\nwidth = 1000.0\nheight = 1000.0\ncell = 0.1\n".into(),
            "map.cell",
        ),
        (
            "speed",
            "[robots]\nmax_speed = 1e16\n".into(),
            "robots.max_speed",
        ),
        (
            "accel",
            "[robots]\nmax_accel = 1e16\n".into(),
            "robots.max_accel",
        ),
        (
            "fc",
            "[camera]\nocclusion_samples = 1000\nfov_deg = 360.0\nrange = 1e300\n".into(),
            "camera.range",
        ),
        (
            "fc-work",
            "[camera]\nocclusion_samples = 1000\nfov_deg = 360.0\nrange = 1000.0\n".into(),
            "camera.occlusion_samples",
        ),
        (
            "extra",
            "[map]\nroom_width = [10.0, 12.0, 99.0]\n".into(),
            "room_width",
        ),
        ("short", "[robots]\nspeeds = [0.0, 1.0]\n".into(), "speeds"),
        (
            "rmax",
            "[belief]\nr_max_tracking = 1e300\n".into(),
            "belief.r_max_tracking",
        ),
        ("lidar", "[lidar]\nrange = 1e300\n".into(), "lidar.range"),
        (
            "room",
            "[map]\nroom_width = [8.0, 100.0]\n".into(),
            "map.room_width",
        ),
        ("dt", "[episode]\ndt = 1e300\n".into(), "episode.dt"),
        ("poses", poses, "poses"),
    ];
    for (name, text, key) in cases {
        let f = scenario_file(tmp.path(), &format!("{name}.toml"), &text);
        for args in [
            vec!["run", "--planner", "mcpp", "--steps", "5", "--scenario", &f],
            vec!["world", "--scenario", &f, "--out", "/nonexistent/never.png"],
        ] {
            let err = refused(&args, Duration::from_secs(20));
            assert!(
                err.contains(key),
                "{name}: {args:?}: expected `{key}` in: {err}"
            );
        }
    }
    // A million poses: refused by the file size before the document is parsed.
    let big: String = (0..1_000_000)
        .map(|_| "[[fixed_cameras.poses]]\nx=1.0\ny=1.0\nheading=0.0\n")
        .collect();
    let f = scenario_file(tmp.path(), "million.toml", &big);
    let err = refused(
        &["run", "--planner", "fc", "--scenario", &f],
        Duration::from_secs(5),
    );
    assert!(err.contains("refused before"), "{err}");
}

#[test]
fn the_largest_allowed_speeds_run_bounded() {
    // robots.max_speed / max_accel at their bounds: MCPP's speed loop and braking distance
    // stay bounded (they once spun forever on a decrement that no longer changed an f64).
    let tmp = tempfile::tempdir().unwrap();
    let f = scenario_file(
        tmp.path(),
        "fast.toml",
        "[robots]\nmax_speed = 100.0\nmax_accel = 1000.0\nspeeds = [0.0, 50.0, 100.0]\n",
    );
    for planner in ["mcpp", "pm", "ws"] {
        let (out, took) = cisense(&[
            "run",
            "--planner",
            planner,
            "--steps",
            "30",
            "--scenario",
            &f,
            "--robots",
            "3",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{planner}: {err}");
        assert!(took < Duration::from_secs(60), "{planner} took {took:?}");
    }
}

#[test]
fn cli_bounds_are_refused_naming_the_argument() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = out.display().to_string();
    for (args, name) in [
        (
            vec![
                "eval",
                "--methods",
                "ws",
                "--seed-base",
                "18446744073709551000",
                "--scenarios",
                "1000",
                "--out",
                &o,
            ],
            "--seed-base",
        ),
        (
            vec![
                "eval",
                "--methods",
                "ws",
                "--scenarios",
                "1000000000000000000",
                "--out",
                &o,
            ],
            "--scenarios",
        ),
        (
            vec![
                "eval",
                "--methods",
                "ws",
                "--steps",
                "4294967295",
                "--out",
                &o,
            ],
            "--steps",
        ),
        (
            vec!["eval", "--methods", "ws", "--shard", "1/0", "--out", &o],
            "--shard",
        ),
        (
            vec!["run", "--planner", "ws", "--steps", "4294967295"],
            "--steps",
        ),
        (vec!["hil", "--robots", "0", "--steps", "3"], "--robots"),
        (
            vec!["hil", "--robots", "3", "--steps", "4294967295"],
            "--steps",
        ),
    ] {
        let err = refused(&args, Duration::from_secs(20));
        assert!(err.contains(name), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}

#[test]
fn a_stuck_robot_behind_a_wrapper_times_out_within_the_timeout() {
    // The wrapper starts the robot as its own child (not exec), so killing the wrapper leaves a
    // process that never answers and keeps the wrapper's stdout and stderr open.
    let tmp = tempfile::tempdir().unwrap();
    let pidfile = tmp.path().join("robot.pid");
    let wrapper = tmp.path().join("robot.sh");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\nexec 3<&0\n'{ROBOT}' \"$@\" --fault hang-at=3 <&3 3<&- &\necho $! > '{}'\nwait\n",
            pidfile.display()
        ),
    )
    .unwrap();
    Command::new("chmod")
        .arg("+x")
        .arg(&wrapper)
        .status()
        .unwrap();
    let w = wrapper.display().to_string();
    let (out, took) = cisense(&[
        "hil",
        "--target",
        "process",
        "--robot-bin",
        &w,
        "--robots",
        "2",
        "--steps",
        "20",
        "--timeout-ms",
        "500",
        "--raw",
    ]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    // The host kills the wrapper's tree: the hung robot must not outlive it. (Killed here too
    // whatever happened, so a failure leaves nothing running.)
    let pid = std::fs::read_to_string(&pidfile).unwrap_or_default();
    let orphan = running(pid.trim());
    if !pid.trim().is_empty() {
        let _ = Command::new("kill").arg("-9").arg(pid.trim()).status();
    }
    assert!(!out.status.success(), "a stuck robot gave a report: {err}");
    assert!(
        !pid.trim().is_empty(),
        "the wrapper never started the robot: {err}"
    );
    #[cfg(target_os = "linux")]
    assert!(!orphan, "the wrapped robot {pid} outlived the host: {err}");
    assert!(err.contains("no response within"), "{err}");
    // Site, reset and 3 steps take ~1–3 s; the timeout is 0.5 s; nothing may wait on the pipes.
    assert!(took < Duration::from_secs(15), "took {took:?}: {err}");
}

/// Whether process `pid` is alive and not a zombie (`/proc`; false where there is none).
fn running(pid: &str) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s[s.rfind(')').map_or(0, |i| i + 1)..]
            .trim_start()
            .starts_with('Z'),
        Err(_) => false,
    }
}
