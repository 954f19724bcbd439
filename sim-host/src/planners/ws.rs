//! WS — waypoint sampling: each robot imitates the humans' high-level planner. It draws its
//! next room from the site's room Markov chain (the very chain the humans use, so goals fall
//! "within and across rooms" with the humans' stay probability), takes a uniformly drawn goal
//! point of that room (a different one when it stays), drives there and draws again. It does
//! not dwell.
//!
//! Goal points are the humans' goal points ([`crate::humans::HumanModel::goals`]), moved to the
//! nearest cell with the robots' path clearance. For each goal a distance field is precomputed
//! once per site ([`WsSite`]), so a leg is a descent of that field (no search per episode) and
//! every goal is reachable from every robot start by construction ([`WsSite::unreachable`]
//! checks it). Robots drive with [`Follower`]: continuous commands within the robot limits.
//! Randomness: `substream(seed, "planner.ws", robot)`.
use super::nav::{simplify, Field, Follower, Kin, Limits, Track};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::humans::chain::RoomChain;
use crate::map::Map;
use crate::scenario::rng::{substream, Rng};
use crate::world::Site;
use rand_core::RngCore;
use rayon::prelude::*;
use std::sync::Arc;

/// Goal points and their distance fields for one site.
#[derive(Debug)]
pub struct WsSite {
    /// Goal points per room (at the robots' clearance).
    pub goals: Vec<Vec<(f64, f64)>>,
    /// Field per goal, flattened `room * per_room + k`.
    pub fields: Vec<Field>,
    /// Goals per room.
    pub per_room: usize,
    /// Limits.
    pub limits: Limits,
    /// The humans' room chain.
    pub chain: RoomChain,
    /// The map.
    pub map: Arc<Map>,
}

impl WsSite {
    /// Precomputes the goal fields for a site.
    pub fn new(site: &Site) -> WsSite {
        let limits = Limits::from_scenario(&site.scenario);
        let c = limits.path_clearance();
        let g = &site.map.grid;
        let goals: Vec<Vec<(f64, f64)>> = site
            .humans
            .goals
            .iter()
            .map(|room| room.iter().map(|&p| snap(&site.map, p, c)).collect())
            .collect();
        let flat: Vec<(f64, f64)> = goals.iter().flatten().copied().collect();
        let fields = flat
            .par_iter()
            .map(|p| {
                let src: Vec<usize> = g.index_of(p.0, p.1).into_iter().collect();
                Field::new(g, &src, c)
            })
            .collect();
        WsSite {
            per_room: site.humans.per_room,
            goals,
            fields,
            limits,
            chain: site.humans.chain.clone(),
            map: site.map.clone(),
        }
    }

    /// Goals (flattened index) that cannot be reached from `from`.
    pub fn unreachable(&self, map: &Map, from: (f64, f64)) -> Vec<usize> {
        (0..self.fields.len())
            .filter(|&i| !self.fields[i].at_point(&map.grid, from).is_finite())
            .collect()
    }
}

/// The cell nearest `p` (within 3 m) with wall distance ≥ `c`; `p` itself if none.
fn snap(map: &Map, p: (f64, f64), c: f64) -> (f64, f64) {
    let g = &map.grid;
    let Some((cx, cy)) = g.cell_of(p.0, p.1) else {
        return p;
    };
    if g.wall_distance(p.0, p.1) >= c {
        return g.centre(cy * g.nx + cx);
    }
    let r = (3.0 / g.cell).ceil() as i64;
    let mut best: Option<(f64, usize)> = None;
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (cx as i64 + dx, cy as i64 + dy);
            if !g.free_cell(x, y) {
                continue;
            }
            let i = y as usize * g.nx + x as usize;
            if g.wall_distance_at(i) < c {
                continue;
            }
            let d = (dx * dx + dy * dy) as f64;
            if best.is_none_or(|(b, _)| d < b) {
                best = Some((d, i));
            }
        }
    }
    best.map_or(p, |(_, i)| g.centre(i))
}

struct Leg {
    track: Track,
    follow: Follower,
}

/// The WS planner.
pub struct WsPlanner {
    ws: Arc<WsSite>,
    rngs: Vec<Rng>,
    at: Vec<(usize, usize)>,
    legs: Vec<Option<Leg>>,
    /// Re-route a leg to its goal when the robot is this far (m) from its track (off for the
    /// baseline, which always follows its own commands; on when WS labels a student's states).
    replan_off_track: Option<f64>,
}

impl WsPlanner {
    /// A planner over precomputed goals.
    pub fn new(ws: Arc<WsSite>) -> WsPlanner {
        WsPlanner {
            ws,
            rngs: Vec::new(),
            at: Vec::new(),
            legs: Vec::new(),
            replan_off_track: None,
        }
    }

    /// A WS that re-routes to its current goal whenever a robot is more than `d` metres from
    /// its track, so its commands stay sensible in states its own commands did not lead to
    /// (a teacher labelling another policy's trajectory).
    pub fn replanning(ws: Arc<WsSite>, d: f64) -> WsPlanner {
        WsPlanner {
            replan_off_track: Some(d),
            ..WsPlanner::new(ws)
        }
    }

    /// Routes robot `r` from `p` to its current goal again (a new goal if that fails).
    fn reroute(&mut self, r: usize, p: (f64, f64)) {
        let per = self.ws.per_room.max(1);
        let (room, k) = self.at[r];
        let ws = self.ws.clone();
        let path = ws
            .fields
            .get(room * per + k)
            .and_then(|f| f.descend(&ws.map.grid, p));
        match path {
            Some(path) => {
                let track = Track::new(&simplify(&path), false, 0.25);
                let follow = Follower::new(&track, p);
                self.legs[r] = Some(Leg { track, follow });
            }
            None => self.next_leg(r, p),
        }
    }

    fn next_leg(&mut self, r: usize, p: (f64, f64)) {
        let ws = self.ws.clone();
        let per = self.ws.per_room.max(1);
        for _ in 0..8 {
            let (room, goal) = self.at[r];
            let rng = &mut self.rngs[r];
            let next_room = ws.chain.next(room, rng);
            let mut k = (rng.next_u64() % per as u64) as usize;
            if next_room == room && per > 1 && k == goal {
                k = (k + 1 + (rng.next_u64() % (per as u64 - 1)) as usize) % per;
            }
            self.at[r] = (next_room, k);
            let field = &ws.fields[next_room * per + k];
            if let Some(path) = field.descend(&ws.map.grid, p) {
                let track = Track::new(&simplify(&path), false, 0.25);
                let follow = Follower::new(&track, p);
                self.legs[r] = Some(Leg { track, follow });
                return;
            }
        }
        self.legs[r] = None;
    }
}

impl Planner for WsPlanner {
    fn name(&self) -> &str {
        "ws"
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        let n = ctx.robots.len();
        self.rngs = (0..n)
            .map(|r| substream(ctx.seed, "planner.ws", r as u64))
            .collect();
        let rooms = ctx.site.humans.goals.len().max(1);
        self.at = ctx
            .robots
            .iter()
            .enumerate()
            .map(|(r, s)| {
                let room = ctx
                    .map
                    .room_of(s.x, s.y)
                    .unwrap_or((self.rngs[r].next_u64() % rooms as u64) as usize);
                (room, usize::MAX)
            })
            .collect();
        self.legs = (0..n).map(|_| None).collect();
        for (r, s) in ctx.robots.iter().enumerate() {
            self.next_leg(r, (s.x, s.y));
        }
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let lim = self.ws.limits;
        for (r, s) in obs.robots.iter().enumerate().take(out.len()) {
            let p = (s.x, s.y);
            let finished = match &self.legs[r] {
                Some(l) => l.follow.done(&l.track, p) || l.follow.stalled > 40,
                None => true,
            };
            if finished {
                self.next_leg(r, p);
            } else if let (Some(d), Some(l)) = (self.replan_off_track, &self.legs[r]) {
                let i = l.follow.index.min(l.track.len().saturating_sub(1));
                let near = l
                    .track
                    .points
                    .get(i)
                    .is_some_and(|q| super::nav::dist(p, *q) <= d)
                    || super::nav::dist(p, l.track.points[l.track.nearest(p)]) <= d;
                if !near {
                    self.reroute(r, p);
                }
            }
            if let Some(l) = &mut self.legs[r] {
                let kin = Kin {
                    x: s.x,
                    y: s.y,
                    theta: s.theta,
                    v: s.v,
                };
                let c = l
                    .follow
                    .steer(&obs.map.grid, &lim, &l.track, kin, lim.v_max);
                out[r] = Command::Continuous {
                    v_cmd: c.v,
                    delta_cmd: c.delta,
                };
            }
        }
    }

    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        self.legs
            .iter()
            .map(|l| {
                l.as_ref()
                    .map(|l| l.track.points.clone())
                    .unwrap_or_default()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn every_goal_is_reachable_from_every_goal() {
        let site = Site::generate(&Scenario::default()).unwrap();
        let ws = WsSite::new(&site);
        let flat: Vec<(f64, f64)> = ws.goals.iter().flatten().copied().collect();
        assert_eq!(flat.len(), ws.fields.len());
        for &p in &flat {
            assert!(site.map.grid.wall_distance(p.0, p.1) >= ws.limits.path_clearance());
            assert!(ws.unreachable(&site.map, p).is_empty(), "from {p:?}");
        }
    }
}
