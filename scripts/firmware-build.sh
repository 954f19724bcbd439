#!/usr/bin/env bash
# Builds the robot firmware (firmware/) for one or more emulated boards and leaves each ELF at
# firmware/target/boards/<board>.elf (where `cisense hil --target qemu --board <board>` and the
# footprint script look). The table is sim-host/src/hil/board.rs's `Board`, repeated here.
# Usage: scripts/firmware-build.sh [board…|all]   (default: mps2-an386). CISENSE_BLOB picks the
# linked blob (firmware/build.rs); FIRMWARE_FEATURES adds cargo features (e.g. log-off).
set -euo pipefail
cd "$(dirname "$0")/.."
ALL="mps2-an386 mps2-an500 mps2-an505 mps3-an547 mps2-an385 mps2-an385-v6m riscv-virt"
# board → "target feature target-dir rustflags"
spec() {
  case "$1" in
    mps2-an386)     echo "thumbv7em-none-eabihf mps2-an386 target" ;;
    mps2-an500)     echo "thumbv7em-none-eabihf mps2-an500 target" ;;
    mps2-an505)     echo "thumbv8m.main-none-eabihf mps2-an505 target/m33 -C target-cpu=cortex-m33" ;;
    mps3-an547)     echo "thumbv8m.main-none-eabihf mps3-an547 target/m55 -C target-cpu=cortex-m55" ;;
    mps2-an385)     echo "thumbv7m-none-eabi mps2-an385 target" ;;
    mps2-an385-v6m) echo "thumbv6m-none-eabi mps2-an385 target" ;;
    riscv-virt)     echo "riscv32imac-unknown-none-elf riscv-virt target" ;;
    *) echo "unknown board $1 (boards: $ALL)" >&2; return 1 ;;
  esac
}
boards=("$@")
[ ${#boards[@]} -eq 0 ] && boards=(mps2-an386)
[ "${boards[0]}" = all ] && read -r -a boards <<<"$ALL"
mkdir -p firmware/target/boards
for b in "${boards[@]}"; do
  read -r target feature dir flags < <(spec "$b")
  echo "==> firmware for $b ($target, --features $feature${flags:+, RUSTFLAGS=$flags})"
  (cd firmware && RUSTFLAGS="${flags:-}" CARGO_TARGET_DIR="$dir" \
    cargo build --release --locked -q --target "$target" --features "$feature${FIRMWARE_FEATURES:+,$FIRMWARE_FEATURES}")
  cp "firmware/$dir/$target/release/cisense-firmware" "firmware/target/boards/$b.elf"
done
