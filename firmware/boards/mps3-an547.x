/* QEMU mps3-an547 (Cortex-M55, SSE-300), booting Secure with VTOR_S = 0x1000_0000: code
 * and rodata in the ITCM (512 KiB, non-secure 0x0000_0000) at its Secure alias 0x1000_0000,
 * data in the DTCM (512 KiB, non-secure 0x2000_0000) at its Secure alias 0x3000_0000, linked
 * into a 512 KiB flash / 128 KiB SRAM budget. UART0: CMSDK at 0x5930_3000 (the Secure alias
 * of 0x4930_3000). */
MEMORY
{
  FLASH : ORIGIN = 0x10000000, LENGTH = 512K
  RAM   : ORIGIN = 0x30000000, LENGTH = 128K
}
