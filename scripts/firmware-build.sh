#!/usr/bin/env bash
# Builds the robot firmware (firmware/) for one or more emulated boards and leaves each ELF at
# firmware/target/boards/<board>.elf (where `cisense hil --target qemu --board <board>` and the
# footprint script look). The table is sim-host/src/hil/board.rs's `Board`, repeated here.
# Usage: scripts/firmware-build.sh [board…|all]   (default: mps2-an386). CISENSE_BLOB picks the
# linked blob (firmware/build.rs); FIRMWARE_FEATURES adds cargo features (e.g. log-off);
# FIRMWARE_JOBS (default: the CPU count) how many target directories build at once.
#
# A firmware build is one LTO'd crate with one codegen unit, so it keeps one core busy; boards
# in one target directory wait on cargo's lock there, but boards in different directories can
# build side by side. So the boards are grouped by target directory and the groups run as
# parallel lanes, largest first (each lane's output is printed when it ends).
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
    riscv-virt)     echo "riscv32imac-unknown-none-elf riscv-virt target/rv32" ;;
    *) echo "unknown board $1 (boards: $ALL)" >&2; return 1 ;;
  esac
}
boards=("$@")
[ ${#boards[@]} -eq 0 ] && boards=(mps2-an386)
[ "${boards[0]}" = all ] && read -r -a boards <<<"$ALL"
mkdir -p firmware/target/boards

build() { # one board, in the foreground
  local target feature dir flags
  read -r target feature dir flags < <(spec "$1")
  echo "==> firmware for $1 ($target, --features $feature${flags:+, RUSTFLAGS=$flags}, firmware/$dir)"
  (cd firmware && RUSTFLAGS="${flags:-}" CARGO_TARGET_DIR="$dir" \
    cargo build --release --locked -q --target "$target" --features "$feature${FIRMWARE_FEATURES:+,$FIRMWARE_FEATURES}")
  cp "firmware/$dir/$target/release/cisense-firmware" "firmware/target/boards/$1.elf"
}

# Group the boards by target directory (order of first appearance), then order the groups
# by size, largest first.
declare -A group=()
dirs=()
for b in "${boards[@]}"; do
  read -r _ _ dir _ < <(spec "$b")
  [ -n "${group[$dir]+x}" ] || dirs+=("$dir")
  group[$dir]="${group[$dir]:-} $b"
done
mapfile -t dirs < <(for d in "${dirs[@]}"; do
  read -r -a g <<<"${group[$d]}"; echo "${#g[@]} $d"; done | sort -s -k1,1nr | cut -d' ' -f2-)

if [ ${#dirs[@]} -eq 1 ]; then
  for b in ${group[${dirs[0]}]}; do build "$b"; done
  exit 0
fi
jobs_max="${FIRMWARE_JOBS:-$(nproc)}"
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
declare -A lane=() # pid → index into dirs
finish() { # wait for one lane; print its log; fail if it failed
  local pid rc=0
  wait -n -p pid || rc=$?
  cat "$logs/${lane[$pid]}.log"
  if [ "$rc" -ne 0 ]; then
    echo "firmware build failed (firmware/${dirs[${lane[$pid]}]})" >&2
    unset "lane[$pid]"
    for p in "${!lane[@]}"; do kill "$p" 2>/dev/null || true; done
    wait || true
    exit "$rc"
  fi
  unset "lane[$pid]"
}
for i in "${!dirs[@]}"; do
  [ ${#lane[@]} -lt "$jobs_max" ] || finish
  (for b in ${group[${dirs[$i]}]}; do build "$b"; done) >"$logs/$i.log" 2>&1 &
  lane[$!]=$i
done
while [ ${#lane[@]} -gt 0 ]; do finish; done
