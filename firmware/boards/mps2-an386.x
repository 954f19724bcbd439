/* QEMU mps2-an386 (Cortex-M4F): ZBT SSRAM1 at 0x0000_0000 serves as code memory, SSRAM2/3 at
 * 0x2000_0000 as data memory (4 MiB each on the board). We link into the budget of the
 * robot-class MCU the footprint is quoted for (STM32F407-like: 1 MiB flash, 128 KiB SRAM),
 * so a firmware that would not fit such a chip fails to link. UART0: CMSDK at 0x4000_4000. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
