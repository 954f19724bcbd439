//! `cisense hil`: one episode with every robot's policy and the team belief behind a
//! transport (a child process or the firmware under QEMU), compared bit for bit with the
//! in-process run; behind the wall shield unless `--raw` (the map goes over the wire).
use crate::episode::EpisodeOptions;
use crate::hil::board::Board;
use crate::hil::stream::{robot_bin_near_exe, Routing};
use crate::hil::{run_hil, StreamTransport, Transport, TransportConfig};
use crate::planners::marl::MarlModel;
use crate::world::Site;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The shipped policy, else the runtime's committed test blob: the same choice the firmware's
/// `build.rs` makes for the blob it links.
pub const SHIPPED_POLICY: &str = "weights/policies/marl-n5.cisw";
/// The committed test blob.
pub const TEST_POLICY: &str = "runtime/tests/data/policy.cisw";
/// The firmware ELF of `cd firmware && cargo build --release` (the mps2-an386 board).
pub const DEFAULT_FIRMWARE: &str = "firmware/target/thumbv7em-none-eabihf/release/cisense-firmware";

/// Where the robots run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// The `cisense-robot` program, a child process on stdin/stdout.
    Process,
    /// The firmware under QEMU (`--board`, default mps2-an386), on its UART0.
    Qemu,
    /// In this process, no bytes (a self-check of the comparison).
    Inprocess,
}

/// Arguments of `cisense hil`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Where the robots' policies run.
    #[arg(long, value_enum, default_value = "process")]
    target: Target,
    /// Team size N.
    #[arg(long, default_value_t = 5)]
    robots: usize,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Steps T.
    #[arg(long, default_value_t = 500)]
    steps: u32,
    /// Scenario file (default: the paper's setup).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Policy blob of the in-process reference and of `cisense-robot` (default:
    /// weights/policies/marl-n5.cisw if it exists, else runtime/tests/data/policy.cisw — the
    /// firmware's default). For `qemu`, the firmware must have been built with the same blob
    /// (`CISENSE_BLOB`).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// The emulated board for `--target qemu`.
    #[arg(long, value_enum, default_value = "mps2-an386")]
    board: Board,
    /// Firmware ELF for `--target qemu` (default: for mps2-an386 cargo's own output,
    /// `firmware/target/thumbv7em-none-eabihf/release/cisense-firmware`; for the other boards
    /// `firmware/target/boards/<board>.elf`, as `scripts/firmware-build.sh <board>` leaves it).
    #[arg(long)]
    firmware: Option<PathBuf>,
    /// Run the policy without the wall shield (`cisense eval`'s `marl-raw`); by default the
    /// robots get the site's wall map over the wire and act behind it, as `marl`.
    #[arg(long)]
    raw: bool,
    /// The robot program for `--target process` (default: `cisense-robot` next to `cisense`).
    #[arg(long)]
    robot_bin: Option<PathBuf>,
    /// Longest wait for one response, milliseconds (a start-up `Reset` waits at least 30 s).
    #[arg(long, default_value_t = 10_000)]
    timeout_ms: u64,
    /// One process per robot instead of one process serving the whole team.
    #[arg(long)]
    per_robot: bool,
    /// Print one JSON object (`identical`, `first_divergence`, `rtt_us_median`, …).
    #[arg(long)]
    json: bool,
}

fn default_policy() -> PathBuf {
    if Path::new(SHIPPED_POLICY).exists() {
        PathBuf::from(SHIPPED_POLICY)
    } else {
        PathBuf::from(TEST_POLICY)
    }
}

pub fn run(a: Args) -> Result<(), String> {
    let most = cisense_runtime::config::MAX_ROBOTS;
    if a.robots == 0 || a.robots > most {
        return Err(format!(
            "--robots {} is outside 1..={most} (a host-in-the-loop run needs robots)",
            a.robots
        ));
    }
    super::check_steps(Some(a.steps))?;
    let mut scenario = super::load_scenario(a.scenario.as_deref())?;
    scenario.robots.count = a.robots;
    scenario.validate().map_err(|e| e.to_string())?;
    let policy = a.policy.clone().unwrap_or_else(default_policy);
    let model = MarlModel::load(&policy).map_err(|e| e.to_string())?;
    model.check(&scenario).map_err(|e| e.to_string())?;
    let site = Site::generate(&scenario).map_err(|e| e.to_string())?;
    let cfg = TransportConfig::with_timeout(Duration::from_millis(a.timeout_ms));
    let routing = if a.per_robot {
        Routing::PerRobot
    } else {
        Routing::Team
    };
    let transport: Box<dyn Transport> = match a.target {
        Target::Process => {
            let bin = match a.robot_bin.clone().or_else(robot_bin_near_exe) {
                Some(b) => b,
                None => {
                    return Err("cannot find cisense-robot next to this program; build it \
                                (cargo build --release -p cisense-sim-host --bin cisense-robot) \
                                or pass --robot-bin"
                        .into())
                }
            };
            Box::new(StreamTransport::child_process(
                &bin,
                &policy,
                vec![],
                routing,
                cfg,
            ))
        }
        Target::Qemu => {
            let fw = a.firmware.clone().unwrap_or_else(|| match a.board {
                Board::Mps2An386 if !a.board.elf().is_file() => PathBuf::from(DEFAULT_FIRMWARE),
                b => b.elf(),
            });
            if !fw.is_file() {
                return Err(format!(
                    "no firmware at {} (scripts/firmware-build.sh {})",
                    fw.display(),
                    a.board
                ));
            }
            let blob = std::fs::read(&policy).map_err(|e| format!("{}: {e}", policy.display()))?;
            Box::new(StreamTransport::qemu_board(a.board, &fw, routing, cfg).expect_blob(&blob))
        }
        Target::Inprocess => Box::new(crate::hil::InProcess::new(model.weights)),
    };
    let opts = EpisodeOptions {
        steps: Some(a.steps),
        ..Default::default()
    };
    let shield = if a.raw {
        None
    } else {
        let s = crate::planners::shield::for_site(&site.map.grid, &scenario)
            .map_err(|e| format!("wall shield: {e}"))?;
        Some(std::sync::Arc::new(s))
    };
    let report = run_hil(&scenario, site, a.seed, model, transport, shield, &opts)
        .map_err(|e| e.to_string())?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&report).map_err(|e| e.to_string())?
        );
    } else {
        let board = match a.target {
            Target::Qemu => format!(" (board {}, {})", a.board, a.board.core()),
            _ => String::new(),
        };
        println!(
            "hil: target {}{board}, {} robots, seed {}, {} steps, policy {}",
            report.target,
            report.robots,
            report.seed,
            report.steps,
            policy.display()
        );
        println!(
            "identical: {} (messages, actions and belief estimates at every step; episode digests {})",
            if report.identical { "yes" } else { "NO" },
            if report.digest_equal { "equal" } else { "differ" }
        );
        match &report.first_divergence {
            Some(d) => println!("first divergence: {d}"),
            None => println!("first divergence: none"),
        }
        match &report.belief_divergence {
            Some(d) => println!("robots' belief = host's Env::belief(): NO, first at {d}"),
            None => {
                println!("robots' belief = host's Env::belief(): yes, bit for bit at every step")
            }
        }
        println!(
            "rtt_us_median: {} ({} requests); wall {:.2} s ({:.2} ms/step), in-process reference {:.2} s",
            report.rtt_us_median,
            report.requests,
            report.wall_s,
            1e3 * report.wall_s / f64::from(report.steps.max(1)),
            report.reference_wall_s
        );
        let by_op: Vec<String> = report
            .rtt_us_median_by_op
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        if !by_op.is_empty() {
            println!("rtt_us_median by request: {}", by_op.join(", "));
        }
    }
    if let Some(d) = &report.belief_divergence {
        return Err(format!("the robots' belief differs from the host's at {d}"));
    }
    if report.identical {
        Ok(())
    } else {
        Err(match &report.first_divergence {
            Some(d) => format!("transported run differs from the in-process run at {d}"),
            None => "transported run differs from the in-process run".into(),
        })
    }
}
