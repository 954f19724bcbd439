#!/usr/bin/env bash
# `cisense bench sim` beside its peer (VMAS, `scripts/peer/vmas_bench.py`), interleaved on
# this machine in the same minutes, one thread each: prints both medians and their ratio.
# The machine's speed drifts between sessions (the same binary has given 50 k and 100 k
# steps/s here), so the ratio is the figure that travels; the absolute rates are this run's.
#
#   PEER_PYTHON=/path/to/venv/bin/python ./scripts/peer-bench.sh [rounds]
#
# The peer needs torch and vmas (`python3 -m venv v && v/bin/pip install torch vmas==1.5.2`,
# a few GB with torch's CUDA wheels); nothing in the project's build or tests uses it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PEER_PYTHON:-python3}
ROUNDS=${1:-3}
"$PY" -c 'import torch, vmas' 2>/dev/null || {
    echo "peer-bench: $PY cannot import torch and vmas (set PEER_PYTHON)" >&2
    exit 2
}
cargo build --release -q -p cisense-sim-host
out=$(mktemp -d)
for r in $(seq 1 "$ROUNDS"); do
    echo "round $r/$ROUNDS: cisense" >&2
    target/release/cisense bench sim --json > "$out/ours.$r.json"
    echo "round $r/$ROUNDS: vmas" >&2
    "$PY" scripts/peer/vmas_bench.py --json > "$out/peer.$r.json"
    "$PY" scripts/peer/vmas_bench.py --json --movers-collide > "$out/peer-collide.$r.json"
done
python3 - "$out" "$ROUNDS" <<'PY'
import json, statistics, sys
d, n = sys.argv[1], int(sys.argv[2])
load = lambda k: [json.load(open(f"{d}/{k}.{r}.json")) for r in range(1, n + 1)]
ours, peer, crowd = load("ours"), load("peer"), load("peer-collide")
o = statistics.median(x["steps_per_s"] for x in ours)
oc = statistics.median(x["cpu_steps_per_s"] or x["steps_per_s"] for x in ours)
print(f"cisense bench sim: median {o:,.0f} env-steps/s (CPU-time {oc:,.0f}); rounds "
      + ", ".join(f"{x['steps_per_s']:,.0f}" for x in ours))
for name, runs in (("vmas, movers without collisions", peer), ("vmas, colliding movers", crowd)):
    p = statistics.median(x["steps_per_s"] for x in runs)
    best = [x["best_batch"] for x in runs]
    print(f"{name}: median best {p:,.0f} env-steps/s (best batch {best}); rounds "
          + ", ".join(f"{x['steps_per_s']:,.0f}" for x in runs))
    print(f"  ratio cisense / vmas: {o / p:.1f}x")
PY
