#!/usr/bin/env bash
# Bounded fuzz smoke run: every cargo-fuzz target in fuzz/ for FUZZ_SECONDS (default 30) each,
# starting from the checked-in seed corpus (fuzz/corpus/<target>/, copied to a scratch dir so
# the checked-in corpus stays small). Fails on the first crash, leak or timeout; the crashing
# input is left in fuzz/artifacts/<target>/ — turn it into a regression test.
#
#   scripts/fuzz-smoke.sh                    # all targets, 30 s each
#   FUZZ_SECONDS=300 scripts/fuzz-smoke.sh wire_decode
#   FUZZ_SECONDS=3600 FUZZ_LOG_DIR=docs/fuzz-campaign scripts/fuzz-smoke.sh   # the long campaign
#
# Needs nightly (installed with rustup if missing) and cargo-fuzz (installed if missing).
# FUZZ_SANITIZER defaults to `none`: the code under test is safe Rust, where what we hunt is
# panics (incl. overflow: cargo-fuzz builds with debug assertions), and skipping ASan roughly
# halves build time and doubles executions on CI's 2 cores. Use FUZZ_SANITIZER=address to
# hunt memory errors in dependencies.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
SECONDS_PER="${FUZZ_SECONDS:-30}"
SANITIZER="${FUZZ_SANITIZER:-none}"
TARGETS=(frame_decode message_decode message_fuse wire_decode belief_update scenario_parse blob_parse policy_step scenario_world merge_manifest)
if [ "$#" -gt 0 ]; then TARGETS=("$@"); fi
unset CARGO_TARGET_DIR # cargo-fuzz builds into fuzz/target

if ! rustup run nightly rustc --version >/dev/null 2>&1; then
  rustup toolchain install nightly --profile minimal
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi

echo "==> building fuzz targets (nightly, sanitizer: $SANITIZER)"

cargo +nightly fuzz build --sanitizer "$SANITIZER"
BIN="target/$(rustc +nightly -vV | sed -n 's/^host: //p')/release"

# One line per target (the campaign table of docs/fuzzing.md is made of these): seconds,
# executions, exec/s, coverage (cov / ft) and corpus of libFuzzer's last status line, the
# corpus size on disk and the peak RSS.
summarise() {
  local t="$1" log="$2" dir="$3" last execs rate rss
  last="$(grep -E '^#[0-9]+' "$log" | tail -n 1)"
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")"
  rate="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")"
  rss="$(sed -n 's/^stat::peak_rss_mb: *//p' "$log")"
  echo "campaign: target=$t seconds=$SECONDS_PER execs=${execs:-?} exec_per_s=${rate:-?}" \
    "cov=$(echo "$last" | sed -n 's/.* cov: \([0-9]*\).*/\1/p')" \
    "ft=$(echo "$last" | sed -n 's/.* ft: \([0-9]*\).*/\1/p')" \
    "corpus=$(ls "$dir" | wc -l)/$(du -sk "$dir" | cut -f1)kB peak_rss_mb=${rss:-?} crashes=0"
}

fail=0
for t in "${TARGETS[@]}"; do
  work="$(mktemp -d)"
  cp -r "corpus/$t/." "$work/"
  echo "==> fuzz $t for ${SECONDS_PER}s (seeds: $(ls "corpus/$t" | wc -l))"
  mkdir -p "artifacts/$t"
  # Run the binary `fuzz build` made (not `fuzz run`, which may rebuild).
  if "$BIN/$t" "$work" -max_total_time="$SECONDS_PER" -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="artifacts/$t/" >"$work.log" 2>&1; then
    summarise "$t" "$work.log" "$work"
  else
    echo "FUZZ FAILURE in $t:"; tail -n 60 "$work.log"; fail=1
  fi
  if [ -n "${FUZZ_LOG_DIR:-}" ]; then mkdir -p "$FUZZ_LOG_DIR"; cp "$work.log" "$FUZZ_LOG_DIR/$t.log"; fi
  rm -rf "$work" "$work.log"
done
if [ "$fail" -ne 0 ]; then
  echo "fuzz smoke: crash found (inputs in fuzz/artifacts/)"; exit 1
fi
echo "fuzz smoke: ${#TARGETS[@]} targets × ${SECONDS_PER}s, no crash"
