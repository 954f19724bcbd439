#!/usr/bin/env python3
"""Recompute an episode's three errors from its trace (`cisense run --trace trace.jsonl`).

Standard library only. Reads the JSON-lines trace (schema: docs/trace.md), recomputes from the
true human positions, the zone rectangles and the team belief:

  tracking  = mean over humans of |belief position - true position|
  occupancy = sum over zone bins (corridor last) of |belief count - true count|
  flow      = sum |belief flow - true flow|, the true flow rebuilt from each human's zone history

checks every step against the trace's own `errors` and `truth`, checks that no robot's disc
overlaps a wall (the run-length encoded `walls` of the header), and prints the episode's scores
(means over t = 1..T). With `--scores FILE` (the stdout of `cisense run`) it also checks the
printed scores. Exit status 1 on any mismatch.

    python3 docs/recompute_errors.py trace.jsonl [--scores run.txt]
"""
import json
import math
import re
import struct
import sys


def f32(v):
    """The float32 nearest v (the runtime bins and scores positions in f32)."""
    return struct.unpack("f", struct.pack("f", v))[0]


def zone_of(rects, x, y):
    """First rectangle (half-open [x0, x1) x [y0, y1)) holding (x, y), or None: a corridor."""
    for r in rects:
        if r["x0"] <= x < r["x1"] and r["y0"] <= y < r["y1"]:
            return r["zone"]
    return None


def wall_cells(walls):
    """The wall cells of the header's run-length encoded grid, as a set of (ix, iy)."""
    nx, out, i, wall = walls["nx"], set(), 0, False
    for run in walls["runs"]:
        if wall:
            out.update(((k % nx), (k // nx)) for k in range(i, i + run))
        i += run
        wall = not wall
    assert i == nx * walls["ny"], "walls: runs do not cover the grid"
    return out


def wall_distance(walls, cells, x, y, reach):
    """Exact distance from (x, y) to the nearest wall square (outside the grid is wall)."""
    c, nx, ny = walls["cell"], walls["nx"], walls["ny"]
    k = int(reach / c) + 2
    cx, cy = int(math.floor(x / c)), int(math.floor(y / c))
    best = reach
    for iy in range(cy - k, cy + k + 1):
        for ix in range(cx - k, cx + k + 1):
            outside = ix < 0 or iy < 0 or ix >= nx or iy >= ny
            if not (outside or (ix, iy) in cells):
                continue
            dx = max(ix * c - x, x - (ix + 1) * c, 0.0)
            dy = max(iy * c - y, y - (iy + 1) * c, 0.0)
            best = min(best, math.hypot(dx, dy))
    return best


class Flow:
    """Per-human (prev, cur, since): a corridor leaves the track unchanged, the first zone sets
    cur, each change of zone shifts the pair; the matrix counts humans with a known prev."""

    def __init__(self, humans, zones):
        self.tracks = [[None, None, 0] for _ in range(humans)]
        self.zones = zones

    def place(self, j, zone, t):
        tr = self.tracks[j]
        if zone is None or zone == tr[1]:
            return
        if tr[1] is not None:
            tr[0], tr[2] = tr[1], t
        tr[1] = zone

    def matrix(self):
        m = [[0] * self.zones for _ in range(self.zones)]
        for prev, cur, _ in self.tracks:
            if prev is not None:
                m[prev][cur] += 1
        return m


def main(argv):
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    path, scores = argv[0], None
    if len(argv) == 3 and argv[1] == "--scores":
        scores = argv[2]
    with open(path) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    head, steps = lines[0], lines[1:]
    assert head["type"] == "header", "line 1 must be the header"
    rects, zones, m = head["zone_rects"], head["zones"], head["humans"]
    radius = head["scenario"]["robots"]["radius"]
    cells = wall_cells(head["walls"])
    truth_flow = Flow(m, zones)
    bad, sums, scored = [], [0.0, 0.0, 0.0], 0
    for s in steps:
        t, hs, b = s["t"], s["humans"], s["belief"]
        true = [(f32(h["x"]), f32(h["y"])) for h in hs]
        tracking = sum(math.hypot(p[0] - q[0], p[1] - q[1]) for p, q in zip(b["positions"], true)) / m
        counts = [0] * (zones + 1)
        for j, (x, y) in enumerate(true):
            z = zone_of(rects, x, y)
            counts[zones if z is None else z] += 1
            truth_flow.place(j, z, t)
        occupancy = sum(abs(a - c) for a, c in zip(b["occupancy"], counts))
        flow_true = truth_flow.matrix()
        flow = sum(abs(a - c) for ra, rc in zip(b["flow"], flow_true) for a, c in zip(ra, rc))
        e = s["errors"]
        if abs(tracking - e["tracking"]) > 1e-4 * max(1.0, tracking):
            bad.append(f"t={t}: tracking {tracking} vs trace {e['tracking']}")
        if occupancy != e["occupancy"] or counts != s["truth"]["occupancy"]:
            bad.append(f"t={t}: occupancy {occupancy} {counts} vs trace {e['occupancy']}")
        if flow != e["flow"] or flow_true != s["truth"]["flow"]:
            bad.append(f"t={t}: flow {flow} vs trace {e['flow']}")
        mine = [{"prev": p, "cur": c, "since": k} for p, c, k in truth_flow.tracks]
        if mine != s["truth"]["flow_tracks"]:
            bad.append(f"t={t}: true flow tracks differ")
        for r in s["robots"]:
            d = wall_distance(head["walls"], cells, r["x"], r["y"], radius + 0.05)
            if d < radius - 1e-9:
                bad.append(f"t={t}: robot {r['id']} overlaps a wall by {radius - d:.3g} m")
        if t >= 1:
            sums = [sums[0] + tracking, sums[1] + occupancy, sums[2] + flow]
            scored += 1
    means = [v / max(scored, 1) for v in sums]
    print(f"steps {scored}  tracking {means[0]:.6f}  occupancy {means[1]:.6f}  flow {means[2]:.6f}")
    if scores is not None:
        with open(scores) as f:
            text = f.read()
        for name, mine in zip(("tracking", "occupancy", "flow"), means):
            got = re.search(rf"^{name} error\s+([0-9.]+)", text, re.M)
            if got is None:
                bad.append(f"no '{name} error' in {scores}")
            elif abs(float(got.group(1)) - mine) > 0.0005 + 1e-9:
                bad.append(f"{name}: printed {got.group(1)}, recomputed {mine:.6f}")
    for line in bad[:20]:
        print("MISMATCH", line)
    if bad:
        print(f"{len(bad)} mismatches")
        return 1
    print("all errors recomputed from the trace match")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
