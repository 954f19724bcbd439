#!/usr/bin/env bash
# Portable determinism: the determinism test (tests/determinism.rs) cross-compiled for
# aarch64-unknown-linux-gnu with Debian's cross linker and run under Debian's qemu-user; its
# episode digests must equal x86_64's (both are pinned in the test, and the printed lines are
# compared here as well). Installs what it needs on a fresh Debian machine as root.
set -euo pipefail
cd "$(dirname "$0")/.."
T=aarch64-unknown-linux-gnu

if ! command -v aarch64-linux-gnu-gcc >/dev/null 2>&1 || ! command -v qemu-aarch64 >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user
fi
rustup target add "$T"

export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cargo test -p cisense-tests --release --test determinism -- --nocapture --test-threads 1 \
  | tee "$out/x86_64.log"
cargo test -p cisense-tests --release --test determinism --target "$T" -- --nocapture --test-threads 1 \
  | tee "$out/aarch64.log"
grep -o 'digest [a-z-]* [0-9]* [0-9a-f]\{64\}' "$out/x86_64.log" | sort >"$out/x86_64.digests"
grep -o 'digest [a-z-]* [0-9]* [0-9a-f]\{64\}' "$out/aarch64.log" | sort >"$out/aarch64.digests"
test -s "$out/x86_64.digests"
echo "x86_64 vs aarch64 (qemu-aarch64) episode digests:"
paste -d' ' "$out/x86_64.digests" "$out/aarch64.digests"
diff "$out/x86_64.digests" "$out/aarch64.digests"
echo "aarch64 digests equal x86_64's ($(wc -l <"$out/x86_64.digests") episodes)"
