#!/usr/bin/env bash
# Footprint of the robot firmware (firmware) on Cortex-M4F:
#   flash and RAM by section, weight bytes, stack high-water mark (painted stack), and guest
#   instructions per step counted under QEMU by a TCG plugin built here from
#   scripts/qemu-insn-count.c (Debian's qemu-system-arm 7.2 has plugin support; -icount is no
#   instruction count). Needs: qemu-system-arm, gcc, nm or llvm-nm, llvm-size or
#   arm-none-eabi-size (or rustup's llvm-tools). Usage: scripts/firmware-footprint.sh
# Env: MHZ (default 168) for the time estimate; POLICY_MACS overrides the MACs per robot-step
# that the bench prints itself (`arch::macs(5 humans, 5 robots)`, the default case) for the
# ratio to the MAC floor (MACs / 2 cycles, the M4's dual 16-bit SMLAD). CISENSE_BLOB picks the
# linked blob (see firmware/build.rs).
set -euo pipefail
cd "$(dirname "$0")/.."
MHZ="${MHZ:-168}"
FW=firmware
TARGET="$PWD/$FW/target"
ELF="$TARGET/thumbv7em-none-eabihf/release/cisense-firmware"

echo "==> building the firmware (release, thumbv7em-none-eabihf)"
(cd "$FW" && CARGO_TARGET_DIR="$TARGET" cargo build --release --locked -q)

find_tool() { # first of the named tools found on PATH or in rustup's llvm-tools
  local sysroot bin
  sysroot="$(rustc --print sysroot 2>/dev/null || true)"
  for t in "$@"; do
    if command -v "$t" >/dev/null 2>&1; then echo "$t"; return; fi
    bin="$(ls "$sysroot"/lib/rustlib/*/bin/"$t" 2>/dev/null | head -n1 || true)"
    if [ -n "$bin" ]; then echo "$bin"; return; fi
  done
  return 1
}
SIZE="$(find_tool llvm-size arm-none-eabi-size)" || { echo "no llvm-size/arm-none-eabi-size (apt-get install llvm or binutils-arm-none-eabi, or rustup component add llvm-tools)"; exit 1; }
NM="$(find_tool llvm-nm nm arm-none-eabi-nm)" || { echo "no nm"; exit 1; }

echo
echo "==> sections ($SIZE -A)"
"$SIZE" -A "$ELF" | awk 'NR>2 && $1 !~ /^\.(debug|comment|ARM)/ && $1 != "Total" && NF==3'
read -r FLASH RAM < <("$SIZE" -A "$ELF" | awk '
  $1==".vector_table"||$1==".text"||$1==".rodata" {f+=$2}
  $1==".data" {f+=$2; r+=$2}
  $1==".bss"||$1==".uninit" {r+=$2}
  END {print f, r}')

echo
echo "==> running the bench episode under qemu-system-arm (mps2-an386) with the instruction counter"
PLUGIN="$TARGET/insn-count.so"
gcc -shared -fPIC -O2 -Wall -o "$PLUGIN" scripts/qemu-insn-count.c
addr() { "$NM" "$ELF" | awk -v s="$1" '$3==s {print $1}'; }
WINS=()
for k in belief observe act; do
  b="$(addr "cisense_mark_${k}_begin")"; e="$(addr "cisense_mark_${k}_end")"
  [ -n "$b" ] && [ -n "$e" ] && WINS+=(",win=$k:$b:$e")
done
LOG="$(mktemp)"; ERR="$(mktemp)"
trap 'rm -f "$LOG" "$ERR"' EXIT
timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -display none -monitor none \
  -serial null -semihosting-config enable=on,target=native -kernel "$ELF" -append bench \
  -plugin "$PLUGIN$(printf '%s' "${WINS[@]}")" -d plugin -D "$LOG" 2>"$ERR" || {
  echo "bench run failed:"; cat "$ERR" "$LOG"; exit 1; }
cat "$ERR"
STACK="$(sed -n 's/.*bench: stack_used=\([0-9]*\).*/\1/p' "$ERR")"
STACK_SIZE="$(sed -n 's/.*stack_size=\([0-9]*\).*/\1/p' "$ERR")"
WEIGHTS="$(sed -n 's/.*weight_bytes=\([0-9]*\).*/\1/p' "$ERR" | head -n1)"
BLOB="$(sed -n 's/.*blob=\([^ ]*\) .*/\1/p' "$ERR" | head -n1)"
BENCH_MACS="$(sed -n 's/.*policy_macs=\([0-9]*\).*/\1/p' "$ERR")"
BENCH_CASE="$(sed -n 's/.*policy_robots=\([0-9]*\) policy_humans=\([0-9]*\).*/\1 robots, \2 humans per robot/p' "$ERR")"
POLICY_MACS="${POLICY_MACS:-$BENCH_MACS}"

echo
echo "==> footprint (link budget: 1 MiB flash, 128 KiB RAM — firmware/memory.x)"
printf '%-34s %10s bytes\n' "flash (.vector_table+.text+.rodata+.data)" "$FLASH"
printf '%-34s %10s bytes\n' "static RAM (.data+.bss+.uninit)" "$RAM"
printf '%-34s %10s bytes (of %s available)\n' "stack high-water mark (bench)" "$STACK" "$STACK_SIZE"
printf '%-34s %10s bytes\n' "RAM total (static + stack HWM)" "$((RAM + STACK))"
printf '%-34s %10s bytes (%s)\n' "weight blob (flash)" "$WEIGHTS" "$BLOB"
echo
echo "==> instructions per step (guest instructions between markers; at ${MHZ} MHz, 1 cycle/insn lower bound)"
STEP=0
while read -r _ name rest; do
  mean="$(sed -n 's/.*mean=\([0-9]*\).*/\1/p' <<<"$rest")"
  printf '%-10s %s\n' "$name" "$rest"
  printf '%-10s ≈ %s µs per call at %s MHz\n' "" "$(awk -v n="$mean" -v m="$MHZ" 'BEGIN{printf "%.1f", n/m}')" "$MHZ"
  case "$name" in observe|act) STEP=$((STEP + mean));; esac
done < <(grep '^insn-window' "$LOG")
grep '^insn-total' "$LOG" || true
if [ "$STEP" -gt 0 ]; then
  echo
  echo "==> policy robot-step (${BENCH_CASE:-bench case}): observe + act"
  echo "instructions per robot-step: $STEP"
  echo "estimated time at $MHZ MHz: ≈ $(awk -v n="$STEP" -v m="$MHZ" 'BEGIN{printf "%.0f", n/m}') µs (instructions ≈ cycles is a LOWER bound: loads, taken branches, multi-cycle ops and flash wait states add cycles on real silicon)"
  if [ -n "${POLICY_MACS:-}" ]; then
    echo "MACs per robot-step (arch::macs): $POLICY_MACS; MAC floor = MACs / 2 per cycle (dual 16-bit SMLAD) = $((POLICY_MACS / 2)) cycles ≈ $(awk -v f="$POLICY_MACS" -v m="$MHZ" 'BEGIN{printf "%.0f", f/2/m}') µs"
    echo "ratio to the MAC floor: $(awk -v n="$STEP" -v f="$POLICY_MACS" 'BEGIN{printf "%.2f", n/(f/2)}')x (instructions / floor cycles)"
  else
    echo "MAC floor: set POLICY_MACS to the policy's MACs per robot-step for the ratio"
  fi
else
  echo "policy robot-step: n/a — no policy linked yet (firmware/src/policy_slot.rs), so no observe/act windows"
fi
