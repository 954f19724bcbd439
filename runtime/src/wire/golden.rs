//! The golden fixture: a deterministic synthetic belief episode whose digest is pinned
//! ([`GOLDEN_DIGEST`]), for tests, benchmarks, fuzz seeds and the firmware's self-test — every
//! target must reproduce it bit for bit, no simulator needed.
//!
//! The building is the paper's 80 × 40 m with 7 zones (two of them two overlapping rooms);
//! humans random-walk in integer centimetres from a seeded xorshift generator, and each step
//! every robot "detects" a pseudo-random subset of them with a small integer jitter, so the
//! same seed gives the same requests on every target. Values are built from integers with one
//! division each, so they are exact-reproducible.
use super::{BeliefStep, Reset, PROTOCOL_VERSION};
use crate::belief::BeliefConfig;
use crate::config::MAX_HUMANS;
use crate::frame::{Detection, FrameLimits};
use crate::zone::ZoneRect;
use heapless::Vec;

/// Humans in the golden episode.
pub const HUMANS: usize = 20;
/// Robots in the golden episode.
pub const ROBOTS: u8 = 5;

const ROOMS: [(f32, f32, f32, f32, u8); 9] = [
    (0.0, 0.0, 20.0, 15.0, 0),
    (15.0, 10.0, 25.0, 20.0, 0),
    (30.0, 0.0, 50.0, 15.0, 1),
    (60.0, 0.0, 80.0, 15.0, 2),
    (0.0, 25.0, 20.0, 40.0, 3),
    (30.0, 25.0, 50.0, 40.0, 4),
    (45.0, 20.0, 55.0, 30.0, 4),
    (60.0, 25.0, 80.0, 40.0, 5),
    (35.0, 17.0, 42.0, 22.0, 6),
];

/// A seeded xorshift64* generator (integer only, identical on every target).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (0 is remapped).
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15 | 1)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in `0..n` (`n > 0`; 0 gives 0).
    pub fn below(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        ((self.next_u64() >> 32) % u64::from(n)) as u32
    }
}

/// The golden episode's state: true positions in centimetres.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoldenEpisode {
    rng: Rng,
    cm: [[i32; 2]; HUMANS],
    step: u32,
}

impl GoldenEpisode {
    /// A new episode from a seed.
    pub fn new(seed: u64) -> Self {
        let mut rng = Rng::new(seed);
        let mut cm = [[0i32; 2]; HUMANS];
        for p in cm.iter_mut() {
            p[0] = rng.below(8000) as i32;
            p[1] = rng.below(4000) as i32;
        }
        GoldenEpisode { rng, cm, step: 0 }
    }

    /// The limits of the golden world.
    pub fn limits() -> FrameLimits {
        FrameLimits {
            humans: HUMANS as u16,
            robots: ROBOTS,
            ..FrameLimits::DEFAULT
        }
    }

    /// The reset request for ego robot `robot` (initial census = true start positions).
    pub fn reset(&self, robot: u8) -> Reset {
        let mut rects = Vec::new();
        for (x0, y0, x1, y1, zone) in ROOMS {
            let _ = rects.push(ZoneRect {
                x0,
                y0,
                x1,
                y1,
                zone,
            });
        }
        let mut initial: Vec<[f32; 2], MAX_HUMANS> = Vec::new();
        for p in &self.cm {
            let _ = initial.push(to_m(*p));
        }
        Reset {
            version: PROTOCOL_VERSION,
            robot,
            config: BeliefConfig::default(),
            limits: Self::limits(),
            zones: 7,
            rects,
            initial,
        }
    }

    /// Advances the humans one step and returns the team's detections of it.
    pub fn next_step(&mut self) -> BeliefStep {
        self.step = self.step.wrapping_add(1);
        for p in self.cm.iter_mut() {
            p[0] = (p[0] + self.rng.below(281) as i32 - 140).clamp(0, 8000);
            p[1] = (p[1] + self.rng.below(281) as i32 - 140).clamp(0, 4000);
        }
        let mut detections = Vec::new();
        for _robot in 0..ROBOTS {
            for (id, p) in self.cm.iter().enumerate() {
                if self.rng.below(4) != 0 {
                    continue;
                }
                let jx = self.rng.below(41) as i32 - 20;
                let jy = self.rng.below(41) as i32 - 20;
                let [x, y] = to_m([p[0] + jx, p[1] + jy]);
                let _ = detections.push(Detection {
                    id: id as u16,
                    x,
                    y,
                    heading: self.rng.below(628) as f32 / 100.0,
                    speed: self.rng.below(140) as f32 / 100.0,
                });
            }
        }
        BeliefStep {
            step: self.step,
            detections,
        }
    }
}

fn to_m(cm: [i32; 2]) -> [f32; 2] {
    [cm[0] as f32 / 100.0, cm[1] as f32 / 100.0]
}

/// CRC-32 over every response frame of a [`super::node::Node`] (no policy) driven through a
/// golden episode: `Reset` for robot 0, then `steps` belief steps, then `Stats`. Any target that
/// computes the belief bit-identically gives the same digest ([`GOLDEN_DIGEST`] for
/// `GOLDEN_SEED`, `GOLDEN_STEPS`), which is what the firmware's self-test checks on-target.
pub fn episode_digest(seed: u64, steps: u32) -> u32 {
    let mut node = super::node::Node::default();
    let mut ep = GoldenEpisode::new(seed);
    let mut out = [0u8; super::MAX_FRAME];
    let mut digest = super::CRC.digest();
    let mut feed = |r: &super::Response, out: &mut [u8]| {
        if let Ok(bytes) = r.encode(out) {
            digest.update(bytes);
        }
    };
    feed(&node.handle(&super::Request::Reset(ep.reset(0))), &mut out);
    for _ in 0..steps {
        let s = ep.next_step();
        feed(&node.handle(&super::Request::Belief(s)), &mut out);
    }
    feed(&node.handle(&super::Request::Stats), &mut out);
    digest.finalize()
}

/// Seed of the golden episode.
pub const GOLDEN_SEED: u64 = 2024;
/// Steps of the golden episode.
pub const GOLDEN_STEPS: u32 = 50;
/// [`episode_digest`]`(GOLDEN_SEED, GOLDEN_STEPS)`, computed on x86_64 and checked on
/// thumbv7em by the firmware's self-test.
pub const GOLDEN_DIGEST: u32 = 0x750a_b23d;
