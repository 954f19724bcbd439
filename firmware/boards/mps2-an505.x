/* QEMU mps2-an505 (Cortex-M33, IoT Kit SSE-200). The core boots in the Secure state with
 * VTOR_S = 0x1000_0000, so everything is linked at the Secure aliases: ZBT SSRAM1
 * (4 MiB, non-secure 0x0000_0000) at 0x1000_0000 as code memory, SSRAM2/3 (non-secure
 * 0x2800_0000) at 0x3800_0000 as data memory; 1 MiB flash / 128 KiB SRAM budget.
 * UART0: CMSDK at 0x5020_0000 (the Secure alias of 0x4020_0000; the APB PPC leaves it
 * Secure after reset). */
MEMORY
{
  FLASH : ORIGIN = 0x10000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x38000000, LENGTH = 128K
}
