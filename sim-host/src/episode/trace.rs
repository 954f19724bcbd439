//! The JSON-lines trace of an episode (schema: `docs/trace.md`).
//!
//! Line 1 is a header (`"type": "header"`: seed, digests, zone rectangles, fixed cameras,
//! sizes); then one line per step `t = 0..=T` (`"type": "step"`): true human states and zones,
//! which sensor saw whom, each robot's pose, the command chosen at `t`, LiDAR and detections,
//! fixed-camera detections, the team belief's three estimates after the update at `t`, the
//! true occupancy and flow with their per-human zone tracks, the step's errors and rewards. The
//! header also holds the walls (the occupancy grid, run-length encoded) and the resolved
//! scenario. Everything needed to recompute the errors independently is in the file
//! (`docs/recompute_errors.py` does).
use super::StepView;
use crate::map::Grid;
use crate::planners::Command;
use crate::world::World;
use cisense_runtime::belief::flow::ZoneTrack;
use cisense_runtime::Detection;
use serde_json::{json, Value};
use std::io::Write;

/// Writes a trace to any writer; the first I/O error is kept and reported by [`finish`].
///
/// [`finish`]: TraceWriter::finish
pub struct TraceWriter<W: Write> {
    w: W,
    error: Option<std::io::Error>,
    header_done: bool,
    planner: String,
}

/// The occupancy grid, run-length encoded: cells row by row from `iy = 0` (bottom), `ix`
/// fastest; `runs` alternate free and wall, starting with free (a first run may be 0).
fn walls(g: &Grid) -> Value {
    let mut runs: Vec<usize> = Vec::new();
    let (mut wall, mut len) = (false, 0usize);
    for &f in g.raw_free() {
        if (f == 0) != wall {
            runs.push(len);
            wall = !wall;
            len = 0;
        }
        len += 1;
    }
    runs.push(len);
    json!({"nx": g.nx, "ny": g.ny, "cell": g.cell, "encoding": "rle-free-first", "runs": runs})
}

/// Per-human zone tracks `{prev, cur, since}` (zones as indices, `null` when unknown).
fn tracks(t: &[ZoneTrack], humans: usize) -> Value {
    Value::Array(
        t.iter()
            .take(humans)
            .map(|z| json!({"prev": z.prev, "cur": z.cur, "since": z.since}))
            .collect(),
    )
}

fn dets(ds: &[Detection]) -> Value {
    Value::Array(
        ds.iter()
            .map(
                |d| json!({"id": d.id, "x": d.x, "y": d.y, "heading": d.heading, "speed": d.speed}),
            )
            .collect(),
    )
}

impl<W: Write> TraceWriter<W> {
    /// A trace for an episode of `planner`.
    pub fn new(w: W, planner: &str) -> Self {
        TraceWriter {
            w,
            error: None,
            header_done: false,
            planner: planner.to_string(),
        }
    }

    fn line(&mut self, v: &Value) {
        if self.error.is_some() {
            return;
        }
        let r = serde_json::to_writer(&mut self.w, v)
            .map_err(std::io::Error::from)
            .and_then(|_| self.w.write_all(b"\n"));
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    fn header(&mut self, world: &World) {
        let site = world.site();
        let zm = &site.zone_map;
        let s = world.scenario();
        let v = json!({
            "type": "header",
            "version": 2,
            "planner": self.planner,
            "seed": world.seed(),
            "scenario_digest": s.digest(),
            "map_digest": site.map.digest(),
            "dt": s.episode.dt,
            "horizon": s.episode.horizon,
            "humans": world.humans().len(),
            "robots": world.robots().len(),
            "width": site.map.width,
            "height": site.map.height,
            "zones": zm.zones(),
            "zone_rects": zm.rects().iter().map(|r| json!({"x0": r.x0, "y0": r.y0, "x1": r.x1, "y1": r.y1, "zone": r.zone})).collect::<Vec<_>>(),
            "fixed_cameras": world.fixed_cameras().iter().map(|p| json!({"x": p.x, "y": p.y, "heading": p.theta})).collect::<Vec<_>>(),
            "lidar_beams": "beam k at heading + 2*pi*k/16, counter-clockwise",
            "walls": walls(&site.map.grid),
            "scenario": serde_json::to_value(s).unwrap_or(Value::Null),
        });
        self.line(&v);
    }

    /// Writes one step (use as the observer of [`super::run_episode_with`]).
    pub fn observe(&mut self, world: &World, v: &StepView) {
        if !self.header_done {
            self.header_done = true;
            self.header(world);
        }
        let out = v.output;
        let t = &out.truth;
        let n = t.robots.len();
        let zones = world.site().zone_map.zones() as usize;
        let seen = |bits: u128| -> Vec<Value> {
            (0..128)
                .filter(|k| bits >> k & 1 == 1)
                .map(|k| {
                    if k < n {
                        json!({"robot": k})
                    } else {
                        json!({"fixed": k - n})
                    }
                })
                .collect()
        };
        let humans: Vec<Value> = t
            .humans
            .iter()
            .zip(&t.seen_by)
            .zip(v.truth.human_zones())
            .enumerate()
            .map(|(j, ((h, s), zone))| {
                json!({"id": j, "x": h.x, "y": h.y, "heading": h.heading, "speed": h.speed,
                       "zone": zone, "visible": *s != 0, "seen_by": seen(*s)})
            })
            .collect();
        let kin = world.kinematics();
        let robots: Vec<Value> = t
            .robots
            .iter()
            .zip(&out.frames)
            .enumerate()
            .map(|(i, (r, f))| {
                let action = v.commands.and_then(|c| c.get(i)).map(|c| {
                    let (vc, dc) = kin.resolve(c);
                    match c {
                        Command::Discrete(a) => {
                            json!({"kind": "discrete", "speed_index": a.speed_index(),
                            "turn_index": a.turn_index(), "v_cmd": vc, "delta_cmd": dc})
                        }
                        Command::Continuous { .. } => {
                            json!({"kind": "continuous", "v_cmd": vc, "delta_cmd": dc})
                        }
                    }
                });
                json!({"id": i, "x": r.x, "y": r.y, "heading": r.theta, "speed": r.v,
                       "contact": r.contact, "action": action, "lidar": f.lidar.to_vec(),
                       "detections": dets(&f.detections)})
            })
            .collect();
        let fixed: Vec<Value> = out
            .fixed
            .iter()
            .enumerate()
            .map(|(c, d)| json!({"id": c, "detections": dets(d)}))
            .collect();
        let matrix = |m: &[[u16; cisense_runtime::config::MAX_ZONES];
                           cisense_runtime::config::MAX_ZONES]| {
            m.iter()
                .take(zones)
                .map(|row| row.iter().take(zones).copied().collect::<Vec<u16>>())
                .collect::<Vec<_>>()
        };
        let b = v.belief;
        let line = json!({
            "type": "step",
            "t": out.step,
            "humans": humans,
            "robots": robots,
            "fixed_cameras": fixed,
            "belief": {
                "positions": b.positions(),
                "last_seen": b.last_seen().iter().map(|&s| (s != cisense_runtime::belief::NEVER).then_some(s)).collect::<Vec<_>>(),
                "occupancy": b.occupancy(),
                "flow": matrix(b.flow().counts()),
                "flow_tracks": tracks(b.flow().tracks(), t.humans.len()),
            },
            "truth": {
                "occupancy": v.truth.occupancy(),
                "flow": matrix(v.truth.flow().counts()),
                "flow_tracks": tracks(v.truth.flow().tracks(), t.humans.len()),
            },
            "errors": {"tracking": v.errors.tracking, "occupancy": v.errors.occupancy, "flow": v.errors.flow},
            "reward": {"tracking": v.reward.tracking, "occupancy": v.reward.occupancy, "flow": v.reward.flow},
        });
        self.line(&line);
    }

    /// Flushes and returns the first error, if any.
    pub fn finish(mut self) -> std::io::Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.w.flush()
    }
}
