//! Take-once statics without atomic read-modify-write: ARMv6-M (Cortex-M0+) and RV32 without
//! the A extension have no `AtomicBool::swap`, so the "already taken" flag lives in a
//! [`critical_section::Mutex`] (cortex-m's single-core and riscv's single-hart
//! implementations: interrupts masked for the few instructions of the test-and-set).

/// `singleton!(TYPE = EXPR)`: `Some(&'static mut TYPE)` holding `EXPR` the first time this
/// expression runs, `None` every later time. `EXPR` is evaluated only on the first run.
macro_rules! singleton {
    ($ty:ty = $init:expr) => {{
        static mut SLOT: core::mem::MaybeUninit<$ty> = core::mem::MaybeUninit::uninit();
        static TAKEN: critical_section::Mutex<core::cell::Cell<bool>> =
            critical_section::Mutex::new(core::cell::Cell::new(false));
        if critical_section::with(|cs| TAKEN.borrow(cs).replace(true)) {
            None
        } else {
            // SAFETY: TAKEN makes this the only access to SLOT, ever; it is written before it
            // is referenced.
            unsafe {
                let p = core::ptr::addr_of_mut!(SLOT).cast::<$ty>();
                p.write($init);
                Some(&mut *p)
            }
        }
    }};
}
pub(crate) use singleton;
