//! The policy slot: the weight blob linked into flash, and the team's policies in RAM.
//!
//! Which blob: chosen at build time by `build.rs` — `$CISENSE_BLOB` if set, else the shipped
//! `weights/policies/marl-n5.cisw` if it exists, else the runtime's golden test blob
//! `runtime/tests/data/policy.cisw`. Its absolute path is [`BLOB_PATH`]; the firmware prints
//! it (and its FNV-1a, [`BLOB_FNV`]) so the host side can use the same bytes.
//!
//! The firmware emulates **a whole team's computers in one process**: one recurrent policy
//! state per robot index `0..MAX_ROBOTS` (10), each robot's Observe/Act run on its own state,
//! in one `static` [`TeamPolicy`] (`cisense_runtime::wire::node::Team`: one quantised
//! `Policy` — weights view + one per-call scratch, ≈ 9.3 KB — and ten 264-byte states; the
//! same bits as ten separate `Policy`s, whose 93 KB would leave too little of the 128 KiB RAM
//! for the stack), reading the one zero-copy [`Weights`] view of the blob in flash. A `Reset` with `robot = TEAM` makes the
//! node serve all of them (`Observe` by `frame.robot`, `Act` by its first message's robot);
//! a `Reset` with `robot = i` makes it robot `i`'s computer alone
//! (`cisense_runtime::wire::node` docs).
use crate::once::singleton;
use cisense_runtime::config::MAX_ROBOTS;
use cisense_runtime::policy::Weights;
use cisense_runtime::wire::node::Team;

include!(concat!(env!("OUT_DIR"), "/golden_policy.rs"));

/// Absolute path of the linked blob on the build machine.
pub const BLOB_PATH: &str = env!("CISENSE_BLOB_PATH");
/// The blob, word-aligned in flash so that layers whose rows start on a word boundary get the
/// SMLAD kernel's LDRD path (`cisense_runtime::policy::kernels::linear::dsp`).
#[repr(C, align(8))]
struct Aligned<T: ?Sized>(T);
static BLOB_ALIGNED: &Aligned<[u8; WEIGHT_BYTES]> =
    &Aligned(*include_bytes!(env!("CISENSE_BLOB_PATH")));
static BLOB: &[u8] = &BLOB_ALIGNED.0;

/// Bytes of weights linked into the firmware.
pub const WEIGHT_BYTES: usize = include_bytes!(env!("CISENSE_BLOB_PATH")).len();

/// The team's policies: robot `i`'s state is element `i`.
pub type TeamPolicy = Team<'static, MAX_ROBOTS>;

/// Validates the blob once and keeps the view in a static. `Err(1)`: rejected, `Err(2)`:
/// called twice.
pub fn weights() -> Result<&'static Weights<'static>, u32> {
    let w = Weights::from_bytes(BLOB).map_err(|_| 1u32)?;
    let w: Option<&'static mut Weights<'static>> = singleton!(Weights<'static> = w);
    w.map(|w| &*w).ok_or(2)
}

/// The team's policies, in their static (a critical-section take-once cell, `once.rs`: no
/// atomic read-modify-write, so this builds for Cortex-M0+ and RV32IMC too).
/// `None` when called a second time.
pub fn team(w: &'static Weights<'static>) -> Option<&'static mut TeamPolicy> {
    singleton!(TeamPolicy = TeamPolicy::new(w))
}
