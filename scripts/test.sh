#!/usr/bin/env bash
# The project's test command (README "Set-up", and exactly what .ci/run runs).
# Installs what the tests need on a fresh machine, then runs every level of test.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

step "toolchain: rustup target thumbv7em-none-eabihf (explicit: auto-install may be off)"
rustup target add thumbv7em-none-eabihf

step "format"
cargo fmt --all -- --check

step "runtime builds for Cortex-M4F (no std, no alloc)"
cargo build -p cisense-runtime --target thumbv7em-none-eabihf --release

step "clippy: the runtime's no-panic lints"
cargo clippy -p cisense-runtime --target thumbv7em-none-eabihf --release -- -D warnings

step "clippy: the simulation host's library (warnings are errors; the trainer crate, burn, is left out for its build time)"
cargo clippy -p cisense-sim-host --lib --release -- -D warnings

# ---- firmware under emulation (firmware, tests/qemu.rs) -------------------------------
step "emulated target: Debian's qemu-system-arm (mps2-an386) for the firmware tests"
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends qemu-system-arm
fi
qemu-system-arm --version | head -n1

step "firmware: format (its own package, outside the workspace)"
(cd firmware && cargo fmt -- --check)
# ---------------------------------------------------------------------------------------------

step "unit and integration tests (workspace; includes tests/qemu.rs: firmware self-test and host ≡ target)"
cargo test --workspace --release

# ---- firmware footprint and fuzz smoke ------------------------------------------------------
step "firmware footprint: flash/RAM, stack high-water mark, instructions per step (QEMU plugin)"
./scripts/firmware-footprint.sh

step "fuzz smoke: every target for FUZZ_SECONDS (default 20 in CI) from the seed corpus"
(cd fuzz && cargo fmt -- --check)
FUZZ_SECONDS="${FUZZ_SECONDS:-20}" ./scripts/fuzz-smoke.sh
# ---------------------------------------------------------------------------------------------

echo
echo "all checks passed"
