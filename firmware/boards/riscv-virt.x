/* QEMU riscv32 `virt` (RV32IMAC hart, -bios none): DRAM at 0x8000_0000, where the reset
 * vector jumps. No flash on this board: its first MiB stands in for one, the next 128 KiB
 * for the SRAM (the same 1 MiB / 128 KiB budget as the Cortex-M boards).
 * UART0: ns16550a at 0x1000_0000 (uart_ns16550.rs). */
MEMORY
{
  FLASH : ORIGIN = 0x80000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x80100000, LENGTH = 128K
}
REGION_ALIAS("REGION_TEXT", FLASH);
REGION_ALIAS("REGION_RODATA", FLASH);
REGION_ALIAS("REGION_DATA", RAM);
REGION_ALIAS("REGION_BSS", RAM);
REGION_ALIAS("REGION_HEAP", RAM);
REGION_ALIAS("REGION_STACK", RAM);
