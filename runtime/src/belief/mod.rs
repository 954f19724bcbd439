//! The team belief: what the team thinks the humans are doing, and the reward for improving it.
//!
//! The belief `b_t` is updated from the whole team's detections each step. Three deterministic
//! estimators map it to a task estimate `m_t = Φ(b_t)` (DESIGN.md, "Tasks, beliefs, metrics"):
//!
//! * **tracking** — `p̂ʲ ← detected position` when any robot sees human j, else unchanged;
//!   `m_t = [p̂¹; …; p̂ᴹ]`. When several robots see the same human in one step, the mean of
//!   their detections is used (summed in the order given, so the result is deterministic).
//! * **zone occupancy** — `m_t[z] = #{j : p̂ʲ in zone z}`, plus a corridor bin for positions in
//!   no zone.
//! * **flow** — per human the latest zone transition, see [`flow`].
//!
//! The robots build it from the team's messages ([`TeamBelief::fuse`]: every message's
//! detections in robot-id order, whatever order they arrived in), the host from the same
//! detections in the same order ([`TeamBelief::update`]); both go through one rule, so every
//! robot and the host hold the same belief bit for bit.
//!
//! The reward per task is the active improvement `r_t = clip(‖m_t − m_{t−1}‖₁, 0, r_max)`.
//! Training, evaluation and the robot all call this one implementation.
pub mod flow;
#[cfg(test)]
mod fuse_tests;

use crate::config::{MAX_HUMANS, MAX_ZONES, MAX_ZONE_RECTS};
use crate::frame::Detection;
use crate::message::Message;
use crate::zone::ZoneMap;
use core::fmt;
use flow::FlowTracker;
use serde::{Deserialize, Serialize};

/// The three monitoring tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Per-human position tracking.
    Tracking,
    /// Zone occupancy counts.
    Occupancy,
    /// Zone-to-zone flow counts.
    Flow,
}

/// Reward clipping per task.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeliefConfig {
    /// r_max for tracking, metres of L1 position change per step.
    pub r_max_tracking: f32,
    /// r_max for occupancy, counts per step.
    pub r_max_occupancy: f32,
    /// r_max for flow, counts per step.
    pub r_max_flow: f32,
}

impl Default for BeliefConfig {
    fn default() -> Self {
        BeliefConfig {
            r_max_tracking: 20.0,
            r_max_occupancy: 4.0,
            r_max_flow: 4.0,
        }
    }
}

/// One step's rewards, one per task, each already clipped.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct StepReward {
    /// Tracking reward.
    pub tracking: f32,
    /// Occupancy reward.
    pub occupancy: f32,
    /// Flow reward.
    pub flow: f32,
}

impl StepReward {
    /// The reward of one task.
    pub fn get(&self, task: Task) -> f32 {
        match task {
            Task::Tracking => self.tracking,
            Task::Occupancy => self.occupancy,
            Task::Flow => self.flow,
        }
    }
}

/// Why a belief could not be built or updated. The belief is unchanged on error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BeliefError {
    /// More humans than capacity `M`.
    TooManyHumans(usize),
    /// The initial positions do not match the number of humans.
    InitialLength,
    /// A position is NaN or infinite (detection or initial position index).
    NonFinite(usize),
    /// A detection names a human id not below the number of humans.
    UnknownId(u16),
    /// A position's |x| or |y| exceeds [`MAX_COORD`] (index), so sums could overflow.
    OutOfRange(usize),
    /// The zone map has more bins than the belief's capacity `Z`.
    TooManyZones,
    /// A message's sender is not below the team size.
    RobotIndex(u8),
    /// Two messages of one fusion come from the same robot.
    DuplicateRobot(u8),
    /// A message belongs to another step than the one being fused.
    WrongStep {
        /// Its sender.
        robot: u8,
        /// Its step.
        step: u32,
    },
}

impl fmt::Display for BeliefError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooManyHumans(n) => write!(f, "{n} humans exceed the belief's capacity"),
            Self::InitialLength => write!(f, "initial positions do not match the human count"),
            Self::NonFinite(i) => write!(f, "position {i} is NaN or infinite"),
            Self::UnknownId(id) => write!(f, "detection id {id} is not a known human"),
            Self::OutOfRange(i) => write!(
                f,
                "position {i} lies more than {MAX_COORD} m from the origin"
            ),
            Self::TooManyZones => write!(f, "zone map has more bins than the belief holds"),
            Self::RobotIndex(r) => write!(f, "message from robot {r}, not below the team size"),
            Self::DuplicateRobot(r) => write!(f, "two messages from robot {r}"),
            Self::WrongStep { robot, step } => {
                write!(f, "message of robot {robot} belongs to step {step}")
            }
        }
    }
}

/// Largest |coordinate| the belief accepts, metres. Far beyond any building, small enough that
/// means and L1 sums of up to `u16::MAX` detections cannot overflow `f32`.
pub const MAX_COORD: f32 = 1.0e6;

/// Checks one position: finite and within [`MAX_COORD`].
pub(crate) fn check_position(p: [f32; 2], i: usize) -> Result<(), BeliefError> {
    if !(p[0].is_finite() && p[1].is_finite()) {
        return Err(BeliefError::NonFinite(i));
    }
    if !(p[0].abs() <= MAX_COORD && p[1].abs() <= MAX_COORD) {
        return Err(BeliefError::OutOfRange(i));
    }
    Ok(())
}

/// Sentinel for "never observed" in [`TeamBelief::last_seen`].
pub const NEVER: u32 = u32::MAX;

/// The team belief over `M` humans and `Z` zone bins (zones + corridor).
#[derive(Clone, Debug, PartialEq)]
pub struct TeamBelief<const M: usize = MAX_HUMANS, const Z: usize = MAX_ZONES> {
    config: BeliefConfig,
    zones: ZoneMap<MAX_ZONE_RECTS, Z>,
    humans: usize,
    positions: [[f32; 2]; M],
    last_seen: [u32; M],
    occupancy: [u16; Z],
    flow: FlowTracker<M, Z>,
}

impl<const M: usize, const Z: usize> TeamBelief<M, Z> {
    /// A belief over `initial.len()` humans starting at `initial` (an initial census by
    /// default; any prior the caller chooses).
    pub fn new(
        config: BeliefConfig,
        zones: ZoneMap<MAX_ZONE_RECTS, Z>,
        initial: &[[f32; 2]],
    ) -> Result<Self, BeliefError> {
        let humans = initial.len();
        if humans > M {
            return Err(BeliefError::TooManyHumans(humans));
        }
        if zones.bins() > Z {
            return Err(BeliefError::TooManyZones);
        }
        if let Some(i) = initial
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(BeliefError::NonFinite(i));
        }
        let mut b = TeamBelief {
            config,
            zones,
            humans,
            positions: [[0.0; 2]; M],
            last_seen: [NEVER; M],
            occupancy: [0; Z],
            flow: FlowTracker::default(),
        };
        for (j, (slot, p)) in b.positions.iter_mut().zip(initial).enumerate() {
            *slot = *p;
            b.flow.place(j, b.zones.zone_of(p[0], p[1]), 0);
        }
        b.occupancy = occupancy_counts(&b.zones, &b.positions[..humans.min(M)]);
        Ok(b)
    }

    /// Folds one step's team detections into the belief and returns the per-task rewards.
    /// The input is validated whole first; on error the belief is unchanged.
    pub fn update(
        &mut self,
        step: u32,
        detections: &[Detection],
    ) -> Result<StepReward, BeliefError> {
        self.fold(step, detections.iter().copied())
    }

    /// Fuses the team's messages of `step` — what every robot receives over the radio — into
    /// the belief: the detections of robot 0's message, then robot 1's, … (robot-id order,
    /// whatever order the messages arrived in), through the one rule of [`Self::update`]. So
    /// every robot that receives the same messages holds the same belief bit for bit, and it
    /// equals the host's belief fed the same detections in robot order.
    ///
    /// The set is validated whole first ([`Self::check_messages`]); on error the belief is
    /// unchanged. Messages may be missing (a lost radio message): the others are fused.
    pub fn fuse(
        &mut self,
        step: u32,
        team_size: u8,
        messages: &[Message],
    ) -> Result<StepReward, BeliefError> {
        self.check_messages(step, team_size, messages)?;
        self.fold(step, team_detections(team_size, messages))
    }

    /// The checks of [`Self::fuse`] without fusing: every sender `< team_size`, no sender
    /// twice, every message of `step`, every detection of a known human at a decoded position
    /// within [`MAX_COORD`] (the wire's millimetres always decode finite, so `NonFinite`
    /// cannot occur here). Detection indices count over the team's detections in robot order.
    pub fn check_messages(
        &self,
        step: u32,
        team_size: u8,
        messages: &[Message],
    ) -> Result<(), BeliefError> {
        for (i, m) in messages.iter().enumerate() {
            if m.robot >= team_size {
                return Err(BeliefError::RobotIndex(m.robot));
            }
            if messages.iter().take(i).any(|o| o.robot == m.robot) {
                return Err(BeliefError::DuplicateRobot(m.robot));
            }
            if m.step != step {
                return Err(BeliefError::WrongStep {
                    robot: m.robot,
                    step: m.step,
                });
            }
        }
        self.check_detections(team_detections(team_size, messages))
    }

    fn check_detections(
        &self,
        detections: impl Iterator<Item = Detection>,
    ) -> Result<(), BeliefError> {
        for (i, d) in detections.enumerate() {
            check_position([d.x, d.y], i)?;
            if d.id as usize >= self.humans {
                return Err(BeliefError::UnknownId(d.id));
            }
        }
        Ok(())
    }

    /// The one update rule over any (re-iterable) sequence of detections.
    fn fold(
        &mut self,
        step: u32,
        detections: impl Iterator<Item = Detection> + Clone,
    ) -> Result<StepReward, BeliefError> {
        self.check_detections(detections.clone())?;
        // Mean of this step's detections per human.
        let mut sum = [[0.0f32; 2]; M];
        let mut n = [0u16; M];
        for d in detections {
            let j = usize::from(d.id);
            if let (Some(s), Some(c)) = (sum.get_mut(j), n.get_mut(j)) {
                s[0] += d.x;
                s[1] += d.y;
                *c = c.saturating_add(1);
            }
        }
        // Tracking: m = stacked positions. Occupancy is kept up to date per moved human (its
        // old bin −1, its new bin +1): the same counts as `occupancy_counts` over all positions
        // (a test holds the two equal), for two zone lookups per detected human instead of one
        // per human per step.
        let flow_before = *self.flow.counts();
        let mut occ = self.occupancy;
        let mut tracking = 0.0f32;
        for (j, ((p, seen), (s, c))) in self
            .positions
            .iter_mut()
            .zip(self.last_seen.iter_mut())
            .zip(sum.iter().zip(n.iter()))
            .enumerate()
            .take(self.humans)
        {
            if *c == 0 {
                continue;
            }
            let k = f32::from(*c);
            let new = [s[0] / k, s[1] / k];
            tracking += (new[0] - p[0]).abs() + (new[1] - p[1]).abs();
            let was = self.zones.bin_of(p[0], p[1]);
            let zone = self.zones.zone_of(new[0], new[1]);
            let now = self.zones.bin_of_zone(zone);
            if was != now {
                if let Some(n) = occ.get_mut(was) {
                    *n = n.saturating_sub(1);
                }
                if let Some(n) = occ.get_mut(now) {
                    *n = n.saturating_add(1);
                }
            }
            *p = new;
            *seen = step;
            self.flow.place(j, zone, step);
        }
        let occupancy = l1_counts(&occ, &self.occupancy);
        self.occupancy = occ;
        let flow = self.flow.l1(&flow_before);
        Ok(StepReward {
            tracking: clip(tracking, self.config.r_max_tracking),
            occupancy: clip(occupancy as f32, self.config.r_max_occupancy),
            flow: clip(flow as f32, self.config.r_max_flow),
        })
    }

    /// Number of humans tracked.
    pub fn humans(&self) -> usize {
        self.humans
    }

    /// Tracking estimate: one position per human.
    pub fn positions(&self) -> &[[f32; 2]] {
        self.positions.get(..self.humans).unwrap_or(&[])
    }

    /// Step each human was last observed at, or [`NEVER`].
    pub fn last_seen(&self) -> &[u32] {
        self.last_seen.get(..self.humans).unwrap_or(&[])
    }

    /// Occupancy estimate: one count per zone, then the corridor bin.
    pub fn occupancy(&self) -> &[u16] {
        self.occupancy.get(..self.zones.bins()).unwrap_or(&[])
    }

    /// Flow estimate (`[from][to]`, real zones only are ever non-zero).
    pub fn flow(&self) -> &FlowTracker<M, Z> {
        &self.flow
    }

    /// The zone map the belief counts with.
    pub fn zone_map(&self) -> &ZoneMap<MAX_ZONE_RECTS, Z> {
        &self.zones
    }

    /// The reward clipping.
    pub fn config(&self) -> &BeliefConfig {
        &self.config
    }
}

/// Counts positions per bin (zones then corridor). One definition for estimate and truth.
pub fn occupancy_counts<const R: usize, const Z: usize>(
    zones: &ZoneMap<R, Z>,
    positions: &[[f32; 2]],
) -> [u16; Z] {
    let mut c = [0u16; Z];
    for p in positions {
        if let Some(n) = c.get_mut(zones.bin_of(p[0], p[1])) {
            *n = n.saturating_add(1);
        }
    }
    c
}

/// Σ |a − b|.
pub fn l1_counts(a: &[u16], b: &[u16]) -> u32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| u32::from(x.abs_diff(*y)))
        .fold(0u32, u32::saturating_add)
}

fn clip(r: f32, r_max: f32) -> f32 {
    r.max(0.0).min(r_max)
}

/// The team's detections in robot-id order (robot 0's message first, each in its own order),
/// decoded from the wire; senders not below `team_size` are skipped. No allocation: the
/// iterator is walked twice (checks, then the fold), at most `team_size` × messages.
pub fn team_detections(
    team_size: u8,
    messages: &[Message],
) -> impl Iterator<Item = Detection> + Clone + '_ {
    (0..team_size)
        .filter_map(move |r| messages.iter().find(|m| m.robot == r))
        .flat_map(|m| m.detections.iter().map(Detection::from))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::zone::tests::fixture;

    fn det(id: u16, x: f32, y: f32) -> Detection {
        Detection {
            id,
            x,
            y,
            heading: 0.0,
            speed: 0.0,
        }
    }

    fn belief() -> TeamBelief<4, 4> {
        // fixture zones: 0 = [0,10]² ∪ [8,14]×[5,12], 1 = [20,30]×[0,10], corridor bin 2.
        let zones = ZoneMap::new(fixture().zones(), fixture().rects()).unwrap();
        TeamBelief::new(
            BeliefConfig::default(),
            zones,
            &[[1.0, 1.0], [25.0, 5.0], [17.0, 5.0]],
        )
        .unwrap()
    }

    #[test]
    fn initial_census() {
        let b = belief();
        assert_eq!(b.occupancy(), &[1, 1, 1]);
        assert_eq!(b.last_seen(), &[NEVER; 3]);
    }

    #[test]
    fn hand_worked_step() {
        let mut b = belief();
        // Human 0 moves from (1,1) to (4,5): L1 = 3 + 4 = 7, stays in zone 0.
        // Human 2 seen by two robots at (21,5) and (23,5): mean (22,5), L1 = 5, corridor → zone 1.
        let r = b
            .update(1, &[det(0, 4.0, 5.0), det(2, 21.0, 5.0), det(2, 23.0, 5.0)])
            .unwrap();
        assert_eq!(r.tracking, 12.0);
        assert_eq!(b.positions()[2], [22.0, 5.0]);
        assert_eq!(b.occupancy(), &[1, 2, 0]);
        assert_eq!(r.occupancy, 2.0); // corridor −1, zone 1 +1
        assert_eq!(r.flow, 0.0); // human 2's first zone: no transition
                                 // Human 1 walks to zone 0: flow[1][0] = 1.
        let r = b.update(2, &[det(1, 5.0, 5.0)]).unwrap();
        assert_eq!(b.flow().counts()[1][0], 1);
        assert_eq!(r.flow, 1.0);
        assert_eq!(b.occupancy(), &[2, 1, 0]);
        assert_eq!(r.occupancy, 2.0);
        assert_eq!(b.last_seen(), &[1, 2, 1]);
        // Nothing seen: zero reward, nothing changes.
        let before = b.clone();
        assert_eq!(b.update(3, &[]).unwrap(), StepReward::default());
        assert_eq!(b, before);
    }

    #[test]
    fn reward_is_clipped() {
        let mut b = belief();
        let r = b.update(1, &[det(0, 29.0, 9.0), det(1, 1.0, 1.0)]).unwrap();
        assert_eq!(r.tracking, 20.0); // 36 + 28 clipped to r_max 20
    }

    #[test]
    fn bad_input_leaves_state_unchanged() {
        let mut b = belief();
        let before = b.clone();
        assert_eq!(
            b.update(1, &[det(0, 4.0, 5.0), det(3, 1.0, 1.0)]),
            Err(BeliefError::UnknownId(3))
        );
        assert_eq!(
            b.update(1, &[det(0, 4.0, 5.0), det(1, f32::NAN, 1.0)]),
            Err(BeliefError::NonFinite(1))
        );
        assert_eq!(
            b.update(1, &[det(0, f32::MAX, 1.0), det(0, f32::MAX, 1.0)]),
            Err(BeliefError::OutOfRange(0))
        );
        assert_eq!(b, before);
    }

    #[test]
    fn construction_errors() {
        let z = ZoneMap::new(fixture().zones(), fixture().rects()).unwrap();
        assert_eq!(
            TeamBelief::<2, 4>::new(BeliefConfig::default(), z.clone(), &[[0.0; 2]; 3])
                .unwrap_err(),
            BeliefError::TooManyHumans(3)
        );
        assert_eq!(
            TeamBelief::<2, 4>::new(BeliefConfig::default(), z, &[[0.0, f32::NAN]]).unwrap_err(),
            BeliefError::NonFinite(0)
        );
    }

    proptest::proptest! {
        /// The occupancy kept per moved human equals a recount of every position, step after
        /// step (positions on, beside and across the fixture's zone edges), for the estimate
        /// and for the truth (`GroundTruth` counts in its own loop).
        #[test]
        fn kept_occupancy_is_a_recount(
            steps in proptest::collection::vec(
                proptest::collection::vec((0u16..3, -2.0f32..32.0, -2.0f32..14.0), 0..5),
                1..40,
            )
        ) {
            let mut b = belief();
            let mut truth = crate::metrics::GroundTruth::<4, 4>::new(
                b.zone_map().clone(),
                b.positions(),
            )
            .unwrap();
            for (t, dets) in steps.iter().enumerate() {
                let dets: heapless::Vec<Detection, 8> =
                    dets.iter().map(|&(id, x, y)| det(id, x.round(), y)).collect();
                b.update(t as u32 + 1, &dets).unwrap();
                let recount = occupancy_counts(b.zone_map(), b.positions());
                proptest::prop_assert_eq!(b.occupancy(), &recount[..b.zone_map().bins()]);
                truth.update(t as u32 + 1, b.positions()).unwrap();
                proptest::prop_assert_eq!(truth.occupancy(), b.occupancy());
            }
        }
    }
}
