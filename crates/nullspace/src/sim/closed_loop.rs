//! Closed loop on a wiping surface (docs/policy.md, "Closed loop"): a policy, learnt or true, drives
//! the simulated arm, `q̇ = A⁺b + N π(x)` (thesis eq. 2.2), and its tool path is seen on the
//! surface and compared with the true policy's from the same start: the distance between the two
//! paths step by step, whether it wipes (reaches the target and circles it at the wiping
//! radius), and how well the surface constraint holds (contact, orthogonality of the tool to the
//! normal, and, with a learnt `Ñ`, how much of the null-space action leaks into the constrained
//! directions).

use super::constraint::SurfaceConstraint;
use super::learnt::Projection;
use super::policy::NullSpacePolicy;
use super::rollout::{Rollout, RolloutLabels};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Coordinates on a wiping surface, centred at its wiping target `p_s`: `e1` is the base `x`
/// axis projected onto the plane, `e2 = n × e1`, and the third coordinate the height `nᵀ(t − p_s)`
/// above the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToolPath {
    /// Base-frame positions `t` (m), one per state.
    pub world: Vec<[f64; 3]>,
    /// The same in surface coordinates (m).
    pub surface: Vec<[f64; 3]>,
    /// The joint angles of every state (rad).
    #[serde(skip)]
    pub q: Vec<Vec<f64>>,
    /// The orthogonality error of every state: `‖(nᵀx_T, nᵀy_T)‖`, the components of the normal
    /// along the tool's `x` and `y` axes, which the surface constraint sets to zero (thesis §3.3,
    /// "the angles between the normal and the two orientation vectors should be 90°"); it is the
    /// sine of the angle between the tool's `z` axis and `n`.
    pub tilt: Vec<f64>,
    /// The null-space leak of the rollout, `√(Σ_n ‖(I − N_n) u_n‖² / Σ_n ‖u_n‖²)`: the share of the
    /// executed null-space actions `u_n` that lies in the true constraint's row space (`N_n` its
    /// true projection); rounding for the true `N`, the error of a learnt `Ñ` otherwise. `None`
    /// for a path built from joint angles alone.
    pub leak: Option<f64>,
}

impl ToolPath {
    /// The tool path of joint angles `q` (one configuration per state) of `robot`, on `frame`.
    pub fn of_joints(robot: &Robot, q: Vec<Vec<f64>>, frame: &SurfaceFrame) -> Self {
        let poses: Vec<_> = q.iter().map(|qi| robot.fk(qi)).collect();
        let world: Vec<[f64; 3]> = poses.iter().map(|p| p.translation.into()).collect();
        let surface = world.iter().map(|w| frame.coords(&Vector3::from(*w))).collect();
        let tilt = poses.iter().map(|p| frame.normal.dot(&p.x_axis()).hypot(frame.normal.dot(&p.y_axis()))).collect();
        ToolPath { world, surface, q, tilt, leak: None }
    }
}

/// `√(Σ_n ‖(I − N_n) u_n‖² / Σ_n ‖u_n‖²)` of `data`'s `U` and true projections `N` (see
/// [`ToolPath::leak`]); `None` without `N` or when every `u_n` is zero.
pub fn null_space_leak(data: &Dataset) -> Option<f64> {
    let n = data.n.as_ref()?;
    let q = data.q;
    let (mut out, mut all) = (0.0, 0.0);
    for i in 0..data.len() {
        let u = DVector::from_column_slice(&data.u[i * q..(i + 1) * q]);
        let ni = DMatrix::from_row_slice(q, q, &n[i * q * q..(i + 1) * q * q]);
        out += (&u - ni * &u).norm_squared();
        all += u.norm_squared();
    }
    (all > 0.0).then(|| (out / all).sqrt())
}

/// The tool path of one rollout `data` (one trajectory, in step order) of `robot` with time step
/// `dt`: its states, then `q + dt · u_full` of the last one.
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
    let mut path = ToolPath::of_joints(robot, q, frame);
    path.leak = null_space_leak(data);
    Ok(path)
}

/// How a rollout wipes and how far its path is from the true one (lengths in mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathMetrics {
    /// Mean over time of the distance to the true path's tool position at the same step.
    pub mean_to_true_mm: f64,
    /// RMS over time of that distance.
    pub rms_to_true_mm: f64,
    /// Largest such distance.
    pub max_to_true_mm: f64,
    /// Height above (or below) the surface at the end, `|nᵀ(t − p_s)|`.
    pub final_off_surface_mm: f64,
    /// Contact error: the mean height `|nᵀ(t − p_s)|` over the wiping phase (the second half).
    #[serde(default)]
    pub contact_mm: f64,
    /// Orthogonality error: the mean over the wiping phase of the angle between the tool's `z`
    /// axis and the normal, `asin ‖(nᵀx_T, nᵀy_T)‖` (degrees; [`ToolPath::tilt`]).
    #[serde(default)]
    pub orthogonality_deg: f64,
    /// The path's null-space leak ([`ToolPath::leak`]), when known.
    #[serde(default)]
    pub null_space_leak: Option<f64>,
    /// Mean in-plane distance to the wiping target over the wiping phase (the second half).
    pub radius_mm: f64,
    /// The same of the true path.
    pub true_radius_mm: f64,
    /// `|radius − true radius| / true radius`.
    pub radius_error: f64,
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
pub const ON_SURFACE: f64 = 1e-3;
/// Tolerance on the circling radius, relative to the wiping radius.
pub const RADIUS_TOLERANCE: f64 = 0.25;

/// The wiping phase: the second half of the path.
fn wiping_phase(path: &ToolPath) -> &[[f64; 3]] {
    &path.surface[path.surface.len() / 2..]
}

/// Mean in-plane radius and signed turns over the wiping phase.
fn circling(path: &ToolPath) -> (f64, f64) {
    let s = wiping_phase(path);
    if s.is_empty() {
        return (f64::NAN, 0.0);
    }
    let radius = s.iter().map(|p| p[0].hypot(p[1])).sum::<f64>() / s.len() as f64;
    let angles: Vec<f64> = s.iter().map(|p| p[1].atan2(p[0])).collect();
    (radius, wrapped_sum(&angles) / (2.0 * PI))
}

/// Signed turns of the direction of motion, and the mean in-plane position, over the wiping phase.
fn heading(path: &ToolPath) -> (f64, [f64; 2]) {
    let s = wiping_phase(path);
    let n = s.len().max(1) as f64;
    let mean = [s.iter().map(|p| p[0]).sum::<f64>() / n, s.iter().map(|p| p[1]).sum::<f64>() / n];
    // directions of the steps that move (a standing tool has no heading)
    let dirs: Vec<f64> = s
        .windows(2)
        .filter_map(|w| {
            let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
            (dx.hypot(dy) > 1e-6).then(|| dy.atan2(dx))
        })
        .collect();
    (wrapped_sum(&dirs) / (2.0 * PI), mean)
}

/// Sum of the successive differences of angles, each wrapped into `(−π, π]`.
fn wrapped_sum(angles: &[f64]) -> f64 {
    angles
        .windows(2)
        .map(|w| {
            let d = (w[1] - w[0]).rem_euclid(2.0 * PI);
            if d > PI {
                d - 2.0 * PI
            } else {
                d
            }
        })
        .sum()
}

/// Metrics of `path` against `truth` (compared step by step over the shorter of the two), for
/// wiping radius `r` (m).
pub fn path_metrics(path: &ToolPath, truth: &ToolPath, r: f64) -> PathMetrics {
    let d: Vec<f64> =
        path.world.iter().zip(&truth.world).map(|(a, b)| (Vector3::from(*a) - Vector3::from(*b)).norm()).collect();
    let n = d.len().max(1) as f64;
    let mean = d.iter().sum::<f64>() / n;
    let rms = (d.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let max = d.iter().copied().fold(0.0, f64::max);
    let off = path.surface.last().map_or(f64::NAN, |p| p[2].abs());
    let phase = wiping_phase(path);
    let contact = phase.iter().map(|p| p[2].abs()).sum::<f64>() / phase.len().max(1) as f64;
    let tilts = &path.tilt[path.tilt.len() / 2..];
    let orthogonality = tilts.iter().map(|t| t.min(1.0).asin().to_degrees()).sum::<f64>() / tilts.len().max(1) as f64;
    let (radius, turns) = circling(path);
    let (true_radius, true_turns) = circling(truth);
    let (heading_turns, centre) = heading(path);
    let wipes = off < ON_SURFACE
        && (radius - r).abs() < RADIUS_TOLERANCE * r
        && turns * true_turns > 0.0
        && turns.abs() >= 0.5 * true_turns.abs();
    PathMetrics {
        mean_to_true_mm: 1e3 * mean,
        rms_to_true_mm: 1e3 * rms,
        max_to_true_mm: 1e3 * max,
        final_off_surface_mm: 1e3 * off,
        contact_mm: 1e3 * contact,
        orthogonality_deg: orthogonality,
        null_space_leak: path.leak,
        radius_mm: 1e3 * radius,
        true_radius_mm: 1e3 * true_radius,
        radius_error: (radius - true_radius).abs() / true_radius,
        turns,
        heading_turns,
        centre_offset_mm: 1e3 * centre[0].hypot(centre[1]),
        wipes,
    }
}

/// A closed-loop set-up: the arm, the surface it wipes, the true policy to compare with (wiping at
/// `radius`), and the length of every rollout (noise free, [`super::rollout::SUBSTEPS`] Euler
/// substeps per recorded step).
#[derive(Clone, Copy)]
pub struct ClosedLoop<'a> {
    /// The arm.
    pub robot: &'a Robot,
    /// The surface constraint and its task-space policy `b`.
    pub surface: &'a SurfaceConstraint,
    /// The true policy.
    pub truth: &'a dyn NullSpacePolicy,
    /// The true policy's wiping radius `r` (m).
    pub radius: f64,
    /// Recorded steps per rollout.
    pub steps: usize,
    /// Time step (s).
    pub dt: f64,
}

impl ClosedLoop<'_> {
    /// Drives `policy` from `q0` and returns its tool path.
    pub fn drive(&self, policy: &dyn NullSpacePolicy, q0: &[f64]) -> Result<ToolPath> {
        self.drive_projected(policy, None, q0)
    }

    /// Drives `policy` from `q0` with `projection` (a learnt `Ñ`) executed in place of the
    /// surface's true `N` when given, `u = A⁺b + Ñ π(x)`, and returns its tool path.
    pub fn drive_projected(
        &self,
        policy: &dyn NullSpacePolicy,
        projection: Option<&dyn Projection>,
        q0: &[f64],
    ) -> Result<ToolPath> {
        // noise free: the stream is never drawn from
        let mut rng = crate::rng::stream(0, &[]);
        let mut r = Rollout::new(self.robot, policy, self.surface).steps(self.steps).dt(self.dt);
        if let Some(p) = projection {
            r = r.projection(p);
        }
        let d = r.run(q0, RolloutLabels::default(), &mut rng)?;
        tool_path(self.robot, &d, self.dt, &SurfaceFrame::of(self.surface))
    }

    /// Drives `policy` and the true policy from every start pose in `starts` and compares them
    /// ([`path_metrics`]). An error of the true policy's rollout is returned; one of `policy`'s is
    /// recorded in its [`Comparison`].
    pub fn compare(&self, policy: &dyn NullSpacePolicy, starts: &[Vec<f64>]) -> Result<Vec<Comparison>> {
        self.compare_projected(policy, None, starts)
    }

    /// [`ClosedLoop::compare`] with `projection` executed for `policy` (the true policy keeps the
    /// true `N`).
    pub fn compare_projected(
        &self,
        policy: &dyn NullSpacePolicy,
        projection: Option<&dyn Projection>,
        starts: &[Vec<f64>],
    ) -> Result<Vec<Comparison>> {
        starts
            .iter()
            .map(|q0| {
                let truth = self.drive(self.truth, q0)?;
                Ok(self.compare_projected_with(policy, projection, q0, truth))
            })
            .collect()
    }

    /// Drives `policy` from `q0` and compares it with `truth`, the true policy's path from there.
    pub fn compare_with(&self, policy: &dyn NullSpacePolicy, q0: &[f64], truth: ToolPath) -> Comparison {
        self.compare_projected_with(policy, None, q0, truth)
    }

    /// [`ClosedLoop::compare_with`] with `projection` executed for `policy`.
    pub fn compare_projected_with(
        &self,
        policy: &dyn NullSpacePolicy,
        projection: Option<&dyn Projection>,
        q0: &[f64],
        truth: ToolPath,
    ) -> Comparison {
        let path = self.drive_projected(policy, projection, q0).map_err(|e| e.to_string());
        let metrics = path.as_ref().ok().map(|p| path_metrics(p, &truth, self.radius));
        Comparison { truth, path, metrics }
    }
}

/// One closed-loop comparison from one start pose: the true policy's path, the policy's (or why it
/// failed), and the metrics of the one against the other.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The true policy's tool path.
    pub truth: ToolPath,
    /// The compared policy's tool path, or the error that ended its rollout (e.g. divergence).
    pub path: std::result::Result<ToolPath, String>,
    /// [`path_metrics`] of `path` against `truth`, when it finished.
    pub metrics: Option<PathMetrics>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Wiping, DT};

    fn circle(n: usize, r: f64, turns: f64, phase: f64) -> ToolPath {
        let surface: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                let a = phase + 2.0 * PI * turns * k as f64 / (n - 1) as f64;
                [r * a.cos(), r * a.sin(), 0.0]
            })
            .collect();
        let tilt = vec![0.0; n];
        ToolPath { world: surface.clone(), surface, q: Vec::new(), tilt, leak: None }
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
        // a path equal to the truth is 0 mm from it and has its radius exactly
        let m = path_metrics(&c, &c, 0.1);
        assert_eq!((m.mean_to_true_mm, m.rms_to_true_mm, m.max_to_true_mm, m.radius_error), (0.0, 0.0, 0.0, 0.0));
        assert!(m.wipes && (m.radius_mm - 100.0).abs() < 1e-9);
        // the same circle half a turn behind: 200 mm apart at every step, at the same radius
        let behind = circle(201, 0.1, 2.0, 0.3 + PI);
        let m = path_metrics(&behind, &c, 0.1);
        assert!((m.rms_to_true_mm - 200.0).abs() < 1e-9 && (m.mean_to_true_mm - 200.0).abs() < 1e-9 && m.wipes);
        assert!(m.radius_error < 1e-12);
        // a circle of radius 0.11 about the target: 10 % off the true radius, 10 mm from it at every step
        let wide = circle(201, 0.11, 2.0, 0.3);
        let m = path_metrics(&wide, &c, 0.1);
        assert!((m.radius_error - 0.1).abs() < 1e-9 && (m.mean_to_true_mm - 10.0).abs() < 1e-9, "{m:?}");
        // clockwise, too wide, or off the surface: no wiping
        assert!(!path_metrics(&circle(201, 0.1, -2.0, 0.0), &c, 0.1).wipes);
        assert!(!path_metrics(&circle(201, 0.2, 2.0, 0.0), &c, 0.1).wipes);
        let mut lifted = c.clone();
        lifted.surface.last_mut().unwrap()[2] = 0.01;
        assert!(!path_metrics(&lifted, &c, 0.1).wipes);
    }

    #[test]
    fn angle_differences_wrap_into_a_half_turn() {
        assert!((wrapped_sum(&[3.0, -3.0]) - (2.0 * PI - 6.0)).abs() < 1e-12);
        assert!((wrapped_sum(&[-3.0, 3.0]) + (2.0 * PI - 6.0)).abs() < 1e-12);
        assert_eq!(wrapped_sum(&[0.5]), 0.0);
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

    /// The true wiping policy from q0 reaches the surface and circles its target near the radius
    /// it is built with (its weak radial gain K_r = 0.1 leaves it inside, at about 80 mm over 15 s);
    /// compared with itself it is 0 mm away.
    #[test]
    fn the_true_policy_wipes_at_its_radius() {
        let robot = Robot::lwr3();
        let s = SurfaceConstraint::tilted(0.1, -0.15, [0.05, -0.1]);
        let w = Wiping::default();
        let q0 = crate::sim::recipe::Q0.to_vec();
        let cl = ClosedLoop { robot: &robot, surface: &s, truth: &w, radius: w.radius, steps: 300, dt: DT };
        let c = cl.compare(&w, &[q0]).unwrap();
        let m = c[0].metrics.unwrap();
        assert_eq!(m.mean_to_true_mm, 0.0);
        assert!(m.wipes, "{m:?}");
        assert!((m.radius_mm - 100.0).abs() < 25.0 && m.final_off_surface_mm < 1.0, "{m:?}");
        assert!(m.turns < -0.5 && m.centre_offset_mm < 30.0, "{m:?}");
        assert_eq!(c[0].truth.world.len(), 301);
        // the constraint holds while it wipes: in contact, tool normal to the surface, and the true
        // N leaks nothing of the null-space action into the constrained directions
        assert!(m.contact_mm < 1.0 && m.orthogonality_deg < 0.5, "{m:?}");
        assert!(m.null_space_leak.unwrap() < 1e-10, "{m:?}");
        // a start of the wrong length is an error, not a panic
        assert!(cl.compare(&w, &[vec![0.0; 6]]).is_err());
    }

    /// A one-group constraint model with `Λ̃` = `lambda`'s rows on `Φ_A` of kind `phi`.
    fn model_of(
        lambda: &DMatrix<f64>,
        phi: crate::constraint::features::PhiSpec,
    ) -> crate::constraint::ConstraintModel {
        use crate::constraint::model::{ConstraintGroup, Method};
        let rows = (0..lambda.nrows()).map(|r| lambda.row(r).iter().copied().collect()).collect();
        let g = ConstraintGroup {
            dim: lambda.nrows(),
            lambda: rows,
            eigenvalues: vec![0.0; 9],
            ..ConstraintGroup::base(0, Method::ClosedForm, phi, 9, 1, false)
        };
        crate::constraint::ConstraintModel::new(9, 7, Some(Robot::lwr3()), vec![g]).unwrap()
    }

    /// Executing a learnt `Ñ` equal to the surface's `N` (`Λ̃ = Λ` on the frame-axes Jacobian, or
    /// on `Φ_A` as data) retraces the true rollout; one learnt on another surface leaks its
    /// null-space actions into the constrained directions and loses contact and orthogonality.
    #[test]
    fn a_learnt_projection_is_executed_in_place_of_the_true_one() {
        use crate::constraint::features::PhiSpec;
        use crate::sim::constraint::Constraint;
        use crate::sim::LearntConstraint;
        let robot = Robot::lwr3();
        let s = SurfaceConstraint::tilted(0.1, -0.15, [0.05, -0.1]);
        let w = Wiping::default();
        let q0 = crate::sim::recipe::Q0.to_vec();
        let cl = ClosedLoop { robot: &robot, surface: &s, truth: &w, radius: w.radius, steps: 120, dt: DT };
        let truth = cl.drive(&w, &q0).unwrap();
        for phi in [PhiSpec::Axes, PhiSpec::Data] {
            let exact = model_of(&s.lambda(), phi);
            let lc = LearntConstraint::new(&exact, 0, 9, 7).unwrap();
            let c = cl.compare_projected(&w, Some(&lc), std::slice::from_ref(&q0)).unwrap();
            let m = c[0].metrics.unwrap();
            assert!(m.max_to_true_mm < 1e-6 && m.null_space_leak.unwrap() < 1e-10, "{phi}: {m:?}");
            let p = c[0].path.as_ref().unwrap();
            assert_eq!(p.world.len(), truth.world.len());
        }
        // Λ̃ of a surface tilted 12° away about base x
        let other = SurfaceConstraint::tilted(0.1 + 0.21, -0.15, [0.05, -0.1]);
        let wrong = model_of(&other.lambda(), PhiSpec::Axes);
        let lc = LearntConstraint::new(&wrong, 0, 9, 7).unwrap();
        let m = cl.compare_projected(&w, Some(&lc), &[q0]).unwrap()[0].metrics.unwrap();
        let exact_m = path_metrics(&truth, &truth, w.radius);
        assert!(m.null_space_leak.unwrap() > 1e-2 && m.mean_to_true_mm > 1.0, "{m:?}");
        assert!(m.contact_mm + m.orthogonality_deg > exact_m.contact_mm + exact_m.orthogonality_deg, "{m:?}");
        // the model must fit the rollout's states and actions and have the group
        let e = LearntConstraint::new(&wrong, 0, 9, 6).unwrap_err().to_string();
        assert!(e.contains("Q = 6"), "{e}");
        assert!(LearntConstraint::new(&wrong, 3, 9, 7).unwrap_err().to_string().contains("no group 3"));
    }
}
