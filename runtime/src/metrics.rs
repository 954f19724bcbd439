//! Per-step errors of the team belief against ground truth (DESIGN.md, exact definitions).
//!
//! * tracking: `(1/M) Σ_j ‖p̂ʲ_t − pʲ_t‖₂`, metres;
//! * occupancy: `Σ_z |m̂_t[z] − m_t[z]|` over zones and the corridor bin;
//! * flow: `Σ |m̂_t − m_t|` over the zone-pair matrix, where the true matrix comes from the
//!   same [`FlowTracker`] fed with true positions every step.
//!
//! An episode's score is the mean of each over its steps (the host's scorer does that).
use crate::belief::flow::FlowTracker;
use crate::belief::{l1_counts, BeliefError, TeamBelief};
use crate::config::{MAX_HUMANS, MAX_ZONES, MAX_ZONE_RECTS};
use crate::zone::ZoneMap;
use serde::{Deserialize, Serialize};

/// One step's errors.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct StepErrors {
    /// Mean position error, metres.
    pub tracking: f64,
    /// Occupancy count error.
    pub occupancy: u32,
    /// Flow count error.
    pub flow: u32,
}

/// Mean Euclidean distance between paired positions (0 for none).
pub fn tracking_error(estimate: &[[f32; 2]], truth: &[[f32; 2]]) -> f64 {
    let n = estimate.len().min(truth.len());
    if n == 0 {
        return 0.0;
    }
    let mut s = 0.0f64;
    for (e, t) in estimate.iter().zip(truth) {
        let dx = f64::from(e[0]) - f64::from(t[0]);
        let dy = f64::from(e[1]) - f64::from(t[1]);
        s += libm::sqrt(dx * dx + dy * dy);
    }
    s / n as f64
}

/// The ground truth the errors are measured against: true positions, true occupancy and the
/// true flow matrix built from true zone histories.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundTruth<const M: usize = MAX_HUMANS, const Z: usize = MAX_ZONES> {
    zones: ZoneMap<MAX_ZONE_RECTS, Z>,
    humans: usize,
    positions: [[f32; 2]; M],
    /// Each human's zone at the latest update (`None`: corridor), the one lookup per human
    /// that the occupancy count, the flow tracker and the host's trace and digest all read.
    human_zones: [Option<u8>; M],
    occupancy: [u16; Z],
    flow: FlowTracker<M, Z>,
}

impl<const M: usize, const Z: usize> GroundTruth<M, Z> {
    /// Truth at step 0.
    pub fn new(
        zones: ZoneMap<MAX_ZONE_RECTS, Z>,
        initial: &[[f32; 2]],
    ) -> Result<Self, BeliefError> {
        let mut g = GroundTruth {
            zones,
            humans: 0,
            positions: [[0.0; 2]; M],
            human_zones: [None; M],
            occupancy: [0; Z],
            flow: FlowTracker::default(),
        };
        if initial.len() > M {
            return Err(BeliefError::TooManyHumans(initial.len()));
        }
        g.humans = initial.len();
        g.update(0, initial)?;
        Ok(g)
    }

    /// Moves the truth to step `step`'s true positions (all humans, in id order).
    pub fn update(&mut self, step: u32, positions: &[[f32; 2]]) -> Result<(), BeliefError> {
        if positions.len() != self.humans {
            return Err(BeliefError::InitialLength);
        }
        if let Some(i) = positions
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(BeliefError::NonFinite(i));
        }
        // One zone lookup per human serves the flow tracker, the occupancy count
        // (`occupancy_counts`' rule: a bin beyond the capacity is not counted) and
        // [`GroundTruth::human_zones`].
        self.occupancy = [0; Z];
        for (j, ((slot, z), p)) in self
            .positions
            .iter_mut()
            .zip(self.human_zones.iter_mut())
            .zip(positions)
            .enumerate()
        {
            *slot = *p;
            let zone = self.zones.zone_of(p[0], p[1]);
            *z = zone;
            if let Some(n) = self.occupancy.get_mut(self.zones.bin_of_zone(zone)) {
                *n = n.saturating_add(1);
            }
            self.flow.place(j, zone, step);
        }
        Ok(())
    }

    /// True positions.
    pub fn positions(&self) -> &[[f32; 2]] {
        self.positions.get(..self.humans).unwrap_or(&[])
    }

    /// Each human's true zone (`None`: corridor), in id order: [`ZoneMap::zone_of`] of its
    /// true position.
    pub fn human_zones(&self) -> &[Option<u8>] {
        self.human_zones.get(..self.humans).unwrap_or(&[])
    }

    /// True occupancy (zones then corridor).
    pub fn occupancy(&self) -> &[u16] {
        self.occupancy.get(..self.zones.bins()).unwrap_or(&[])
    }

    /// True flow.
    pub fn flow(&self) -> &FlowTracker<M, Z> {
        &self.flow
    }

    /// This step's errors of a belief against the truth.
    pub fn errors(&self, belief: &TeamBelief<M, Z>) -> StepErrors {
        StepErrors {
            tracking: tracking_error(belief.positions(), self.positions()),
            occupancy: l1_counts(belief.occupancy(), self.occupancy()),
            flow: belief.flow().l1(self.flow.counts()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::BeliefConfig;
    use crate::frame::Detection;
    use crate::zone::tests::fixture;

    #[test]
    fn tracking_error_hand_worked() {
        assert_eq!(
            tracking_error(&[[0.0, 0.0], [1.0, 1.0]], &[[3.0, 4.0], [1.0, 1.0]]),
            2.5
        );
        assert_eq!(tracking_error(&[], &[]), 0.0);
    }

    #[test]
    fn errors_against_truth() {
        let z: ZoneMap<MAX_ZONE_RECTS, 4> =
            ZoneMap::new(fixture().zones(), fixture().rects()).unwrap();
        let start = [[1.0, 1.0], [25.0, 5.0]];
        let mut b: TeamBelief<4, 4> =
            TeamBelief::new(BeliefConfig::default(), z.clone(), &start).unwrap();
        let mut g: GroundTruth<4, 4> = GroundTruth::new(z.clone(), &start).unwrap();
        assert_eq!(g.errors(&b), StepErrors::default());
        assert_eq!(g.human_zones(), [z.zone_of(1.0, 1.0), z.zone_of(25.0, 5.0)]);
        // Truth: human 1 walks through the corridor into zone 0; the team does not see it.
        g.update(1, &[[1.0, 1.0], [17.0, 5.0]]).unwrap();
        assert_eq!(
            g.human_zones(),
            [z.zone_of(1.0, 1.0), None],
            "17, 5 is corridor"
        );
        g.update(2, &[[1.0, 1.0], [5.0, 5.0]]).unwrap();
        assert_eq!(g.human_zones(), [z.zone_of(1.0, 1.0), Some(0)]);
        b.update(2, &[]).unwrap();
        let e = g.errors(&b);
        assert_eq!(e.tracking, 10.0); // (0 + 20) / 2
        assert_eq!(e.occupancy, 2); // zone 0: 1 vs 2, zone 1: 1 vs 0
        assert_eq!(e.flow, 1); // truth has 1→0
                               // Now a robot sees it.
        b.update(
            3,
            &[Detection {
                id: 1,
                x: 5.0,
                y: 5.0,
                heading: 0.0,
                speed: 0.0,
            }],
        )
        .unwrap();
        g.update(3, &[[1.0, 1.0], [5.0, 5.0]]).unwrap();
        assert_eq!(g.errors(&b), StepErrors::default());
    }
}
