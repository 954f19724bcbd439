//! `cisense bench policy`: the quantised policy's cost per robot-step on this host.
//!
//! For every case (0, 5, 20 humans × team sizes 1, 5, 10) a team of integer policies runs the
//! two-phase step — every robot `observe`s its frame with the team belief, then every robot
//! `act`s on the team's messages — over `STEPS` synthetic team steps after `WARMUP` untimed
//! ones. Every human is in the belief and in view, so the case's count is the number of human
//! tokens in either observation mode (belief mode: the belief's humans; paper mode: the
//! visible ones), the one quantity the cost depends on; a team
//! step's time divided by the team size is one sample, and the figure is the median sample.
//! Weights are the deterministic test blob (`synth::random_blob(1)`; trained weights cost
//! the same). MACs are counted analytically ([`arch::macs`]); on a Cortex-M4 the floor is
//! about MACs / 2 cycles (dual 16-bit `SMLAD`), which `m4_floor_cycles` states. RAM is the
//! policy's state and scratch, its weights view and the team belief it observes with.
use crate::math;
use cisense_runtime::policy::{arch, synth, Policy, Weights};
use cisense_runtime::{Detection, Frame, Message, TeamBelief};
use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

/// Human tokens (humans in the belief, all in view) per frame in the grid.
pub const HUMANS: [usize; 3] = [0, 5, 20];
/// Team sizes in the grid.
pub const TEAMS: [usize; 3] = [1, 5, 10];
/// The headline case: 5 robots, 5 visible humans.
pub const DEFAULT_CASE: (usize, usize) = (5, 5);
const WARMUP: usize = 10;
const STEPS: usize = 101;

/// Which dense kernels the bench runs (the bits are the same on every one).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Kernel {
    /// What `cisense eval` and `run` use: the packed copies, AVX-512 VNNI where the CPU has
    /// it, else AVX2.
    Auto,
    /// The packed copies on the AVX2 kernel even where AVX-512 is present.
    Avx2Packed,
    /// No packed copies: the row kernels the blob's own layout feeds (AVX2 `vpmaddwd` on an
    /// x86-64 host, else portable) — what `Policy::new` on bare `Weights` runs.
    Rows,
}

/// One case of the grid.
#[derive(Clone, Debug, Serialize)]
pub struct PolicyCase {
    /// Human tokens per frame.
    pub humans: usize,
    /// Robots in the team.
    pub robots: usize,
    /// Multiply-accumulates per robot-step.
    pub macs: u64,
    /// Median host nanoseconds per robot-step (observe + act).
    pub ns_per_step: f64,
    /// Cortex-M4 lower bound in cycles (MACs / 2).
    pub m4_floor_cycles: u64,
}

/// What `cisense bench policy` reports.
#[derive(Clone, Debug, Serialize)]
pub struct PolicyBench {
    /// The kernels asked for.
    pub kernel: Kernel,
    /// MACs per robot-step, default case (5 robots, 5 visible humans).
    pub macs: u64,
    /// Median host ns per robot-step, default case.
    pub ns_per_step: f64,
    /// Policy state + scratch + the weights view + the team belief, bytes (RAM on the robot).
    pub ram_bytes: usize,
    /// Blob size, bytes (flash on the robot).
    pub weight_bytes: usize,
    /// The full grid.
    pub cases: Vec<PolicyCase>,
}

/// A frame for robot `r` at step `t` with exactly `n` detections inside the camera cone.
fn frame(base: &Frame, r: usize, t: usize, n: usize) -> Frame {
    let mut f = base.clone();
    f.robot = r as u8;
    f.step = t as u32;
    f.detections.clear();
    for j in 0..n {
        let a = f.heading + (math::sinf(j as f32 * 0.37 + t as f32 * 0.05)) * 0.7;
        let d = 1.0 + ((j * 7 + t) % 9) as f32;
        let det = Detection {
            id: j as u16,
            x: f.x + d * math::cosf(a),
            y: f.y + d * math::sinf(a),
            heading: j as f32 * 0.5,
            speed: 1.0 + (j % 3) as f32 * 0.2,
        };
        let _ = f.detections.push(det);
    }
    f
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

fn time_case(w: &Weights<'_>, humans: usize, robots: usize) -> f64 {
    let ep = synth::episode(17, robots, 0, WARMUP + STEPS);
    let mut pols: Vec<Policy<'_>> = (0..robots).map(|_| Policy::new(w)).collect();
    let steps: Vec<Vec<Frame>> = ep
        .iter()
        .enumerate()
        .map(|(t, st)| {
            st.frames
                .iter()
                .enumerate()
                .map(|(r, f)| frame(f, r, t, humans))
                .collect()
        })
        .collect();
    let priors = synth::priors(humans, &steps);
    let mut samples = Vec::with_capacity(STEPS);
    let mut msgs: Vec<Message> = Vec::with_capacity(robots);
    for (t, (st, b)) in steps.iter().zip(&priors).enumerate() {
        let t0 = Instant::now();
        msgs.clear();
        for (p, f) in pols.iter_mut().zip(st) {
            msgs.push(p.observe(black_box(f), black_box(b)));
        }
        for p in pols.iter_mut() {
            let _ = black_box(p.act(black_box(&msgs)));
        }
        let dt = t0.elapsed().as_nanos() as f64 / robots as f64;
        if t >= WARMUP {
            samples.push(dt);
        }
    }
    median(&mut samples)
}

/// Runs the grid (a second or two in release) on `kernel`.
pub fn bench_policy(kernel: Kernel) -> PolicyBench {
    let (_, blob) = synth::random_blob(1);
    let w = match Weights::from_bytes(&blob) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("bench policy: test blob rejected: {e}");
            return PolicyBench {
                kernel,
                macs: 0,
                ns_per_step: 0.0,
                ram_bytes: 0,
                weight_bytes: 0,
                cases: Vec::new(),
            };
        }
    };
    #[cfg(target_arch = "x86_64")]
    let pack = w.host_pack();
    #[cfg(target_arch = "x86_64")]
    let w = {
        use cisense_runtime::policy::kernels::linear::packed;
        packed::use_avx512(kernel != Kernel::Avx2Packed);
        if kernel == Kernel::Rows {
            w
        } else {
            w.with_host_pack(&pack)
        }
    };
    let mut cases = Vec::new();
    for &robots in &TEAMS {
        for &humans in &HUMANS {
            let macs = arch::macs(humans, robots);
            cases.push(PolicyCase {
                humans,
                robots,
                macs,
                ns_per_step: time_case(&w, humans, robots),
                m4_floor_cycles: macs / 2,
            });
        }
    }
    let (dr, dh) = DEFAULT_CASE;
    let ns_per_step = time_case(&w, dh, dr);
    #[cfg(target_arch = "x86_64")]
    cisense_runtime::policy::kernels::linear::packed::use_avx512(true);
    PolicyBench {
        kernel,
        macs: arch::macs(dh, dr),
        ns_per_step,
        ram_bytes: core::mem::size_of::<Policy<'static>>()
            + core::mem::size_of::<Weights<'static>>()
            + core::mem::size_of::<TeamBelief>(),
        weight_bytes: blob.len(),
        cases,
    }
}

/// Prints the grid as a table.
pub fn print_human(b: &PolicyBench) {
    println!(
        "policy bench (integer path, host, median per robot-step; observe + act; kernels {:?})",
        b.kernel
    );
    println!(
        "default case (5 robots, 5 humans): {} MACs, {:.1} µs/step; RAM {} B, weights {} B",
        b.macs,
        b.ns_per_step / 1000.0,
        b.ram_bytes,
        b.weight_bytes
    );
    println!(
        "{:>7} {:>7} {:>10} {:>12} {:>14}",
        "robots", "humans", "MACs", "µs/step", "M4 floor cyc"
    );
    for c in &b.cases {
        println!(
            "{:>7} {:>7} {:>10} {:>12.1} {:>14}",
            c.robots,
            c.humans,
            c.macs,
            c.ns_per_step / 1000.0,
            c.m4_floor_cycles
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_and_json_shape() {
        let b = bench_policy(Kernel::Auto);
        print_human(&b);
        assert_eq!(b.cases.len(), 9);
        assert_eq!(b.macs, arch::macs(5, 5));
        assert!(b.weight_bytes <= 128 * 1024 && b.ram_bytes <= 24 * 1024);
        let v = serde_json::to_value(&b).unwrap();
        for k in ["macs", "ns_per_step", "ram_bytes", "weight_bytes", "cases"] {
            assert!(v.get(k).is_some(), "missing {k}");
        }
    }
}
