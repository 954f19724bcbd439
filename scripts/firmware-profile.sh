#!/usr/bin/env bash
# Where a board's bench instructions go: a flat profile of the firmware's bench run under QEMU
# (scripts/qemu-insn-count.c, `prof=`), each executed instruction attributed to the innermost
# source file of its (inlined) call chain that is runtime code, libm or compiler-builtins
# (llvm-addr2line -i over the ELF's debug info). The bench is 50 belief steps and 250 observe +
# 250 act calls (5 robots, 5 humans detected each of 20 in the belief, behind the wall shield); the policy calls are ≈ 98 %
# of it. Needs llvm-addr2line or GNU addr2line (not part of CI).
# Usage: scripts/firmware-profile.sh [--lines] [board] (default mps2-an386; see firmware-build.sh);
# --lines attributes to file:line instead of file (where inside a kernel the time goes);
# PROF_TOP=N prints the N largest entries (default 25).
set -euo pipefail
cd "$(dirname "$0")/.."
LINES=0
if [ "${1:-}" = --lines ]; then LINES=1; shift; fi
B="${1:-mps2-an386}"
./scripts/firmware-build.sh "$B" >/dev/null
ELF="firmware/target/boards/$B.elf"
SYSROOT="$(rustc --print sysroot)"
A2L="$(command -v llvm-addr2line || command -v addr2line)" || { echo "needs llvm-addr2line or addr2line (apt-get install llvm or binutils)"; exit 1; }
SIZE="$(ls "$SYSROOT"/lib/rustlib/*/bin/llvm-size | head -n1)"
read -r LO LEN < <("$SIZE" -A -x "$ELF" | awk '$1==".text" {print $3, $2}')
HI="$(printf '%x' $((LO + LEN)))"; LO="$(printf '%x' $((LO)))"
PLUGIN="$PWD/firmware/target/insn-count.so"
gcc -shared -fPIC -O2 -Wall -o "$PLUGIN" scripts/qemu-insn-count.c
PROF="$(mktemp)"; trap 'rm -f "$PROF" "$PROF.sym" "$PROF.err"' EXIT
case "$B" in
  mps2-an386) Q="qemu-system-arm -machine mps2-an386 -cpu cortex-m4" ;;
  mps2-an500) Q="qemu-system-arm -machine mps2-an500 -cpu cortex-m7" ;;
  mps2-an505) Q="qemu-system-arm -machine mps2-an505 -cpu cortex-m33" ;;
  mps3-an547) Q="qemu-system-arm -machine mps3-an547 -cpu cortex-m55" ;;
  mps2-an385|mps2-an385-v6m) Q="qemu-system-arm -machine mps2-an385 -cpu cortex-m3" ;;
  riscv-virt) Q="qemu-system-riscv32 -machine virt -cpu rv32 -bios none" ;;
esac
# shellcheck disable=SC2086
$Q -display none -monitor none -serial null -semihosting-config enable=on,target=native \
  -kernel "$ELF" -append bench -plugin "$PLUGIN,prof=$LO:$HI:$PROF" -d plugin -D /dev/null 2>"$PROF.err"
# The bench's robot-steps (belief steps × robots) and the dense layers' MACs per robot-step.
STEPS="$(sed -n 's/.*belief_steps=\([0-9]*\).*policy_robots=\([0-9]*\).*/\1 * \2/p' "$PROF.err")"
STEPS=$((STEPS))
DENSE="$(sed -n 's/.*dense_macs=\([0-9]*\).*/\1/p' "$PROF.err")"
awk '{print "0x"$1}' "$PROF" | "$A2L" -e "$ELF" -f -i -a > "$PROF.sym"
# addr2line -a -f -i: "0xADDR" then (function, file:line) pairs, innermost first.
awk -v prof="$PROF" -v lines="$LINES" '
  BEGIN { while ((getline l < prof) > 0) { split(l, a, " "); cnt["0x" a[1]] = a[2]; total += a[2] } }
  /^0x/ { flush(); addr = $1; sub(/^0x0*/, "0x", addr); n = 0; next }
  { if (fn == "") { fn = $0; next } files[++n] = $0; fns[n] = fn; fn = "" }
  function flush(   i, f, pick, key) {
    if (addr == "") return
    pick = ""
    for (i = 1; i <= n && pick == ""; i++) {
      f = files[i]
      if (lines) { sub(/ \(discriminator [0-9]+\)$/, "", f); if (f ~ /:[0-9]+:[0-9]+$/) sub(/:[0-9]+$/, "", f) }
      else sub(/:[0-9]+(:[0-9]+)?( \(discriminator [0-9]+\))?$/, "", f)
      if (f ~ /runtime\/src\// ) { sub(/.*runtime\/src\//, "runtime/", f); pick = f }
      else if (f ~ /libm/) pick = "libm (" fns[i] ")"
      else if (f ~ /compiler_builtins|compiler-builtins/) pick = "compiler-builtins (" fns[i] ")"
    }
    if (pick == "") { f = files[1]; sub(/:[0-9]+.*$/, "", f); sub(/.*\/src\//, "", f); pick = "other: " f }
    for (key in cnt) {} # no-op
    c = cnt[addr]; if (c == "") { a2 = addr; sub(/^0x/, "0x0", a2); c = cnt[a2] }
    by[pick] += c
    addr = ""
  }
  END {
    flush(); for (k in by) { printf "%12d %5.1f%%  %s\n", by[k], 100 * by[k] / total, k; if (k ~ /^runtime\/policy\/kernels\/(linear|mod)\.rs/) dense += by[k] }
    printf "%12d total\n", total > "/dev/stderr"
    if (steps > 0 && macs > 0) printf "dense layers (kernels/linear.rs + the output conversions of kernels/mod.rs): %d instructions per robot-step, %.3f per MAC (%d MACs)\n", dense / steps, dense / steps / macs, macs > "/dev/stderr"
  }
' steps="$STEPS" macs="$DENSE" "$PROF.sym" | sort -rn | head -n "${PROF_TOP:-25}"
