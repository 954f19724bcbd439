#!/usr/bin/env bash
# Footprint of the robot firmware (firmware/) on each emulated board: flash and static RAM (by
# section), stack high-water mark (painted stack, bench mode), and guest instructions per call
# of observe, act (behind the wall shield) and belief, and per policy robot-step (observe +
# act), counted under QEMU by a TCG plugin built here from scripts/qemu-insn-count.c (Debian's
# QEMU 7.2 has plugin support; -icount is no instruction count).
#
# Usage: scripts/firmware-footprint.sh [--json] [board…|all]   (default: all boards)
#   boards: mps2-an386 (M4F) mps2-an500 (M7) mps2-an505 (M33) mps3-an547 (M55)
#           mps2-an385 (M3) mps2-an385-v6m (the M0+ build on the M3) riscv-virt (RV32IMAC)
#   --json: one JSON object {"boards":[…]} on stdout (the human-readable report goes to stderr)
# Needs: qemu-system-arm / qemu-system-riscv32, gcc, llvm-size and llvm-nm (rustup's
# llvm-tools, or the system's). Env: MHZ (default 168) for the time estimate; CISENSE_BLOB
# picks the linked blob (firmware/build.rs).
set -euo pipefail
cd "$(dirname "$0")/.."
MHZ="${MHZ:-168}"
JSON=0
BOARDS=()
for a in "$@"; do
  case "$a" in
    --json) JSON=1 ;;
    all) ;;
    *) BOARDS+=("$a") ;;
  esac
done
[ ${#BOARDS[@]} -eq 0 ] && BOARDS=(mps2-an386 mps2-an500 mps2-an505 mps3-an547 mps2-an385 mps2-an385-v6m riscv-virt)
if [ "$JSON" = 1 ]; then exec 3>&1 1>&2; else exec 3>/dev/null; fi

qemu_of() { # board → emulator and its machine arguments
  case "$1" in
    mps2-an386) echo "qemu-system-arm -machine mps2-an386 -cpu cortex-m4" ;;
    mps2-an500) echo "qemu-system-arm -machine mps2-an500 -cpu cortex-m7" ;;
    mps2-an505) echo "qemu-system-arm -machine mps2-an505 -cpu cortex-m33" ;;
    mps3-an547) echo "qemu-system-arm -machine mps3-an547 -cpu cortex-m55" ;;
    mps2-an385|mps2-an385-v6m) echo "qemu-system-arm -machine mps2-an385 -cpu cortex-m3" ;;
    riscv-virt) echo "qemu-system-riscv32 -machine virt -cpu rv32 -bios none" ;;
  esac
}
core_of() {
  case "$1" in
    mps2-an386) echo "Cortex-M4F" ;; mps2-an500) echo "Cortex-M7" ;; mps2-an505) echo "Cortex-M33" ;;
    mps3-an547) echo "Cortex-M55" ;; mps2-an385) echo "Cortex-M3" ;; mps2-an385-v6m) echo "Cortex-M0+ (v6m on M3)" ;;
    riscv-virt) echo "RV32IMAC" ;;
  esac
}

find_tool() { # first of the named tools found on PATH or in rustup's llvm-tools
  local sysroot bin
  sysroot="$(rustc --print sysroot 2>/dev/null || true)"
  for t in "$@"; do
    bin="$(ls "$sysroot"/lib/rustlib/*/bin/"$t" 2>/dev/null | head -n1 || true)"
    if [ -n "$bin" ]; then echo "$bin"; return; fi
    if command -v "$t" >/dev/null 2>&1; then echo "$t"; return; fi
  done
  return 1
}
SIZE="$(find_tool llvm-size)" || { echo "no llvm-size (rustup component add llvm-tools, or apt-get install llvm)"; exit 1; }
NM="$(find_tool llvm-nm)" || { echo "no llvm-nm"; exit 1; }

./scripts/firmware-build.sh "${BOARDS[@]}"
PLUGIN="$PWD/firmware/target/insn-count.so"
gcc -shared -fPIC -O2 -Wall -o "$PLUGIN" scripts/qemu-insn-count.c
LOG="$(mktemp)"; ERR="$(mktemp)"
trap 'rm -f "$LOG" "$ERR"' EXIT

ROWS=()
JROWS=()
for b in "${BOARDS[@]}"; do
  ELF="firmware/target/boards/$b.elf"
  echo
  echo "==> $b ($(core_of "$b")): sections ($(basename "$SIZE") -A)"
  "$SIZE" -A "$ELF" | awk 'NR>2 && $1 !~ /^\.(debug|comment|ARM|riscv)/ && $1 != "Total" && NF==3 && $2 > 0'
  # flash: everything loaded but the RAM-only sections; .data counts in both (its image is in flash)
  read -r FLASH RAM < <("$SIZE" -A "$ELF" | awk '
    NR<=2 || NF!=3 || $1=="Total" || $1 ~ /^\.(debug|comment|ARM|riscv|stack|heap|text\.dummy)/ {next}
    $1==".data" {f+=$2; r+=$2; next}
    $1==".bss"||$1==".uninit" {r+=$2; next}
    {f+=$2}
    END {print f, r}')
  addr() { "$NM" "$ELF" | awk -v s="$1" '$3==s {print $1}'; }
  WINS=()
  for k in belief observe act; do
    s="$(addr "cisense_mark_${k}_begin")"; e="$(addr "cisense_mark_${k}_end")"
    [ -n "$s" ] && [ -n "$e" ] && WINS+=(",win=$k:$s:$e")
  done
  # shellcheck disable=SC2046
  timeout 600 $(qemu_of "$b") -display none -monitor none -serial null \
    -semihosting-config enable=on,target=native -kernel "$ELF" -append bench \
    -plugin "$PLUGIN$(printf '%s' "${WINS[@]}")" -d plugin -D "$LOG" 2>"$ERR" || {
    echo "bench run on $b failed:"; cat "$ERR" "$LOG"; exit 1; }
  cat "$ERR"
  STACK="$(sed -n 's/.*bench: board=[^ ]* stack_used=\([0-9]*\).*/\1/p' "$ERR")"
  STACK_SIZE="$(sed -n 's/.*bench: .*stack_size=\([0-9]*\).*/\1/p' "$ERR")"
  WEIGHTS="$(sed -n 's/.*weight_bytes=\([0-9]*\).*/\1/p' "$ERR" | head -n1)"
  MACS="$(sed -n 's/.*policy_macs=\([0-9]*\).*/\1/p' "$ERR")"
  mean() { sed -n "s/^insn-window $1 .*mean=\([0-9]*\).*/\1/p" "$LOG"; }
  maxw() { sed -n "s/^insn-window $1 .*max=\([0-9]*\).*/\1/p" "$LOG"; }
  OBS="$(mean observe)"; ACT="$(mean act)"; ACTMAX="$(maxw act)"; BEL="$(mean belief)"
  STEP=$((OBS + ACT))
  grep '^insn-' "$LOG" | sed 's/^/    /'
  ROWS+=("$(printf '| %-15s | %-22s | %7s | %6s | %6s | %6s | %8s | %8s (max %s) | %9s | %5s |' \
    "$b" "$(core_of "$b")" "$FLASH" "$RAM" "$STACK" "$((RAM + STACK))" "$OBS" "$ACT" "$ACTMAX" "$STEP" \
    "$(awk -v n="$STEP" -v m="$MACS" 'BEGIN{printf "%.2f", n/m}')")")
  JROWS+=("$(printf '{"board":"%s","core":"%s","flash_bytes":%s,"static_ram_bytes":%s,"stack_hwm_bytes":%s,"stack_size_bytes":%s,"weight_bytes":%s,"insn_observe_mean":%s,"insn_act_mean":%s,"insn_act_max":%s,"insn_belief_mean":%s,"insn_robot_step":%s,"policy_macs":%s,"insn_per_mac_robot_step":%s,"est_us_robot_step":%s}' \
    "$b" "$(core_of "$b")" "$FLASH" "$RAM" "$STACK" "$STACK_SIZE" "$WEIGHTS" "$OBS" "$ACT" "$ACTMAX" "${BEL:-0}" "$STEP" "$MACS" \
    "$(awk -v n="$STEP" -v m="$MACS" 'BEGIN{printf "%.3f", n/m}')" "$(awk -v n="$STEP" -v m="$MHZ" 'BEGIN{printf "%.0f", n/m}')")")
done

echo
echo "==> footprint per board (bytes; instructions = guest instructions per call, bench case: 5 robots, 5 humans detected"
echo "    each of 20 in the belief (a belief-mode blob reads a token for each of the 20), every act behind the wall"
echo "    shield of a 320 × 160 map; robot-step = observe + act; insn/MAC over the whole step)"
echo "| board           | core                   |   flash | s. RAM |  stack | RAM tot |  observe |  act (shield)          | robot-step | insn/MAC |"
echo "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"
printf '%s\n' "${ROWS[@]}"
echo "(at $MHZ MHz, 1 cycle per instruction as a lower bound: robot-step µs ≈ instructions / $MHZ)"
if [ "$JSON" = 1 ]; then
  (IFS=,; printf '{"mhz":%s,"boards":[%s]}\n' "$MHZ" "${JROWS[*]}") >&3
fi
