//! The tracking camera's visibility function f_vis (paper, "Observation").
//!
//! A target is visible from pose `(p, θ)` when it is within `range`, within ±FoV/2 of the
//! heading, and the K points at fractions `i/(K+1)` of the segment p → target all lie in free
//! cells ([`Grid::sample_points_free`]). The K-point test is the paper's fast approximation of
//! ray tracing: with K = 5 and 10 m range the samples are 1.7 m apart, so a wall thinner than
//! that can be seen through at some angles. That is the paper's model, kept on purpose; raise
//! `camera.occlusion_samples` for a stricter camera.
use crate::map::Grid;
use crate::math;
use crate::scenario::CameraConfig;
use std::f64::consts::{PI, TAU};

/// A pose in the building frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians.
    pub theta: f64,
}

/// Wraps an angle to `(-π, π]`.
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let mut a = a % TAU;
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// The camera model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Range, metres.
    pub range: f64,
    /// Half the field of view, radians.
    pub half_fov: f64,
    /// Occlusion samples K.
    pub samples: usize,
}

impl Camera {
    /// From the scenario's camera section.
    pub fn new(cfg: &CameraConfig) -> Camera {
        Camera {
            range: cfg.range,
            half_fov: 0.5 * cfg.fov_deg.to_radians(),
            samples: cfg.occlusion_samples,
        }
    }

    /// f_vis: whether `target` is visible from `pose`.
    #[inline]
    pub fn sees(&self, grid: &Grid, pose: &Pose, target: (f64, f64)) -> bool {
        let (dx, dy) = (target.0 - pose.x, target.1 - pose.y);
        let d2 = dx * dx + dy * dy;
        if d2 > self.range * self.range {
            return false;
        }
        if d2 > 0.0 && wrap_pi(math::atan2(dy, dx) - pose.theta).abs() > self.half_fov {
            return false;
        }
        grid.sample_points_free((pose.x, pose.y), target, self.samples)
    }

    /// The FoV as a polygon for drawing: the pose, then `rays` points along the FoV's arc, each
    /// cut at the first wall (exact ray cast). This is what a picture shows; visibility itself
    /// is [`Camera::sees`].
    pub fn fov_polygon(&self, grid: &Grid, pose: &Pose, rays: usize) -> Vec<(f64, f64)> {
        let rays = rays.max(2);
        let mut poly = Vec::with_capacity(rays + 1);
        poly.push((pose.x, pose.y));
        for i in 0..rays {
            let a = pose.theta - self.half_fov + 2.0 * self.half_fov * i as f64 / (rays - 1) as f64;
            let d = grid.raycast(pose.x, pose.y, a, self.range);
            poly.push((pose.x + d * math::cos(a), pose.y + d * math::sin(a)));
        }
        poly
    }

    /// Indices of free cells whose centres this camera sees from `pose` (for coverage-based
    /// planners such as FC's greedy placement).
    pub fn visible_cells(&self, grid: &Grid, pose: &Pose) -> Vec<usize> {
        let r = self.range;
        let c = grid.cell;
        let ix0 = ((pose.x - r) / c).floor().max(0.0) as usize;
        let iy0 = ((pose.y - r) / c).floor().max(0.0) as usize;
        let ix1 = (((pose.x + r) / c).ceil() as usize).min(grid.nx);
        let iy1 = (((pose.y + r) / c).ceil() as usize).min(grid.ny);
        let mut out = Vec::new();
        for iy in iy0..iy1 {
            for ix in ix0..ix1 {
                let idx = iy * grid.nx + ix;
                if grid.free_at(idx) && self.sees(grid, pose, grid.centre(idx)) {
                    out.push(idx);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 20 × 10 m open box with a wall column at x ∈ [10, 10.25), y < 6.
    fn grid() -> Grid {
        let (nx, ny, c) = (80, 40, 0.25);
        let mut free = vec![true; nx * ny];
        for iy in 0..24 {
            free[iy * nx + 40] = false;
        }
        Grid::from_free(nx, ny, c, free)
    }

    fn cam() -> Camera {
        Camera::new(&CameraConfig::default())
    }

    #[test]
    fn visibility_cases() {
        let g = grid();
        let c = cam();
        let p = Pose {
            x: 5.0,
            y: 3.0,
            theta: 0.0,
        };
        // Inside: 4 m ahead.
        assert!(c.sees(&g, &p, (9.0, 3.0)));
        // Behind a wall: samples at x = 6, 7, 8, 9, 10 — the last is in the wall.
        assert!(!c.sees(&g, &p, (11.0, 3.0)));
        // The K-point approximation (paper): to (13, 3) the samples at 9.0 and 10.33 straddle
        // the 0.25 m wall, so K = 5 sees through it, while a dense camera does not.
        assert!(c.sees(&g, &p, (13.0, 3.0)));
        let dense = Camera { samples: 100, ..c };
        assert!(!dense.sees(&g, &p, (13.0, 3.0)));
        // Outside the FoV: 46° off the heading.
        let a = 46f64.to_radians();
        assert!(!c.sees(&g, &p, (5.0 + 3.0 * math::cos(a), 3.0 + 3.0 * math::sin(a))));
        // Just inside the FoV: 44°.
        let a = 44f64.to_radians();
        assert!(c.sees(&g, &p, (5.0 + 3.0 * math::cos(a), 3.0 + 3.0 * math::sin(a))));
        // Beyond range.
        let far = Pose {
            x: 11.0,
            y: 8.0,
            theta: 0.0,
        };
        assert!(c.sees(&g, &far, (19.9, 8.0)));
        let far = Pose {
            x: 1.0,
            y: 8.0,
            theta: 0.0,
        };
        assert!(!c.sees(&g, &far, (11.5, 8.0)));
        // Heading matters: facing away.
        let back = Pose { theta: PI, ..p };
        assert!(!c.sees(&g, &back, (9.0, 3.0)));
        assert!(c.sees(&g, &back, (1.0, 3.0)));
    }

    #[test]
    fn wrap() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn fov_polygon_stops_at_walls() {
        let g = grid();
        let poly = cam().fov_polygon(
            &g,
            &Pose {
                x: 5.0,
                y: 3.0,
                theta: 0.0,
            },
            31,
        );
        assert_eq!(poly.len(), 32);
        // The central ray stops at the wall face x = 10.
        let mid = poly[16];
        assert!((mid.0 - 10.0).abs() < 1e-9, "{mid:?}");
        let dense = Camera {
            samples: 100,
            ..cam()
        };
        let cells = dense.visible_cells(
            &g,
            &Pose {
                x: 5.0,
                y: 3.0,
                theta: 0.0,
            },
        );
        assert!(!cells.is_empty());
        assert!(cells
            .iter()
            .all(|&i| g.centre(i).0 < 10.0 || g.centre(i).1 > 6.0));
    }
}
