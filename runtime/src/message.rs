//! The message a robot broadcasts to its team each step: its ego GRU state and its detections.
//!
//! Inter-robot attention needs every robot's `h_ego`, so a step has two phases: `observe`
//! produces this message, the radio carries it, and `act` attends over the team's messages.
//! `h_ego` is the int16 hidden state exactly as the quantised policy holds it (Q0.15: value =
//! raw / 32768), so a robot attends over bit-identical states whatever sent them.
//!
//! The message also carries the sender's detections of the step, so that every robot can fuse
//! the team's detections into its own [`crate::TeamBelief`] ([`crate::TeamBelief::fuse`], in
//! robot-id order) and all robots hold the same belief bit for bit. Detections travel
//! quantised ([`WireDetection`]): millimetres, mm/s and a 16-bit heading circle. A detection
//! that went through the wire is on that grid, and the grid is a fixed point of the round trip
//! ([`on_wire_grid`] is idempotent), so a simulator that emits its detections already on the
//! grid gives the host's belief and the robots' belief the same bits.
//!
//! # Sizes (postcard)
//!
//! `robot` 1 byte, `step` a varint (≤ 5), `h_ego` 64 zigzag varints (≤ 3 each), the
//! detection count 1 byte, and per detection: id varint (1 for ids < 128, ≤ 3), x and y zigzag
//! varints of millimetres (3 bytes each inside ±1 048 m, ≤ 5), heading varint (≤ 3), speed
//! varint of mm/s (2 bytes below 16.4 m/s, ≤ 3). [`MESSAGE_MAX_BYTES`] is the bound from the
//! types; the measured sizes are in `docs/wire.md`.
use crate::config::{HIDDEN, MAX_HUMANS};
use crate::frame::Detection;
use crate::q::Q15;
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Millimetres per metre: the wire's position grid is 1 mm, its speed grid 1 mm/s.
pub const WIRE_MM_PER_M: f64 = 1000.0;

/// Steps of the wire's heading circle: heading = `heading` × 2π / 65 536 rad (≈ 0.0055°).
pub const WIRE_HEADING_STEPS: f64 = 65_536.0;

/// One detection as it travels in a [`Message`]: quantised, integers only.
///
/// Why these types: ids are scenario indices (`u16`, like [`Detection::id`]); millimetres in
/// `i32` cover ±2 147 km, far beyond any building and beyond the belief's
/// [`crate::belief::MAX_COORD`], so every in-building position is exact to the millimetre; a
/// heading on a `u16` circle needs no range check; a speed in mm/s in `u16` covers 65 m/s. The
/// detection noise (σ ≈ 0.1 m, 0.1 rad) is two orders of magnitude above the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WireDetection {
    /// Re-identification id.
    pub id: u16,
    /// Position x, millimetres.
    pub x_mm: i32,
    /// Position y, millimetres.
    pub y_mm: i32,
    /// Heading, 2π / 65 536 rad per step, in `[0, 2π)`.
    pub heading: u16,
    /// Speed, mm/s.
    pub speed_mm_s: u16,
}

/// Nearest grid step (ties away from zero), saturating at the integer type's range; NaN reads
/// as 0 (as the policy reads a NaN feature), so the conversion is total.
fn to_grid(v: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else {
        libm::round(v)
    }
}

impl From<&Detection> for WireDetection {
    /// Quantises: positions and speed to the nearest mm (mm/s; a negative speed reads 0,
    /// beyond 65.535 m/s saturates), the heading wrapped into `[0, 2π)` to the nearest step.
    fn from(d: &Detection) -> Self {
        // Cores with a double-precision FPU (and hosts) multiply in f64; elsewhere f64 is
        // software and the integer formulation is much cheaper. Same value (tests).
        #[cfg(cisense_soft_f64)]
        let grid_mm = m_to_mm;
        #[cfg(not(cisense_soft_f64))]
        let grid_mm = |v: f32| to_grid(f64::from(v) * WIRE_MM_PER_M) as i64;
        let mm = |v: f32| grid_mm(v).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
        let turns = f64::from(d.heading) / core::f64::consts::TAU;
        let frac = turns - libm::floor(turns);
        let h = to_grid(frac * WIRE_HEADING_STEPS) as u32;
        WireDetection {
            id: d.id,
            x_mm: mm(d.x),
            y_mm: mm(d.y),
            // 65 536 (a heading just below 2π rounded up) is the circle's 0.
            heading: (h % 65_536) as u16,
            speed_mm_s: grid_mm(d.speed).clamp(0, i64::from(u16::MAX)) as u16,
        }
    }
}

/// `round(v · 1000)` (ties away from zero; NaN → 0; from ±2⁶⁰ on it may read ±2⁶²) — what
/// `to_grid(f64::from(v) · 1000)` computes, in integers: an `f32` is `M · 2^e` with a 24-bit
/// `M`, so `v · 1000 = 1000 M · 2^e` is an exact 34-bit integer shifted by `e` (which is why
/// the `f64` product is exact too), and the rounding is one add and one shift. No `f64`
/// operation (software on single-precision FPUs); the same value (test: every exponent, and
/// random bit patterns).
pub fn m_to_mm(v: f32) -> i64 {
    if v.is_nan() {
        return 0;
    }
    let bits = v.to_bits();
    let neg = bits >> 31 == 1;
    let exp = ((bits >> 23) & 0xff) as i32;
    let frac = u64::from(bits & 0x7f_ffff);
    // v = m · 2^e exactly (subnormals: exponent field 0, no implicit bit).
    let (m, e) = if exp == 0 {
        (frac, -149)
    } else {
        (frac | 0x80_0000, exp - 150)
    };
    let p = m * 1000; // < 2^34
    let mag: u64 = if e >= 0 {
        if e >= 28 || exp == 0xff {
            1 << 62 // |v · 1000| ≥ 2^60 or infinite: saturated far beyond every caller's range
        } else {
            p << e
        }
    } else {
        let k = (-e) as u32;
        if k >= 40 {
            0 // |v · 1000| < 2^34 · 2^−40 < ½
        } else {
            (p + (1 << (k - 1))) >> k
        }
    };
    if neg {
        -(mag as i64)
    } else {
        mag as i64
    }
}

impl From<&WireDetection> for Detection {
    /// Back to metres and radians: each value is the `f32` nearest the grid point (computed in
    /// `f64`), so `WireDetection → Detection → WireDetection` gives the same integers wherever
    /// `f32` resolves a millimetre, and [`on_wire_grid`] is idempotent everywhere.
    ///
    /// The same bits without `f64` arithmetic on cores where it is software
    /// (`cfg(cisense_soft_f64)`; a robot fuses every teammate's detections each step): see
    /// [`mm_to_m`] and [`heading_to_rad`], each checked against the `f64` formula exhaustively.
    fn from(w: &WireDetection) -> Self {
        #[cfg(cisense_soft_f64)]
        let heading = heading_to_rad(w.heading);
        #[cfg(not(cisense_soft_f64))]
        let heading = (f64::from(w.heading) * core::f64::consts::TAU / WIRE_HEADING_STEPS) as f32;
        Detection {
            id: w.id,
            x: mm_to_m(w.x_mm),
            y: mm_to_m(w.y_mm),
            heading,
            speed: mm_to_m(i32::from(w.speed_mm_s)),
        }
    }
}

/// `(v / 1000 in f64) as f32`. For |v| ≤ 2²⁴ one `f32` division gives the same bits: `v` is
/// exact in `f32`, and the `f64` quotient is never a tie of the `f32` grid unless the true
/// quotient is one — its distance to an `f32` midpoint is a non-zero multiple of
/// 2^(e−24)/1000, far above the `f64` rounding error — so rounding twice equals rounding once.
/// Beyond 2²⁴ mm (16.7 km) the `f64` formula runs.
pub fn mm_to_m(v: i32) -> f32 {
    if v.unsigned_abs() <= 1 << 24 {
        v as f32 / WIRE_MM_PER_M as f32
    } else {
        (f64::from(v) / WIRE_MM_PER_M) as f32
    }
}

/// `(h · 2π / 65 536 in f64) as f32`, in integers: the product of `h` and the 53-bit mantissa
/// of `f64`'s 2π is exact in a `u128`, rounded to 53 bits (the `f64` product) and then to 24
/// (the `as f32`), both to nearest even; the scale 2⁻¹⁶ and the exponent are exact powers of
/// two. No `f64` operation, same bits (exhaustive test over all 65 536 headings).
pub fn heading_to_rad(h: u16) -> f32 {
    const TAU_BITS: u64 = core::f64::consts::TAU.to_bits();
    // 2π = T · 2^(2 − 52): the stored exponent is 1025 (2π ∈ [4, 8)).
    const T: u64 = (TAU_BITS & ((1 << 52) - 1)) | (1 << 52);
    const T_EXP: i32 = ((TAU_BITS >> 52) as i32) - 1023 - 52;
    if h == 0 {
        return 0.0;
    }
    let p = u128::from(h) * u128::from(T);
    let (p53, k1) = round_to_bits(p, 53);
    let (p24, k2) = round_to_bits(p53, 24);
    // p24 ≤ 2^24 is exact in f32; the result is ≥ 2π / 65 536, far from f32's subnormals.
    let exp = k1 + k2 + T_EXP - 16;
    (p24 as u32) as f32 * f32::from_bits(((127 + exp) as u32) << 23)
}

/// `x` rounded to `bits` significant bits, nearest even: `(q, k)` with the value `q · 2^k`.
fn round_to_bits(x: u128, bits: u32) -> (u128, i32) {
    let len = 128 - x.leading_zeros();
    if len <= bits {
        return (x, 0);
    }
    let k = len - bits;
    let q = x >> k;
    let r = x & ((1u128 << k) - 1);
    let half = 1u128 << (k - 1);
    let up = r > half || (r == half && q & 1 == 1);
    (q + u128::from(up), k as i32)
}

/// The detection as the team receives it: `d` through the wire and back. The simulator emits
/// every detection through this, so the belief the host scores and the belief the robots fuse
/// from messages are built from the same bits. Idempotent.
pub fn on_wire_grid(d: &Detection) -> Detection {
    Detection::from(&WireDetection::from(d))
}

/// The wire form of a frame's detections; beyond [`MAX_HUMANS`] (a frame type of larger
/// capacity) the rest is not broadcast.
pub fn wire_detections(dets: &[Detection]) -> Vec<WireDetection, MAX_HUMANS> {
    let mut out = Vec::new();
    for d in dets {
        if out.push(WireDetection::from(d)).is_err() {
            break;
        }
    }
    out
}

/// One robot's broadcast for one step.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    /// Sender's index in the team, `0..MAX_ROBOTS`.
    pub robot: u8,
    /// Step the state belongs to.
    pub step: u32,
    /// Ego GRU hidden state, Q0.15 (on the wire: its `i16` bits).
    #[serde(with = "crate::serde_array")]
    pub h_ego: [Q15; HIDDEN],
    /// The sender's detections of this step, in its frame's order. A message claiming more
    /// than [`MAX_HUMANS`] does not decode (postcard's `SerdeDeCustom`, on the wire
    /// `DecodeError::Refused`).
    pub detections: Vec<WireDetection, MAX_HUMANS>,
}

impl Default for Message {
    fn default() -> Self {
        Message {
            robot: 0,
            step: 0,
            h_ego: [Q15::ZERO; HIDDEN],
            detections: Vec::new(),
        }
    }
}

impl Message {
    /// Bytes of the message's postcard encoding (what the radio carries, before framing).
    pub fn encoded_len(&self) -> usize {
        let mut buf = [0u8; MESSAGE_MAX_BYTES];
        postcard::to_slice(self, &mut buf).map_or(MESSAGE_MAX_BYTES, |b| b.len())
    }
}

/// Largest postcard varint of an unsigned integer of `bits` bits (7 bits a byte).
pub const fn varint_max(bits: usize) -> usize {
    bits.div_ceil(7)
}

/// Bits needed to write `n`.
pub const fn bits_of(n: usize) -> usize {
    (usize::BITS - n.leading_zeros()) as usize
}

/// Largest postcard encoding of a [`WireDetection`], from its field types.
pub const WIRE_DETECTION_MAX_BYTES: usize =
    varint_max(16) + 2 * varint_max(32) + varint_max(16) + varint_max(16);

/// Largest postcard encoding of a [`Message`], from its field types: robot, step, `h_ego`,
/// the detection count, the detections at capacity.
pub const MESSAGE_MAX_BYTES: usize = 1
    + varint_max(32)
    + HIDDEN * varint_max(16)
    + varint_max(bits_of(MAX_HUMANS))
    + MAX_HUMANS * WIRE_DETECTION_MAX_BYTES;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn heading_to_rad_is_the_f64_formula_for_every_heading() {
        for h in 0..=u16::MAX {
            let f64_formula = (f64::from(h) * core::f64::consts::TAU / WIRE_HEADING_STEPS) as f32;
            assert_eq!(
                heading_to_rad(h).to_bits(),
                f64_formula.to_bits(),
                "heading {h}"
            );
        }
    }

    #[test]
    fn m_to_mm_is_the_f64_formula() {
        let f64_formula = |v: f32| to_grid(f64::from(v) * WIRE_MM_PER_M);
        let check = |v: f32| {
            let want = f64_formula(v);
            let got = m_to_mm(v);
            if want.abs() < 2f64.powi(60) {
                assert_eq!(got as f64, want, "{v:e} m ({:#010x})", v.to_bits());
            } else {
                assert_eq!(got.signum() as f64, want.signum(), "{v:e}");
                assert!(got.unsigned_abs() >= 1 << 60, "{v:e}");
            }
        };
        // Every exponent with edge and random mantissas, both signs; the ½ mm ties.
        let mut r = 0x9E37_79B9_7F4A_7C15u64;
        for exp in 0u32..=255 {
            for frac in [0u32, 1, 0x40_0000, 0x7f_ffff, 0x55_5555] {
                for sign in [0u32, 1] {
                    check(f32::from_bits(sign << 31 | exp << 23 | frac));
                }
            }
        }
        for _ in 0..2_000_000 {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            check(f32::from_bits(r as u32));
            check((r as u32 % 4_000_000) as f32 / 1000.0 - 2000.0);
        }
        for v in [
            0.0005f32,
            -0.0005,
            0.0015,
            2.5e-4,
            1e-3,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ] {
            check(v);
        }
    }

    #[test]
    fn mm_to_m_is_the_f64_formula() {
        let f64_formula = |v: i32| (f64::from(v) / WIRE_MM_PER_M) as f32;
        // Every value of the f32 branch (±2^24), and a stride through the f64 branch.
        for v in -(1i32 << 24)..=(1 << 24) {
            assert_eq!(mm_to_m(v).to_bits(), f64_formula(v).to_bits(), "{v} mm");
        }
        for v in (i32::MIN..=i32::MAX)
            .step_by(65_537)
            .chain([i32::MIN, i32::MAX])
        {
            assert_eq!(mm_to_m(v).to_bits(), f64_formula(v).to_bits(), "{v} mm");
        }
    }

    fn full() -> Message {
        let mut m = Message {
            robot: 3,
            step: 77,
            ..Message::default()
        };
        for (i, h) in m.h_ego.iter_mut().enumerate() {
            *h = Q15::from_bits((i as i16 - 32) * 1000);
        }
        for i in 0..MAX_HUMANS as u16 {
            m.detections
                .push(WireDetection {
                    id: i,
                    x_mm: 12_345 + i32::from(i),
                    y_mm: -2_000,
                    heading: 40_000,
                    speed_mm_s: 1_300,
                })
                .unwrap();
        }
        m
    }

    #[test]
    fn postcard_round_trip() {
        let m = full();
        let mut buf = [0u8; MESSAGE_MAX_BYTES];
        let bytes = postcard::to_slice(&m, &mut buf).unwrap();
        let back: Message = postcard::from_bytes(bytes).unwrap();
        assert_eq!(back, m);
        // Truncated input is an error, not a panic.
        for n in 0..bytes.len() {
            assert!(postcard::from_bytes::<Message>(&bytes[..n]).is_err());
        }
    }

    /// The bound from the types holds for the worst values of every field.
    #[test]
    fn largest_message_fits_the_bound() {
        let mut m = full();
        m.step = u32::MAX;
        m.h_ego = [Q15::MIN; HIDDEN];
        for d in m.detections.iter_mut() {
            *d = WireDetection {
                id: u16::MAX,
                x_mm: i32::MIN,
                y_mm: i32::MIN,
                heading: u16::MAX,
                speed_mm_s: u16::MAX,
            };
        }
        let mut buf = [0u8; MESSAGE_MAX_BYTES];
        let n = postcard::to_slice(&m, &mut buf).unwrap().len();
        assert_eq!(n, MESSAGE_MAX_BYTES);
    }

    /// `h_ego` as `Q15` is on the wire exactly the `i16` bits it replaced: the same bytes as a
    /// message type with plain `i16`s, and those bytes decode to the same message.
    #[test]
    fn q15_state_is_its_i16_bits_on_the_wire() {
        #[derive(Serialize, Deserialize)]
        struct Plain {
            robot: u8,
            step: u32,
            #[serde(with = "crate::serde_array")]
            h_ego: [i16; HIDDEN],
            detections: Vec<WireDetection, MAX_HUMANS>,
        }
        let m = full();
        let plain = Plain {
            robot: m.robot,
            step: m.step,
            h_ego: *crate::q::bits(&m.h_ego),
            detections: m.detections.clone(),
        };
        let (mut a, mut b) = ([0u8; MESSAGE_MAX_BYTES], [0u8; MESSAGE_MAX_BYTES]);
        let a = postcard::to_slice(&m, &mut a).unwrap();
        let b = postcard::to_slice(&plain, &mut b).unwrap();
        assert_eq!(a, b);
        assert_eq!(postcard::from_bytes::<Message>(b).unwrap(), m);
    }

    /// A message claiming one detection more than capacity does not decode: the bytes of a
    /// message type of capacity `MAX_HUMANS + 1`, full, are refused by [`Message`].
    #[test]
    fn more_detections_than_capacity_do_not_decode() {
        #[derive(Serialize)]
        struct Bigger {
            robot: u8,
            step: u32,
            #[serde(with = "crate::serde_array")]
            h_ego: [i16; HIDDEN],
            detections: Vec<WireDetection, { MAX_HUMANS + 1 }>,
        }
        let m = full();
        let mut big = Bigger {
            robot: m.robot,
            step: m.step,
            h_ego: *crate::q::bits(&m.h_ego),
            detections: m.detections.iter().copied().collect(),
        };
        let mut buf = [0u8; 2 * MESSAGE_MAX_BYTES];
        let fits = postcard::to_slice(&big, &mut buf).unwrap().to_vec();
        assert_eq!(postcard::from_bytes::<Message>(&fits).unwrap(), m);
        big.detections.push(m.detections[0]).unwrap();
        let over = postcard::to_slice(&big, &mut buf).unwrap();
        assert_eq!(
            postcard::from_bytes::<Message>(over),
            Err(postcard::Error::SerdeDeCustom)
        );
    }

    #[test]
    fn hand_worked_quantisation() {
        let d = Detection {
            id: 7,
            x: 12.3456,
            y: -0.0004,
            heading: -core::f32::consts::FRAC_PI_2,
            speed: 1.2344,
        };
        let w = WireDetection::from(&d);
        assert_eq!(
            w,
            WireDetection {
                id: 7,
                x_mm: 12_346,
                y_mm: 0,
                heading: 49_152, // −π/2 ≡ 3π/2 = ¾ of the circle
                speed_mm_s: 1_234,
            }
        );
        let back = Detection::from(&w);
        assert_eq!(back.x, 12.346);
        assert_eq!(back.speed, 1.234);
        // NaN reads as 0, negative speed as 0, a huge one saturates.
        let w = WireDetection::from(&Detection {
            x: f32::NAN,
            speed: -1.0,
            y: 1.0e12,
            ..d
        });
        assert_eq!((w.x_mm, w.speed_mm_s, w.y_mm), (0, 0, i32::MAX));
    }

    proptest! {
        /// The round trip is idempotent: a detection on the grid stays where it is, whatever
        /// its values (finite or not, in range or not).
        #[test]
        fn on_wire_grid_is_idempotent(
            id in any::<u16>(),
            x in any::<f32>(), y in -3.0e6f32..3.0e6, h in -64.0f32..64.0, s in any::<f32>(),
        ) {
            let d = Detection { id, x, y, heading: h, speed: s };
            let g = on_wire_grid(&d);
            let g2 = on_wire_grid(&g);
            prop_assert_eq!(g.x.to_bits(), g2.x.to_bits());
            prop_assert_eq!(g.y.to_bits(), g2.y.to_bits());
            prop_assert_eq!(g.heading.to_bits(), g2.heading.to_bits());
            prop_assert_eq!(g.speed.to_bits(), g2.speed.to_bits());
            prop_assert_eq!(g.id, id);
        }

        /// Inside a building the grid is exact: the integers survive the trip to `f32` and
        /// back, and the position moves by at most half a millimetre.
        #[test]
        fn wire_detection_round_trip_is_exact_in_range(
            x_mm in -1_000_000i32..1_000_000, y_mm in -1_000_000i32..1_000_000,
            heading in any::<u16>(), speed_mm_s in any::<u16>(), id in any::<u16>(),
        ) {
            let w = WireDetection { id, x_mm, y_mm, heading, speed_mm_s };
            let d = Detection::from(&w);
            prop_assert_eq!(WireDetection::from(&d), w);
            prop_assert!((0.0..core::f32::consts::TAU).contains(&d.heading));
        }
    }
}
