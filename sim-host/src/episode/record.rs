//! Records an episode for pictures: trajectories of humans and robots, and the last step's
//! snapshot (who was visible, robot poses).
use super::StepView;
use crate::sensors::camera::Pose;
use crate::world::World;

/// One recorded step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Step number.
    pub step: u32,
    /// Human positions and whether any sensor saw them.
    pub humans: Vec<(f64, f64, bool)>,
    /// Robot poses.
    pub robots: Vec<Pose>,
    /// The team belief's position estimate of each human.
    pub estimates: Vec<(f64, f64)>,
    /// This step's errors: tracking (m), occupancy, flow.
    pub errors: (f64, f64, f64),
}

/// Trajectories and the latest snapshot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recorder {
    /// Per human, its positions at every step.
    pub humans: Vec<Vec<(f64, f64)>>,
    /// Per robot, its positions at every step.
    pub robots: Vec<Vec<(f64, f64)>>,
    /// The latest step.
    pub last: Snapshot,
    /// Every step's snapshot, when [`Recorder::animated`] (the animation's frames).
    pub frames: Vec<Snapshot>,
    keep_frames: bool,
}

impl Recorder {
    /// A recorder that keeps every step's snapshot (for an animation).
    pub fn animated() -> Recorder {
        Recorder {
            keep_frames: true,
            ..Recorder::default()
        }
    }

    /// Records one step (use as the observer of [`super::run_episode_with`]).
    pub fn observe(&mut self, _world: &World, v: &StepView) {
        let t = &v.output.truth;
        self.humans.resize_with(t.humans.len(), Vec::new);
        self.robots.resize_with(t.robots.len(), Vec::new);
        for (tr, h) in self.humans.iter_mut().zip(&t.humans) {
            tr.push((h.x, h.y));
        }
        for (tr, r) in self.robots.iter_mut().zip(&t.robots) {
            tr.push((r.x, r.y));
        }
        self.last = Snapshot {
            step: v.output.step,
            humans: t
                .humans
                .iter()
                .enumerate()
                .map(|(j, h)| (h.x, h.y, t.visible(j)))
                .collect(),
            robots: t.robots.iter().map(|r| r.pose()).collect(),
            estimates: v
                .belief
                .positions()
                .iter()
                .map(|p| (f64::from(p[0]), f64::from(p[1])))
                .collect(),
            errors: (
                v.errors.tracking,
                f64::from(v.errors.occupancy),
                f64::from(v.errors.flow),
            ),
        };
        if self.keep_frames {
            self.frames.push(self.last.clone());
        }
    }
}
