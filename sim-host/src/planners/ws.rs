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
use super::nav::{self, DriveLimits, Field, Leg};
use super::{Command, EpisodeContext, Observation, Planner};
use crate::humans::chain::RoomChain;
use crate::map::Map;
use crate::math;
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
    /// Drive limits (speed, acceleration, turn rate).
    pub limits: DriveLimits,
    /// The humans' room chain.
    pub chain: RoomChain,
    /// The map.
    pub map: Arc<Map>,
}

impl WsSite {
    /// Precomputes the goal fields for a site.
    pub fn new(site: &Site) -> WsSite {
        let limits = DriveLimits::from_scenario(&site.scenario);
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

/// The WS planner.
pub struct WsPlanner {
    ws: Arc<WsSite>,
    rngs: Vec<Rng>,
    at: Vec<(usize, usize)>,
    legs: Vec<Option<Leg>>,
    /// How the next room is chosen.
    rule: GoalRule,
    /// Each robot's heading at its last command.
    heading: Vec<f64>,
    /// Teacher mode for a student that drives (off for the baseline, which always follows its
    /// own commands): a robot found more than this many metres off its track gets a *new*
    /// goal, and the coordinated rule prefers rooms ahead of the robot's heading, so the
    /// teacher's intent follows the student's instead of fighting it.
    follow_intent: Option<f64>,
}

/// How a robot's next room is chosen.
#[derive(Clone, Debug)]
enum GoalRule {
    /// The humans' room chain (WS as the paper describes it).
    Chain,
    /// Coordinated: the room not targeted by another robot with the largest
    /// `(idle + travel) × occupancy / (travel + 10 s)`, where `idle` is the time since any
    /// robot was in it, `travel` the route length at 1 m/s and `occupancy` the chain's
    /// stationary probability (where the humans spend their time).
    Stalest {
        /// Step at which a robot was last inside each room.
        last: Vec<u32>,
        /// Stationary probability of each room.
        weight: Vec<f64>,
        /// Current step.
        step: u32,
    },
}

/// The stationary distribution of a row-stochastic matrix (power iteration).
fn stationary(p: &[Vec<f64>]) -> Vec<f64> {
    let n = p.len();
    let mut x = vec![1.0 / n.max(1) as f64; n];
    for _ in 0..500 {
        let mut y = vec![0.0; n];
        for (i, row) in p.iter().enumerate() {
            for (j, pij) in row.iter().enumerate() {
                if let Some(v) = y.get_mut(j) {
                    *v += x[i] * pij;
                }
            }
        }
        let s: f64 = y.iter().sum();
        x = y.iter().map(|v| v / s.max(1e-12)).collect();
    }
    x
}

impl WsPlanner {
    /// A planner over precomputed goals.
    pub fn new(ws: Arc<WsSite>) -> WsPlanner {
        WsPlanner {
            ws,
            rngs: Vec::new(),
            at: Vec::new(),
            legs: Vec::new(),
            rule: GoalRule::Chain,
            heading: Vec::new(),
            follow_intent: None,
        }
    }

    /// Coordinated waypoint selection (see `GoalRule::Stalest`): robots split the rooms
    /// between them and go where the humans are likely and nobody has been for longest.
    pub fn coordinated(mut self) -> WsPlanner {
        let rooms = self.ws.goals.len();
        self.rule = GoalRule::Stalest {
            last: vec![0; rooms],
            weight: stationary(&self.ws.chain.p),
            step: 0,
        };
        self
    }

    /// The room robot `r` at `p` goes to next under the coordinated rule.
    fn stalest_room(&self, r: usize, p: (f64, f64), ahead: bool) -> Option<usize> {
        let GoalRule::Stalest { last, weight, step } = &self.rule else {
            return None;
        };
        let per = self.ws.per_room.max(1);
        let mut best: Option<(f64, usize)> = None;
        for (k, w) in weight.iter().enumerate() {
            let taken = self
                .at
                .iter()
                .enumerate()
                .any(|(o, a)| o != r && a.0 == k && self.legs[o].is_some());
            if taken || k == self.at[r].0 {
                continue;
            }
            let travel = f64::from(self.ws.fields[k * per].at_point(&self.ws.map.grid, p));
            if !travel.is_finite() {
                continue;
            }
            let idle = f64::from(step.saturating_sub(last[k]));
            let mut score = (idle + travel) * w / (travel + 10.0);
            if ahead {
                // Rooms ahead: × (1 + cos Δ)/2 (floor 0.05), Δ the turn onto the route.
                if let (Some(path), Some(h)) = (
                    self.ws.fields[k * per].descend(&self.ws.map.grid, p),
                    self.heading.get(r),
                ) {
                    let q = path[path.len().min(13) - 1];
                    if super::nav::dist(p, q) > 0.5 {
                        let d =
                            crate::sensors::camera::wrap_pi(math::atan2(q.1 - p.1, q.0 - p.0) - h);
                        score *= (0.5 * (1.0 + math::cos(d))).max(0.05);
                    }
                }
            }
            if best.is_none_or(|(b, _)| score > b) {
                best = Some((score, k));
            }
        }
        best.map(|(_, k)| k)
    }

    /// Teacher mode that follows the student's intent: a robot more than `d` metres from its
    /// track gets a new goal, preferring rooms ahead of it, so the commands stay sensible in
    /// states the teacher's own commands did not lead to (labelling another policy's
    /// trajectory; see the field `follow_intent`).
    pub fn following_intent(mut self, d: f64) -> WsPlanner {
        self.follow_intent = Some(d);
        self
    }

    /// A new goal for robot `r` at `p`.
    fn next_leg(&mut self, r: usize, p: (f64, f64)) {
        let ahead = self.follow_intent.is_some();
        let ws = self.ws.clone();
        let per = self.ws.per_room.max(1);
        for _ in 0..8 {
            let (room, goal) = self.at[r];
            let stalest = self.stalest_room(r, p, ahead);
            let rng = &mut self.rngs[r];
            let next_room = stalest.unwrap_or_else(|| ws.chain.next(room, rng));
            let mut k = (rng.next_u64() % per as u64) as usize;
            if next_room == room && per > 1 && k == goal {
                k = (k + 1 + (rng.next_u64() % (per as u64 - 1)) as usize) % per;
            }
            self.at[r] = (next_room, k);
            let field = &ws.fields[next_room * per + k];
            if let Some(path) = field.descend(&ws.map.grid, p) {
                self.legs[r] = Some(Leg::along(&path, p));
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
        if let GoalRule::Stalest { last, step, .. } = &mut self.rule {
            last.iter_mut().for_each(|v| *v = 0);
            *step = 0;
        }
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
        self.heading = ctx.robots.iter().map(|s| s.theta).collect();
        for (r, s) in ctx.robots.iter().enumerate() {
            self.next_leg(r, (s.x, s.y));
        }
    }

    fn act(&mut self, obs: &Observation, out: &mut [Command]) {
        let lim = self.ws.limits;
        if let GoalRule::Stalest { last, step, .. } = &mut self.rule {
            *step = obs.step;
            for s in obs.robots {
                if let Some(k) = obs.map.room_of(s.x, s.y) {
                    if let Some(v) = last.get_mut(k) {
                        *v = obs.step;
                    }
                }
            }
        }
        self.heading = obs.robots.iter().map(|s| s.theta).collect();
        for (r, s) in obs.robots.iter().enumerate().take(out.len()) {
            let p = (s.x, s.y);
            let finished = match &self.legs[r] {
                Some(l) => l.done(p) || l.follow.stalled > 40,
                None => true,
            };
            if finished {
                self.next_leg(r, p);
            } else if let (Some(d), Some(l)) = (self.follow_intent, &self.legs[r]) {
                let i = l.follow.index.min(l.track.len().saturating_sub(1));
                let near = l
                    .track
                    .points
                    .get(i)
                    .is_some_and(|q| super::nav::dist(p, *q) <= d)
                    || super::nav::dist(p, l.track.points[l.track.nearest(p)]) <= d;
                if !near {
                    self.next_leg(r, p);
                }
            }
            if let Some(l) = &mut self.legs[r] {
                out[r] = l.command(&obs.map.grid, &lim, s);
            }
        }
    }

    fn planned_paths(&self) -> Vec<Vec<(f64, f64)>> {
        nav::leg_paths(self.legs.iter().map(Option::as_ref))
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

    #[test]
    fn stationary_distribution_is_a_fixed_point() {
        let p = vec![
            vec![0.5, 0.5, 0.0],
            vec![0.25, 0.5, 0.25],
            vec![0.0, 0.5, 0.5],
        ];
        let x = stationary(&p);
        assert!((x.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        for j in 0..3 {
            let y: f64 = (0..3).map(|i| x[i] * p[i][j]).sum();
            assert!((y - x[j]).abs() < 1e-9, "{x:?}");
        }
        // This chain's stationary distribution is (1/4, 1/2, 1/4).
        assert!((x[1] - 0.5).abs() < 1e-9);
    }

    /// Coordinated WS never sends two robots to the same room, and its robots spread over more
    /// rooms in an episode than there are robots.
    #[test]
    fn coordinated_robots_split_the_rooms() {
        use crate::episode::{Env, Sensing};
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let mut env = Env::new(&sc, site.clone(), 3, vec![], Sensing::Team).unwrap();
        let mut p = WsPlanner::new(Arc::new(WsSite::new(&site))).coordinated();
        let ctx = env.episode_context();
        p.reset(&ctx);
        let n = env.world().robots().len();
        let mut targets = std::collections::BTreeSet::new();
        let mut cmds = vec![Command::STILL; n];
        for _ in 0..300 {
            let obs = env.observation();
            p.act(&obs, &mut cmds);
            let rooms: Vec<usize> = (0..n)
                .filter(|&r| p.legs[r].is_some())
                .map(|r| p.at[r].0)
                .collect();
            let distinct: std::collections::BTreeSet<_> = rooms.iter().collect();
            assert_eq!(distinct.len(), rooms.len(), "step {}: {rooms:?}", obs.step);
            targets.extend(rooms);
            env.step(&cmds).unwrap();
        }
        assert!(targets.len() > n, "only {targets:?}");
    }

    /// The intent-following teacher picks goals ahead of the robot: over many starts, the
    /// route to the first goal leaves within ±90° of the robot's heading far more often than
    /// the coordinated rule alone does.
    #[test]
    fn intent_following_prefers_rooms_ahead() {
        use crate::world::World;
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let ws = Arc::new(WsSite::new(&site));
        let per = ws.per_room;
        let ahead = |mut p: WsPlanner| {
            let mut hits = 0;
            for seed in 0..20 {
                let world = World::new(&sc, site.clone(), seed, vec![]).unwrap();
                let ctx = world.episode_context();
                p.reset(&ctx);
                for (r, s) in world.robots().iter().enumerate() {
                    let (room, k) = p.at[r];
                    let path = ws.fields[room * per + k].descend(&site.map.grid, (s.x, s.y));
                    let q = path.map(|v| v[v.len().min(13) - 1]).unwrap_or((s.x, s.y));
                    let d = crate::sensors::camera::wrap_pi(
                        math::atan2(q.1 - s.y, q.0 - s.x) - s.theta,
                    );
                    hits += usize::from(math::cos(d) > 0.0);
                }
            }
            hits
        };
        let plain = ahead(WsPlanner::new(ws.clone()).coordinated());
        let intent = ahead(
            WsPlanner::new(ws.clone())
                .coordinated()
                .following_intent(1.5),
        );
        assert!(
            intent >= 60 && intent > plain + 15,
            "ahead: intent {intent}/100, plain {plain}/100"
        );
    }
}
