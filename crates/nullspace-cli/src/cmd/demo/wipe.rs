//! The wiping task seen on its surface: tool paths in surface coordinates, and how closely a
//! reproduced path follows the true one and whether it wipes (reaches the target and circles it).

use nalgebra::Vector3;
use nullspace::robot::Robot;
use nullspace::sim::SurfaceConstraint;
use nullspace::{Dataset, Error, Result};
use serde::Serialize;

/// Coordinates on a wiping surface, centred at its wiping target `p_s`: `e1` is the base `x`
/// axis projected onto the plane, `e2 = n × e1`, and the third coordinate the height `nᵀ(t − p_s)`
/// above the plane.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceFrame {
    /// The wiping target `p_s` (origin of the frame).
    pub target: Vector3<f64>,
    /// Unit normal `n`.
    pub normal: Vector3<f64>,
    /// First in-plane axis.
    pub e1: Vector3<f64>,
    /// Second in-plane axis.
    pub e2: Vector3<f64>,
}

impl SurfaceFrame {
    /// The frame of surface `s` (its tilt is at most 20°, so base `x` is never along `n`).
    pub fn of(s: &SurfaceConstraint) -> Self {
        let n = s.n();
        let ex = Vector3::x();
        let e1 = (ex - n * n.dot(&ex)).normalize();
        SurfaceFrame { target: s.target(), normal: n, e1, e2: n.cross(&e1) }
    }

    /// `(e1ᵀd, e2ᵀd, nᵀd)` of `d = t − p_s`.
    pub fn coords(&self, t: &Vector3<f64>) -> [f64; 3] {
        let d = t - self.target;
        [self.e1.dot(&d), self.e2.dot(&d), self.normal.dot(&d)]
    }
}

/// A rollout's tool positions: the recorded states, then the state after the last step.
#[derive(Debug, Clone, Serialize)]
pub struct ToolPath {
    /// Base-frame positions `t` (m), one per state.
    pub world: Vec<[f64; 3]>,
    /// The same in surface coordinates (m).
    pub surface: Vec<[f64; 3]>,
    /// The joint angles of every state (rad).
    #[serde(skip)]
    pub q: Vec<Vec<f64>>,
}

/// The tool path of one rollout `data` (one trajectory, in step order) of `robot`, with time step `dt`.
pub fn tool_path(robot: &Robot, data: &Dataset, dt: f64, frame: &SurfaceFrame) -> Result<ToolPath> {
    let qn = data.q;
    let full =
        data.u_full.as_ref().ok_or_else(|| Error::Invalid("a rollout records its executed actions U_full".into()))?;
    let mut q: Vec<Vec<f64>> = (0..data.len()).map(|i| data.x(i)[..qn].to_vec()).collect();
    if let Some(last) = q.last() {
        let u = &full[(data.len() - 1) * qn..data.len() * qn];
        let end: Vec<f64> = last.iter().zip(u).map(|(a, b)| a + dt * b).collect();
        q.push(end);
    }
    let world: Vec<[f64; 3]> = q.iter().map(|qi| robot.fk(qi).translation.into()).collect();
    let surface = world.iter().map(|w| frame.coords(&Vector3::from(*w))).collect();
    Ok(ToolPath { world, surface, q })
}

/// How a rollout wipes and how far its path is from the true one (lengths in mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathMetrics {
    /// RMS over time of the distance to the true path's tool position at the same step.
    pub rms_to_true_mm: f64,
    /// Largest such distance.
    pub max_to_true_mm: f64,
    /// Height above (or below) the surface at the end, `|nᵀ(t − p_s)|`.
    pub final_off_surface_mm: f64,
    /// Mean in-plane distance to the wiping target over the wiping phase (the second half).
    pub radius_mm: f64,
    /// Signed turns around the target over the wiping phase (positive: anticlockwise about `n`).
    pub turns: f64,
    /// Signed turns of the tool's direction of motion on the surface over the wiping phase: how
    /// much it circles, wherever it does.
    pub heading_turns: f64,
    /// Distance from the target of the mean tool position over the wiping phase: where it circles.
    pub centre_offset_mm: f64,
    /// On the surface (within 1 mm), circling at the wiping radius (within 25 %) and at least half
    /// as many turns as the true policy, in the same sense.
    pub wipes: bool,
}

/// Tolerance on the height above the surface for "on the surface" (m).
const ON_SURFACE: f64 = 1e-3;
/// Tolerance on the circling radius, relative to the wiping radius.
const RADIUS_TOLERANCE: f64 = 0.25;

/// Mean in-plane radius and signed turns over the wiping phase (the second half of the path).
fn circling(path: &ToolPath) -> (f64, f64) {
    let s = &path.surface[path.surface.len() / 2..];
    let radius = s.iter().map(|p| p[0].hypot(p[1])).sum::<f64>() / s.len() as f64;
    let angles: Vec<f64> = s.iter().map(|p| p[1].atan2(p[0])).collect();
    (radius, wrapped_sum(&angles) / (2.0 * std::f64::consts::PI))
}

/// Signed turns of the direction of motion, and the mean in-plane position, over the wiping phase.
fn heading(path: &ToolPath) -> (f64, [f64; 2]) {
    let s = &path.surface[path.surface.len() / 2..];
    let mean =
        [s.iter().map(|p| p[0]).sum::<f64>() / s.len() as f64, s.iter().map(|p| p[1]).sum::<f64>() / s.len() as f64];
    // directions of the steps that move (a standing tool has no heading)
    let dirs: Vec<f64> = s
        .windows(2)
        .filter_map(|w| {
            let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
            (dx.hypot(dy) > 1e-6).then(|| dy.atan2(dx))
        })
        .collect();
    (wrapped_sum(&dirs) / (2.0 * std::f64::consts::PI), mean)
}

/// Sum of the successive differences of angles, each wrapped into `(−π, π]`.
fn wrapped_sum(angles: &[f64]) -> f64 {
    angles
        .windows(2)
        .map(|w| {
            let mut d = w[1] - w[0];
            while d > std::f64::consts::PI {
                d -= 2.0 * std::f64::consts::PI;
            }
            while d <= -std::f64::consts::PI {
                d += 2.0 * std::f64::consts::PI;
            }
            d
        })
        .sum()
}

/// Metrics of `path` against `truth` (same number of steps), for wiping radius `r` (m).
pub fn path_metrics(path: &ToolPath, truth: &ToolPath, r: f64) -> PathMetrics {
    let d: Vec<f64> =
        path.world.iter().zip(&truth.world).map(|(a, b)| (Vector3::from(*a) - Vector3::from(*b)).norm()).collect();
    let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
    let max = d.iter().copied().fold(0.0, f64::max);
    let off = path.surface.last().map_or(f64::NAN, |p| p[2].abs());
    let (radius, turns) = circling(path);
    let (_, true_turns) = circling(truth);
    let (heading_turns, mean) = heading(path);
    let wipes = off < ON_SURFACE
        && (radius - r).abs() < RADIUS_TOLERANCE * r
        && turns * true_turns > 0.0
        && turns.abs() >= 0.5 * true_turns.abs();
    PathMetrics {
        rms_to_true_mm: 1e3 * rms,
        max_to_true_mm: 1e3 * max,
        final_off_surface_mm: 1e3 * off,
        radius_mm: 1e3 * radius,
        turns,
        heading_turns,
        centre_offset_mm: 1e3 * mean[0].hypot(mean[1]),
        wipes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, r: f64, turns: f64, phase: f64) -> ToolPath {
        let surface: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                let a = phase + 2.0 * std::f64::consts::PI * turns * k as f64 / (n - 1) as f64;
                [r * a.cos(), r * a.sin(), 0.0]
            })
            .collect();
        ToolPath { world: surface.clone(), surface, q: Vec::new() }
    }

    #[test]
    fn a_circle_is_measured_by_its_radius_and_turns() {
        // two turns over the whole path: one in the second half
        let c = circle(201, 0.1, 2.0, 0.3);
        let (r, t) = circling(&c);
        assert!((r - 0.1).abs() < 1e-12 && (t - 1.0).abs() < 1e-9, "{r} {t}");
        // the direction of motion turns with the position; one whole turn averages to the centre
        let (h, mean) = heading(&c);
        assert!((h - 1.0).abs() < 0.02 && mean[0].hypot(mean[1]) < 1e-3, "{h} {mean:?}");
        // a circle about another point circles as much, but is off target
        let mut away = c.clone();
        for p in &mut away.surface {
            p[0] += 0.3;
        }
        let m = path_metrics(&away, &c, 0.1);
        assert!((m.heading_turns - 1.0).abs() < 0.02 && (m.centre_offset_mm - 300.0).abs() < 1.0 && !m.wipes);
        let m = path_metrics(&c, &c, 0.1);
        assert_eq!((m.rms_to_true_mm, m.max_to_true_mm), (0.0, 0.0));
        assert!(m.wipes);
        // the same circle half a turn behind: 200 mm apart at every step
        let behind = circle(201, 0.1, 2.0, 0.3 + std::f64::consts::PI);
        let m = path_metrics(&behind, &c, 0.1);
        assert!((m.rms_to_true_mm - 200.0).abs() < 1e-9 && m.wipes);
        // clockwise, too wide, or off the surface: no wiping
        assert!(!path_metrics(&circle(201, 0.1, -2.0, 0.0), &c, 0.1).wipes);
        assert!(!path_metrics(&circle(201, 0.2, 2.0, 0.0), &c, 0.1).wipes);
        let mut lifted = c.clone();
        lifted.surface.last_mut().unwrap()[2] = 0.01;
        assert!(!path_metrics(&lifted, &c, 0.1).wipes);
    }

    #[test]
    fn the_frame_is_orthonormal_and_centred_at_the_target() {
        let s = SurfaceConstraint::tilted(0.3, -0.2, [0.1, -0.2]);
        let f = SurfaceFrame::of(&s);
        for (a, b) in [(f.e1, f.e2), (f.e1, f.normal), (f.e2, f.normal)] {
            assert!(a.dot(&b).abs() < 1e-15);
        }
        assert!((f.e1.norm() - 1.0).abs() < 1e-15 && (f.e2.norm() - 1.0).abs() < 1e-15);
        assert_eq!(f.coords(&s.target()), [0.0, 0.0, 0.0]);
        let up = f.coords(&(s.target() + 0.05 * s.n() + 0.02 * f.e2));
        assert!((up[0]).abs() < 1e-15 && (up[1] - 0.02).abs() < 1e-15 && (up[2] - 0.05).abs() < 1e-15);
    }
}
