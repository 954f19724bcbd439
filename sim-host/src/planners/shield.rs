//! The wall shield on the host: the runtime's [`cisense_runtime::shield`] — the code a robot
//! runs between its policy and its wheels — built from a site's occupancy grid and the
//! scenario's robots ([`for_site`]), and [`safe`], the same test on the world's own f64
//! kinematics (the WS-D teacher's, and the reference the runtime's prediction is tested
//! against).
//!
//! Why a shield: the learned policy chooses among 9 discrete actions from 16 LiDAR beams and
//! was never told the contact rule; the shipped one drives into walls on ≈ 4 % of robot-steps
//! (each contact stops the robot dead; the discarded `behaviour` probe counted them: `git show c02cf12:sim-host/examples/behaviour.rs`), while every
//! baseline plans on the building map and touches none. The shield gives the robot that map
//! for safety only: the greedy action is kept when holding it one step and braking keeps the
//! robot clear, else the most likely safe joint action, else stop. It reads the robot's own
//! frame (pose and speed), not the world's truth. It is not learned and not in the blob.
use super::Command;
use crate::map::Grid;
use crate::robots::{Kinematics, RobotState};
use crate::scenario::Scenario;
use cisense_runtime::shield::{self as rt, Shield, ShieldError, WallMap};
use cisense_runtime::Action;

/// Steps of braking after the held action that must stay clear too (the runtime's).
pub const BRAKE_STEPS: usize = rt::BRAKE_STEPS;

/// The runtime's shield for a site: the grid as a wall bitmap, the scenario's kinematics.
pub fn for_site(grid: &Grid, scenario: &Scenario) -> Result<Shield, ShieldError> {
    let dim = |n: usize| u16::try_from(n).map_err(|_| ShieldError::MapTooLarge(u32::MAX));
    let mut map = WallMap::new(dim(grid.nx)?, dim(grid.ny)?, grid.cell as f32)?;
    for iy in 0..grid.ny {
        for ix in 0..grid.nx {
            if !grid.free_cell(ix as i64, iy as i64) {
                map.set_wall(ix as u16, iy as u16)?;
            }
        }
    }
    let r = &scenario.robots;
    let kin = rt::Kinematics::new(
        scenario.episode.dt as f32,
        r.speeds.map(|v| v as f32),
        r.turn_rates.map(|v| v as f32),
        r.max_speed as f32,
        r.max_accel as f32,
        r.radius as f32,
    )?;
    Ok(Shield { map, kin })
}

/// Whether holding `a` for one step and then braking for [`BRAKE_STEPS`] keeps the robot
/// clear of walls (the world's step, so the world's contact rule).
pub fn safe(kin: &Kinematics, grid: &Grid, s: RobotState, a: Action) -> bool {
    let mut s = s;
    let (v, d) = kin.resolve(&Command::Discrete(a));
    kin.step(&mut s, v, d, grid);
    let (b, _) = kin.resolve(&Command::STILL);
    for _ in 0..BRAKE_STEPS {
        if s.contact {
            return false;
        }
        kin.step(&mut s, b, 0.0, grid);
    }
    !s.contact
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::rng::stream;
    use crate::world::Site;
    use cisense_runtime::Frame;
    use rand_core::RngCore;

    #[test]
    fn the_runtimes_prediction_agrees_with_the_world() {
        // Random free states near walls of the default building, every action: the runtime's
        // f32 prediction must give the world's f64 answer (rounding may flip a borderline case).
        let sc = Scenario::default();
        let site = Site::generate(&sc).unwrap();
        let grid = &site.map.grid;
        let shield = for_site(grid, &sc).unwrap();
        let kin = Kinematics::new(&sc.robots, sc.episode.dt);
        let mut rng = stream(7, "test.shield");
        let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut cases, mut agree, mut unsafe_cases) = (0, 0, 0);
        while cases < 20_000 {
            let (x, y) = (unit() * sc.map.width, unit() * sc.map.height);
            let wd = grid.wall_distance(x, y);
            // States the world produces: the disc clear of the walls.
            let exact = grid.exact_wall_distance(x, y, 1.0);
            if !(grid.is_free(x, y) && exact >= sc.robots.radius && wd < 4.0) {
                continue;
            }
            let s = RobotState {
                x,
                y,
                theta: unit() * std::f64::consts::TAU,
                v: (unit() * 3.0).floor().min(2.0),
                contact: false,
            };
            let f = Frame {
                x: x as f32,
                y: y as f32,
                heading: s.theta as f32,
                speed: s.v as f32,
                ..Frame::default()
            };
            for k in 0..9u8 {
                let a = Action::from_joint(k).unwrap();
                let world = safe(&kin, grid, s, a);
                cases += 1;
                let predicted = shield.safe(rt::State::of(&f), a);
                agree += usize::from(world == predicted);
                if world != predicted {
                    eprintln!("disagree: {s:?} {a:?} world {world} shield {predicted}");
                }
                unsafe_cases += usize::from(!world);
            }
        }
        assert!(
            unsafe_cases > 2_000,
            "the sample should hold unsafe actions ({unsafe_cases})"
        );
        eprintln!("shield agreement {agree} of {cases} ({unsafe_cases} unsafe)");
        // The f32 prediction from the frame could flip a case within rounding of touching; none
        // of this sample is (20 007 of 20 007 since the exact disc rule).
        assert_eq!(agree, cases, "agreement {agree} of {cases}");
    }

    #[test]
    fn a_map_too_large_for_the_bitmap_is_an_error() {
        let mut sc = Scenario::default();
        sc.map.width = 200.0;
        let grid = Grid::from_free(800, 160, 0.25, vec![true; 800 * 160]);
        assert!(matches!(
            for_site(&grid, &sc),
            Err(ShieldError::MapTooLarge(_))
        ));
    }
}
