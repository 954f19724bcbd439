/* QEMU mps2-an500 (Cortex-M7): ZBT SSRAM1 at 0x0000_0000 as code memory, SSRAM2/3 at
 * 0x2000_0000 as data memory (the same map as mps2-an386), linked into a 1 MiB flash /
 * 128 KiB SRAM budget. UART0: CMSDK at 0x4000_4000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
