#!/usr/bin/env bash
# The project's test command (README "Set-up", and exactly what .ci/run runs).
# Installs what the tests need on a fresh machine, then runs every level of test.
set -euo pipefail
cd "$(dirname "$0")/.."

# Each step prints the seconds since the start (where CI's time goes).
step() { printf '\n==> [%4d s] %s\n' "$SECONDS" "$*"; }

# The robot-computer classes the runtime and the firmware are built for: Cortex-M0+ (no FPU,
# no atomic read-modify-write), M3 (no FPU), M4F/M7, M33/M55, RV32IMAC.
TARGETS=(thumbv6m-none-eabi thumbv7m-none-eabi thumbv7em-none-eabihf thumbv8m.main-none-eabihf riscv32imac-unknown-none-elf)

step "toolchain: rustup targets ${TARGETS[*]} and llvm-tools (explicit: auto-install may be off)"
rustup target add "${TARGETS[@]}"
rustup component add llvm-tools

step "format"
cargo fmt --all -- --check

for t in "${TARGETS[@]}"; do
  # Codegen (inline asm included) for every target is covered by the firmware builds below.
  step "clippy: the runtime's no-panic lints on $t (no std, no alloc)"
  cargo clippy -p cisense-runtime --target "$t" --release -- -D warnings
done

step "clippy: the simulation host's library (warnings are errors; the trainer crate, burn, is left out for its build time)"
cargo clippy -p cisense-sim-host --lib --release -- -D warnings

# ---- firmware under emulation (firmware/, tests/qemu.rs, tests/hil.rs) -------------------------------
step "emulated boards: Debian's qemu-system-arm (MPS2/MPS3) and qemu-system-misc (riscv32 virt)"
if ! command -v qemu-system-arm >/dev/null 2>&1 || ! command -v qemu-system-riscv32 >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends qemu-system-arm qemu-system-misc
fi
qemu-system-arm --version | head -n1
qemu-system-riscv32 --version | head -n1

step "firmware: format (its own package, outside the workspace)"
(cd firmware && cargo fmt -- --check)

step "firmware: builds for every board (tests/qemu.rs and tests/hil.rs run them; this also covers M0+)"
./scripts/firmware-build.sh all
# ---------------------------------------------------------------------------------------------

step "unit and integration tests (workspace; includes tests/qemu.rs: firmware self-test and host ≡ target)"
cargo test --workspace --release

# ---- sweeps on a real scheduler (issue 18) --------------------------------------------------
step "Slurm: one-node slurm-wlm + munge, the sharded main suite (small) as sbatch --array, merge ≡ unsharded"
if [ "$(id -u)" -eq 0 ]; then
  ./scripts/slurm-sweep.sh
else
  echo "skipped: scripts/slurm-sweep.sh installs and starts Slurm, run it as root"
fi
# ---------------------------------------------------------------------------------------------
step "portable determinism: the determinism digests on aarch64 (cross-compiled, qemu-aarch64) equal x86_64's"
./scripts/aarch64-digests.sh

step "trace for outsiders: docs/recompute_errors.py (system python3, stdlib) recomputes a fresh trace's errors"
command -v python3 >/dev/null 2>&1 || { export DEBIAN_FRONTEND=noninteractive; apt-get update -qq; apt-get install -y -qq --no-install-recommends python3; }
cargo build --workspace --release --bin cisense # the tests' feature set (scripts/slurm-sweep.sh)
tr_dir=$(mktemp -d)
for p in random ws; do
  ./target/release/cisense run --planner "$p" --robots 5 --seed 1000000003 --trace "$tr_dir/$p.jsonl" >"$tr_dir/$p.txt"
  python3 docs/recompute_errors.py "$tr_dir/$p.jsonl" --scores "$tr_dir/$p.txt"
done
rm -rf "$tr_dir"

# ---- firmware footprint and fuzz smoke ------------------------------------------------------
step "firmware footprint per board: flash/RAM, stack high-water mark, instructions per step (QEMU plugin)"
./scripts/firmware-footprint.sh all

step "fuzz smoke: every target for FUZZ_SECONDS (default 20 in CI) from the seed corpus"
(cd fuzz && cargo fmt -- --check)
FUZZ_SECONDS="${FUZZ_SECONDS:-20}" ./scripts/fuzz-smoke.sh
# ---------------------------------------------------------------------------------------------

echo
echo "all checks passed in $SECONDS s"
