//! The 2D LiDAR: `rays` beams over 360°, beam `k` at `heading + 2πk/rays` (beam 0 along the
//! heading, counter-clockwise, as `cisense_runtime::config::LIDAR_RAYS` documents), each the
//! exact distance on the occupancy grid to the first wall cell's boundary (Amanatides–Woo
//! traversal, the same as [`Grid::raycast`]), capped at `range`. No noise: the paper gives the
//! LiDAR none.
//!
//! The beam directions are rotated from precomputed offsets (one `sin_cos` per scan, not one
//! per beam); each beam is [`Grid::raycast_dir`], the grid's one exact cell walk (tested against
//! analytic distances). Empty-space skipping with the wall-distance field
//! was tried and measured slower on the default map (rooms are small relative to the 10 m range
//! and most beams run near walls), so it is not used.
use crate::map::Grid;
use crate::math;
use crate::scenario::LidarConfig;
use crate::sensors::camera::Pose;
use cisense_runtime::config::LIDAR_RAYS;

/// The LiDAR model.
#[derive(Clone, Debug, PartialEq)]
pub struct Lidar {
    /// Range, metres.
    pub range: f64,
    /// `(cos, sin)` of each beam's offset from the heading.
    offsets: [(f64, f64); LIDAR_RAYS],
}

impl Lidar {
    /// From the scenario (`rays` must equal `LIDAR_RAYS`; the scenario validates that).
    pub fn new(cfg: &LidarConfig) -> Lidar {
        let mut offsets = [(1.0, 0.0); LIDAR_RAYS];
        for (k, o) in offsets.iter_mut().enumerate() {
            let a = std::f64::consts::TAU * k as f64 / LIDAR_RAYS as f64;
            *o = (math::cos(a), math::sin(a));
        }
        Lidar {
            range: cfg.range,
            offsets,
        }
    }

    /// The angle of beam `k` from the pose.
    pub fn beam_angle(&self, pose: &Pose, k: usize) -> f64 {
        pose.theta + std::f64::consts::TAU * k as f64 / LIDAR_RAYS as f64
    }

    /// One scan from `pose` into `out` (metres, `[0, range]`).
    pub fn scan(&self, grid: &Grid, pose: &Pose, out: &mut [f32; LIDAR_RAYS]) {
        let (s, c) = math::sin_cos(pose.theta);
        for (o, r) in self.offsets.iter().zip(out.iter_mut()) {
            let dx = c * o.0 - s * o.1;
            let dy = s * o.0 + c * o.1;
            let d = grid.raycast_dir(pose.x, pose.y, dx, dy, self.range);
            *r = (d as f32).clamp(0.0, self.range as f32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// A 20 × 10 m box (walls one cell thick all round) with a pillar [12, 13) × [4, 6).
    fn room() -> Grid {
        let (nx, ny, c) = (80usize, 40usize, 0.25);
        let mut free = vec![true; nx * ny];
        for iy in 0..ny {
            for ix in 0..nx {
                let (x, y) = ((ix as f64 + 0.5) * c, (iy as f64 + 0.5) * c);
                let border = ix == 0 || iy == 0 || ix == nx - 1 || iy == ny - 1;
                let pillar = (12.0..13.0).contains(&x) && (4.0..6.0).contains(&y);
                free[iy * nx + ix] = !(border || pillar);
            }
        }
        Grid::from_free(nx, ny, c, free)
    }

    fn lidar(range: f64) -> Lidar {
        Lidar::new(&LidarConfig {
            range,
            rays: LIDAR_RAYS,
        })
    }

    #[test]
    fn analytic_distances_in_a_box() {
        let g = room();
        let l = lidar(30.0);
        let mut out = [0.0f32; LIDAR_RAYS];
        // At (5, 5) facing +x: walls' inner faces at x = 0.25, 19.75, y = 0.25, 9.75;
        // the pillar's face at x = 12.
        let pose = Pose {
            x: 5.0,
            y: 5.0,
            theta: 0.0,
        };
        l.scan(&g, &pose, &mut out);
        let expect = |k: usize| -> f64 {
            let a = 2.0 * PI * k as f64 / LIDAR_RAYS as f64;
            let (c, s) = (math::cos(a), math::sin(a));
            let mut best = f64::INFINITY;
            // Box faces.
            if c > 1e-12 {
                best = best.min((19.75 - 5.0) / c);
            }
            if c < -1e-12 {
                best = best.min((0.25 - 5.0) / c);
            }
            if s > 1e-12 {
                best = best.min((9.75 - 5.0) / s);
            }
            if s < -1e-12 {
                best = best.min((0.25 - 5.0) / s);
            }
            // Pillar's left face x = 12 for 4 <= y < 6.
            if c > 1e-12 {
                let t = 7.0 / c;
                let y = 5.0 + t * s;
                if (4.0..6.0).contains(&y) {
                    best = best.min(t);
                }
            }
            best.min(30.0)
        };
        for k in 0..LIDAR_RAYS {
            let e = expect(k);
            assert!(
                (f64::from(out[k]) - e).abs() < 1e-4,
                "beam {k}: {} vs {e}",
                out[k]
            );
        }
        assert!(
            (out[0] - 7.0).abs() < 1e-6,
            "beam 0 along the heading hits the pillar"
        );
        assert!(
            (out[4] - 4.75).abs() < 1e-6,
            "beam 4 is 90° counter-clockwise"
        );
        // Range cap.
        let short = lidar(2.0);
        short.scan(&g, &pose, &mut out);
        assert!(out.iter().all(|&r| r == 2.0));
        // Turning the robot by 90° rotates the scan by four beams.
        let mut turned = [0.0f32; LIDAR_RAYS];
        l.scan(&g, &pose, &mut out);
        l.scan(
            &g,
            &Pose {
                theta: FRAC_PI_2,
                ..pose
            },
            &mut turned,
        );
        for k in 0..LIDAR_RAYS {
            assert!((turned[k] - out[(k + 4) % LIDAR_RAYS]).abs() < 1e-4);
        }
    }

    #[test]
    fn matches_grid_raycast_on_the_default_map() {
        let s = Scenario::default();
        let map = crate::map::generate(&s.map).unwrap();
        let g = &map.grid;
        let l = lidar(s.lidar.range);
        let mut out = [0.0f32; LIDAR_RAYS];
        let mut rng = crate::scenario::rng::stream(3, "test.lidar");
        let mut n = 0;
        while n < 2000 {
            let x = crate::humans::chain::uniform(&mut rng, 0.0, s.map.width);
            let y = crate::humans::chain::uniform(&mut rng, 0.0, s.map.height);
            if !g.is_free(x, y) {
                continue;
            }
            n += 1;
            let pose = Pose {
                x,
                y,
                theta: crate::humans::chain::uniform(&mut rng, 0.0, 2.0 * PI),
            };
            l.scan(g, &pose, &mut out);
            for (k, r) in out.iter().enumerate() {
                let reference = g.raycast(x, y, l.beam_angle(&pose, k), l.range);
                assert!(
                    (f64::from(*r) - reference).abs() < 1e-4,
                    "pose {pose:?} beam {k}: {r} vs {reference}"
                );
            }
        }
    }

    #[test]
    #[ignore = "timing, run by hand"]
    fn timing() {
        let s = Scenario::default();
        let map = crate::map::generate(&s.map).unwrap();
        let g = &map.grid;
        let l = lidar(s.lidar.range);
        let mut rng = crate::scenario::rng::stream(3, "test.lidar");
        let mut poses = Vec::new();
        while poses.len() < 1000 {
            let x = crate::humans::chain::uniform(&mut rng, 0.0, s.map.width);
            let y = crate::humans::chain::uniform(&mut rng, 0.0, s.map.height);
            if g.wall_distance(x, y) > 0.3 {
                poses.push(Pose {
                    x,
                    y,
                    theta: x * 7.0,
                });
            }
        }
        let mut out = [0.0f32; LIDAR_RAYS];
        let mut sink = 0.0;
        let t = std::time::Instant::now();
        for _ in 0..100 {
            for p in &poses {
                l.scan(g, p, &mut out);
                sink += out[3];
            }
        }
        let fast = t.elapsed().as_secs_f64() / 1e5;
        let mut steps = 0.0;
        for p in &poses {
            l.scan(g, p, &mut out);
            for (k, r) in out.iter().enumerate() {
                let a = l.beam_angle(p, k);
                steps += f64::from(*r) * (a.cos().abs() + a.sin().abs()) / g.cell;
            }
        }
        eprintln!(
            "cells per beam {:.1}",
            steps / (poses.len() * LIDAR_RAYS) as f64
        );
        let t = std::time::Instant::now();
        for _ in 0..100 {
            for p in &poses {
                for k in 0..LIDAR_RAYS {
                    sink += g.raycast(p.x, p.y, l.beam_angle(p, k), l.range) as f32;
                }
            }
        }
        let reference = t.elapsed().as_secs_f64() / 1e5;
        eprintln!(
            "scan: {:.0} ns, per-beam Grid::raycast {:.0} ns ({sink})",
            fast * 1e9,
            reference * 1e9
        );
    }
}
