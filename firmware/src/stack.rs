//! Stack painting: fill the unused stack with a pattern at boot, later find the lowest word
//! that no longer holds it. The high-water mark is `stack top − that address`: every byte the
//! stack ever reached, including the frames above `main`.
use core::ptr::{read_volatile, write_volatile};

const PAINT: u32 = 0xC0DE_5AFE;
/// Bytes just below the live stack pointer left unpainted while painting (the painter's own
/// frame needs none, but a margin keeps the measurement conservative).
const MARGIN: usize = 64;

fn top() -> usize {
    crate::hw::stack_bounds().0
}

fn bottom() -> usize {
    crate::hw::stack_bounds().1
}

/// Bytes of RAM the stack may grow into (from the end of `.bss`/`.uninit` to the top).
pub fn size() -> u32 {
    (top() - bottom()) as u32
}

/// Paints everything below the current stack pointer (minus a margin).
#[inline(always)]
pub fn paint() {
    let sp = crate::hw::stack_pointer();
    let mut p = bottom();
    while p + 4 <= sp - MARGIN {
        // SAFETY: word-aligned RAM between the end of statics and below the live stack.
        unsafe { write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Stack bytes used so far (high-water mark).
pub fn used() -> u32 {
    let mut p = bottom();
    let t = top();
    // SAFETY: word reads of RAM inside the stack region.
    while p < t && unsafe { read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    (t - p) as u32
}
