//! The few things that differ between the cores: the reset entry (cortex-m-rt or riscv-rt,
//! `main.rs`), semihosting (the same API from `cortex-m-semihosting` and `riscv-semihosting`),
//! the stack pointer and the symbols that bound the stack, the idle instruction, and the UART
//! driver of the board (CMSDK on the MPS2/MPS3 boards, ns16550a on RISC-V `virt`).

#[cfg(target_arch = "arm")]
pub use cortex_m_semihosting as semi;
#[cfg(target_arch = "riscv32")]
pub use riscv_semihosting as semi;

#[cfg(target_arch = "arm")]
pub use crate::uart_cmsdk::Uart;
#[cfg(target_arch = "riscv32")]
pub use crate::uart_ns16550::Uart;

/// The board this firmware was built for (`build.rs`): name and UART0 base.
pub mod board {
    include!(concat!(env!("OUT_DIR"), "/board.rs"));
}

/// The current stack pointer.
#[inline(always)]
pub fn stack_pointer() -> usize {
    let sp: usize;
    // SAFETY: reads a register only.
    #[cfg(target_arch = "arm")]
    unsafe {
        core::arch::asm!("mov {}, sp", out(reg) sp, options(nomem, nostack, preserves_flags))
    };
    // SAFETY: as above.
    #[cfg(target_arch = "riscv32")]
    unsafe {
        core::arch::asm!("mv {}, sp", out(reg) sp, options(nomem, nostack, preserves_flags))
    };
    sp
}

/// Highest address of the stack (exclusive) and lowest address it may grow down to.
pub fn stack_bounds() -> (usize, usize) {
    use core::ptr::addr_of;
    // Linker symbols: only their addresses are taken.
    #[cfg(target_arch = "arm")]
    extern "C" {
        static _stack_start: u32; // cortex-m-rt: initial SP
        static _stack_end: u32; // cortex-m-rt ≥ 0.7.4: end of .bss/.uninit
    }
    #[cfg(target_arch = "arm")]
    return (
        addr_of!(_stack_start) as usize,
        addr_of!(_stack_end) as usize,
    );
    #[cfg(target_arch = "riscv32")]
    extern "C" {
        static __sstack: u32; // riscv-rt: stack top
        static __estack: u32; // riscv-rt: stack bottom (after .bss and the empty heap)
    }
    #[cfg(target_arch = "riscv32")]
    return (addr_of!(__sstack) as usize, addr_of!(__estack) as usize);
}

/// Waits for an interrupt (forever, as none is enabled).
pub fn idle() {
    #[cfg(target_arch = "arm")]
    cortex_m::asm::wfi();
    #[cfg(target_arch = "riscv32")]
    riscv::asm::wfi();
}
