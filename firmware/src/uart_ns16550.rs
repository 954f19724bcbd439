//! Polled driver for the ns16550a UART of QEMU's RISC-V `virt` board (UART0 at 0x1000_0000).
//!
//! Byte registers (16550 data sheet): RBR/THR 0x00, IER 0x01, FCR 0x02, LCR 0x03, LSR 0x05
//! (bit 0 data ready, bit 5 THR empty). Under QEMU the divisor is irrelevant; the driver sets
//! 8N1 and interrupts off. It leaves FCR alone: changing the FIFO-enable bit clears the FIFOs
//! (16550 data sheet; QEMU's `serial.c` does the same), which would drop the bytes the host
//! sent while the firmware booted. QEMU's receive path is flow-controlled, so nothing is lost
//! with the one-byte holding register either.
use core::ptr::{read_volatile, write_volatile};

const RBR_THR: usize = 0x00;
const IER: usize = 0x01;
const LCR: usize = 0x03;
const LSR: usize = 0x05;
const LSR_DATA_READY: u8 = 1 << 0;
const LSR_THR_EMPTY: u8 = 1 << 5;

/// One ns16550a UART.
pub struct Uart {
    base: usize,
}

impl Uart {
    /// Sets 8N1, interrupts off.
    ///
    /// # Safety
    /// `base` must be an ns16550a UART owned by the caller alone.
    pub unsafe fn new(base: usize) -> Self {
        let u = Uart { base };
        u.write_reg(IER, 0x00);
        u.write_reg(LCR, 0x03);
        u
    }

    fn read_reg(&self, off: usize) -> u8 {
        // SAFETY: a device register of the UART this value owns.
        unsafe { read_volatile((self.base + off) as *const u8) }
    }

    fn write_reg(&self, off: usize, v: u8) {
        // SAFETY: as above.
        unsafe { write_volatile((self.base + off) as *mut u8, v) }
    }

    /// Blocks until a byte arrives.
    pub fn read_byte(&mut self) -> u8 {
        while self.read_reg(LSR) & LSR_DATA_READY == 0 {}
        self.read_reg(RBR_THR)
    }

    /// Blocks until the byte is queued.
    pub fn write_byte(&mut self, b: u8) {
        while self.read_reg(LSR) & LSR_THR_EMPTY == 0 {}
        self.write_reg(RBR_THR, b);
    }

    /// Writes all bytes.
    pub fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_byte(b);
        }
    }
}
