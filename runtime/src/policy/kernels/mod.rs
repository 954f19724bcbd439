//! Integer kernels: the only arithmetic on the inference path.
//!
//! Conventions (TFLite / gemmlowp / CMSIS-NN style, all symmetric, zero-point 0):
//! * weights int8 with one scale per output row; activations int16 (TFLite's "16x8" mode:
//!   the M4 multiplies 16-bit lanes anyway, so int16 activations cost no extra MACs) except
//!   attention queries and keys, which are 12-bit in i16 ([`QK_MAX`]) so a 16-wide q·k stays
//!   inside i32;
//!   accumulators int32, biases int32 at the accumulator's scale;
//! * one requantisation per output: `round(acc · m / 2^shift)` with a Q15 multiplier
//!   `m ∈ [2^14, 2^15)` (an `i16`, the operand of the Cortex-M4's `SMULWB`-class multiplies)
//!   and a right shift in `1..=62`, exactly the i64 formula (computed in 32-bit halves, one
//!   SMMULR for the usual shifts: [`linear::rescale_i32`]) — pure integer, so bit-exact
//!   everywhere;
//! * sigmoid / tanh / exp from 257-entry int16 tables with linear interpolation, generated on
//!   the host (from `libm` in f64) and stored in the blob.
//!
//! Overflow, said once: an accumulator sums at most `GRU_IN = 128` products of an int8 weight
//! (|w| ≤ 2^7) and an int16 activation (|x| ≤ 2^15), so |Σ| ≤ 2^7 · 2^7 · 2^15 = 2^29 < 2^31.
//! The inner loops therefore use `wrapping_add`, which never wraps for these widths (and is
//! defined behaviour if it did); the int32 bias is added once, saturating. Rescaled products
//! stay below 2^46 in an i64.
//!
//! Kernel layout for the target: each output row is a contiguous run of int8 weights over a
//! contiguous activation run, the shape CMSIS-NN's `arm_nn_vec_mat_mult_t_s8` consumes with
//! `SXTB16` + `SMLAD` (two 16-bit MACs per cycle): the DSP kernels of [`linear`] run it at
//! ≈ 1.5 instructions per MAC on a Cortex-M4 without changing the blob. An x86-64 host can
//! attach a second, column-pair-major copy of each layer (`std` only:
//! `linear::packed`, made by `Weights::host_pack`), which its AVX-512 VNNI or AVX2 kernels
//! read with the rows in the vector lanes; every path gives the same bits.
pub mod attention;
pub mod gru;
pub mod linear;
pub mod softmax;
pub mod table;

pub use attention::{attention, Kv};
pub use gru::gru_cell;
pub use linear::{linear, linear_tokens, QLinear, Requant};
pub use softmax::{softmax_q15, Softmax};
pub use table::{Table, TableKind};

/// Saturates to the attention queries' and keys' 12-bit range (±[`QK_MAX`], stored as i16).
#[inline]
pub fn sat_qk(v: i64) -> i16 {
    v.clamp(-i64::from(QK_MAX), i64::from(QK_MAX)) as i16
}

/// Largest magnitude of an attention query or key entry: 12 bits, so a head's 16-term
/// `q · k` stays below 16 · 2047² < 2^26 in an i32. (At 8 bits the cross-attention's queries
/// and keys alone cost ≈ 0.9 % greedy agreement with the float policy; at 12 bits the
/// activations' share is 0.06 %: `docs/experiments.md`, session 23.)
pub const QK_MAX: i16 = 2047;

/// Saturates to int8.
#[inline]
pub fn sat_i8(v: i64) -> i8 {
    v.clamp(i64::from(i8::MIN), i64::from(i8::MAX)) as i8
}

/// ReLU then saturate to int8 (zero-point 0, so ReLU is a clamp at 0).
#[inline]
pub fn relu_i8(v: i64) -> i8 {
    v.clamp(0, i64::from(i8::MAX)) as i8
}

/// ReLU then saturate to int16.
#[inline]
pub fn relu_i16(v: i64) -> i16 {
    v.clamp(0, i64::from(i16::MAX)) as i16
}

/// Saturates to int16.
#[inline]
pub fn sat_i16(v: i64) -> i16 {
    v.clamp(i64::from(i16::MIN), i64::from(i16::MAX)) as i16
}

/// Saturates to int32.
#[inline]
pub fn sat_i32(v: i64) -> i32 {
    v.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}
