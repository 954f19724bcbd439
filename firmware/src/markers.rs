//! Instruction-count markers. `scripts/qemu-insn-count.c` (a QEMU TCG plugin) counts the guest
//! instructions executed between a `*_begin` and the matching `*_end` call; the footprint
//! script finds their addresses in the ELF's symbol table. Each is a real call (never
//! inlined, an `asm` body so it is not optimised away) and costs a few instructions itself.
//! Each body loads a different immediate so the linker cannot fold them into one address.
macro_rules! marker {
    ($name:ident, $n:literal) => {
        #[no_mangle]
        #[inline(never)]
        pub extern "C" fn $name() {
            // SAFETY: writes a scratch register only.
            #[cfg(target_arch = "arm")]
            unsafe {
                core::arch::asm!("movs {t}, #{n}", t = out(reg) _, n = const $n)
            };
            // SAFETY: as above.
            #[cfg(target_arch = "riscv32")]
            unsafe {
                core::arch::asm!("li {t}, {n}", t = out(reg) _, n = const $n)
            };
        }
    };
}

marker!(cisense_mark_belief_begin, 1);
marker!(cisense_mark_belief_end, 2);
marker!(cisense_mark_observe_begin, 3);
marker!(cisense_mark_observe_end, 4);
marker!(cisense_mark_act_begin, 5);
marker!(cisense_mark_act_end, 6);

use cisense_runtime::wire::Request;

/// Calls the begin marker of the request's kind (step work only).
pub fn begin(req: &Request) {
    match req {
        Request::Belief(_) => cisense_mark_belief_begin(),
        Request::Observe(_) => cisense_mark_observe_begin(),
        Request::Act(_) => cisense_mark_act_begin(),
        _ => {}
    }
}

/// Calls the end marker of the request's kind.
pub fn end(req: &Request) {
    match req {
        Request::Belief(_) => cisense_mark_belief_end(),
        Request::Observe(_) => cisense_mark_observe_end(),
        Request::Act(_) => cisense_mark_act_end(),
        _ => {}
    }
}
