//! Explicit-Euler rollout of a policy under a constraint, with noise, recording every sample
//! (docs/methods.md §2.4).

use super::constraint::Constraint;
use super::learnt::Projection;
use super::policy::NullSpacePolicy;
use super::{Noise, NoiseKind, DT};
use crate::data::{Dataset, Labels};
use crate::error::{Error, Result};
use crate::linalg::{RowBasis, PINV_RTOL};
use crate::robot::{Chain, Frames, Robot};
use nalgebra::linalg::SVD;
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use rand_distr::StandardNormal;
use std::cell::OnceCell;

/// The kinematics of one configuration, computed once per step and shared by policy and
/// constraint: joint frames, end-effector pose, geometric Jacobian, and the frame-axes Jacobian
/// when first asked for.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Joint axes, origins and end-effector pose.
    pub frames: Frames,
    /// Geometric Jacobian `J` (6×Q).
    pub jacobian: DMatrix<f64>,
    /// Frame-axes Jacobian `J_axes` (9×Q), built on first use.
    axes: OnceCell<DMatrix<f64>>,
}

impl Kinematics {
    /// Kinematics of `robot` at `q` (`q.len() == robot.dof()`).
    pub fn at(robot: &Robot, q: &[f64]) -> Self {
        Self::of_frames(robot.frames(q))
    }

    /// [`Kinematics::at`] along a [`Chain`] (the same numbers, fewer trigonometric calls).
    pub fn along(chain: &Chain, q: &[f64]) -> Self {
        Self::of_frames(chain.frames(q))
    }

    /// [`Kinematics::along`] written over `self`, reusing its storage (a rollout's substeps).
    pub fn update_along(&mut self, chain: &Chain, q: &[f64]) {
        chain.frames_into(q, &mut self.frames);
        self.frames.jacobian_into(&mut self.jacobian);
        self.axes.take();
    }

    /// The Jacobians of `frames`.
    fn of_frames(frames: Frames) -> Self {
        let jacobian = frames.jacobian();
        Kinematics { frames, jacobian, axes: OnceCell::new() }
    }

    /// Frame-axes Jacobian `J_axes` (9×Q, docs/methods.md §2.1), computed once.
    pub fn axes_jacobian(&self) -> &DMatrix<f64> {
        self.axes.get_or_init(|| self.frames.axes_jacobian(&self.jacobian))
    }

    /// Number of joints `Q`.
    pub fn dof(&self) -> usize {
        self.jacobian.ncols()
    }
}

/// Pseudo-inverse `A⁺` and null-space projection `N = I − A⁺A` (thesis eq. 2.3) from an
/// orthonormal basis of `A`'s row space, so that `N` is symmetric and idempotent to rounding:
/// Gram–Schmidt's ([`RowBasis`]) when `A` is well conditioned, else one SVD, whose cut-off
/// [`PINV_RTOL`] decides the rank.
pub fn pinv_and_projection(a: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    if let Some(r) = RowBasis::new(a) {
        return (r.pinv(), r.projection());
    }
    svd_pinv_and_projection(a)
}

/// [`pinv_and_projection`] by one SVD of `A`, singular values below `PINV_RTOL·σ_max` dropped.
fn svd_pinv_and_projection(a: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let (s, q) = a.shape();
    let mut n = DMatrix::identity(q, q);
    let mut pinv = DMatrix::zeros(q, s);
    if s == 0 {
        return (pinv, n);
    }
    // A diverging rollout's `A` holds NaN or inf: NaN out, for the state check of `run`.
    let Some(SVD { u: Some(u), v_t: Some(vt), singular_values }) = crate::linalg::svd(a, true, true) else {
        return (DMatrix::from_element(q, s, f64::NAN), DMatrix::from_element(q, q, f64::NAN));
    };
    let tol = (PINV_RTOL * singular_values.max()).max(f64::MIN_POSITIVE);
    for (k, &sv) in singular_values.iter().enumerate() {
        if sv > tol {
            let v = vt.row(k).transpose();
            pinv += (&v * u.column(k).transpose()) / sv;
            n -= &v * v.transpose();
        }
    }
    let nt = n.transpose();
    (pinv, (n + nt) * 0.5)
}

/// Largest joint angle (rad) a rollout steps to before it stops as diverged: `sin` and `cos`
/// have lost every digit of an angle long before `f64::MAX` (from 2⁵³ rad on they jump between
/// representable values), and no arm turns a joint this far.
pub const MAX_ANGLE: f64 = 1e9;

/// Euler substeps per recorded step (docs/methods.md §2.4, v2): from near-singular random poses far from
/// the surface a single explicit step `dt · A⁺b` jumped joints by up to 100 rad.
pub const SUBSTEPS: usize = 10;

/// The storage a substep reuses, so that a substep under a coordinate constraint and a joint-space
/// policy allocates nothing: the kinematics, `π + ε`, `A`, `b`, the row basis and the action,
/// and a recorded step's true `N` and `A⁺b`.
struct Workspace {
    kin: Kinematics,
    v: DVector<f64>,
    a: DMatrix<f64>,
    b: DVector<f64>,
    basis: RowBasis,
    c: DVector<f64>,
    u: DVector<f64>,
    n: DMatrix<f64>,
    task: DVector<f64>,
}

/// The task part `A⁺b` (thesis eq. 2.3) written over `out`, from the row basis of `A` or, where
/// [`Workspace::factor`] fell back to it, the SVD's `A⁺`; `c` is scratch.
fn task_part(
    basis: &RowBasis,
    svd_pinv: Option<&DMatrix<f64>>,
    b: &DVector<f64>,
    c: &mut DVector<f64>,
    out: &mut DVector<f64>,
) {
    match svd_pinv {
        None => basis.pinv_times_into(b, out, c),
        Some(pinv) => *out = pinv * b,
    }
}

impl Workspace {
    /// Factors `A` into the row basis; where `A` is too ill-conditioned for it, the SVD's `A⁺`
    /// and `N` instead ([`pinv_and_projection`]'s rule).
    fn factor(&mut self) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        (!self.basis.factor(&self.a)).then(|| svd_pinv_and_projection(&self.a))
    }

    /// A workspace whose kinematics are those of `q`.
    fn new(chain: &Chain, q: &[f64]) -> Self {
        Workspace {
            kin: Kinematics::along(chain, q),
            v: DVector::zeros(q.len()),
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            basis: RowBasis::empty(),
            c: DVector::zeros(0),
            u: DVector::zeros(q.len()),
            n: DMatrix::zeros(0, 0),
            task: DVector::zeros(0),
        }
    }
}

/// The labels a rollout stamps on its samples (its step label counts from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RolloutLabels {
    /// Constraint group.
    pub constraint: i64,
    /// Start-pose index.
    pub pose: i64,
    /// Trajectory index within (constraint, pose).
    pub trajectory: i64,
}

/// A configured rollout: `q ← q + dt · u_full`, `u_full = A⁺b + N(π + ε)` (docs/methods.md §2.4).
#[derive(Clone, Copy)]
pub struct Rollout<'a> {
    /// The arm.
    pub robot: &'a Robot,
    /// The unconstrained policy `π`.
    pub policy: &'a dyn NullSpacePolicy,
    /// The constraint `A = ΛΦ_A` and its task-space policy `b`.
    pub constraint: &'a dyn Constraint,
    /// Noise level and kind.
    pub noise: Noise,
    /// Time step `dt` (s).
    pub dt: f64,
    /// Number of recorded steps.
    pub steps: usize,
    /// Euler substeps per recorded step (docs/methods.md §2.4 v2: 10).
    pub substeps: usize,
    /// The projection executed instead of the constraint's own `N` (a learnt `Ñ`), if any:
    /// `u_full = A⁺b + Ñ(π + ε)`, with `A⁺b` still the constraint's task part.
    pub projection: Option<&'a dyn Projection>,
}

impl<'a> Rollout<'a> {
    /// A noise-free rollout of 60 steps at `dt` = [`DT`].
    pub fn new(robot: &'a Robot, policy: &'a dyn NullSpacePolicy, constraint: &'a dyn Constraint) -> Self {
        Rollout {
            robot,
            policy,
            constraint,
            noise: Noise::none(),
            dt: DT,
            steps: 60,
            substeps: SUBSTEPS,
            projection: None,
        }
    }

    /// Executing `projection` (e.g. a learnt `Ñ(x)`) in place of the constraint's `N`; the
    /// recorded `N` stays the constraint's true projection, `U` the executed `Ñ(π + ε)`.
    pub fn projection(mut self, projection: &'a dyn Projection) -> Self {
        self.projection = Some(projection);
        self
    }

    /// With `n` Euler substeps per recorded step (at least 1).
    pub fn substeps(mut self, n: usize) -> Self {
        self.substeps = n;
        self
    }

    /// With noise `noise`.
    pub fn noise(mut self, noise: Noise) -> Self {
        self.noise = noise;
        self
    }

    /// With `steps` recorded steps.
    pub fn steps(mut self, steps: usize) -> Self {
        self.steps = steps;
        self
    }

    /// With time step `dt`.
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    /// A recorded step's matrices at `w.kin`: the constraint's true `N = I − A⁺A` and `A⁺b`
    /// (thesis eq. 2.3) written over `w.n` and `w.task`, and the projection executed in place of
    /// `N` when the rollout has one (`None`: `N` itself).
    fn step_projections(&self, state: &[f64], phi_a: &DMatrix<f64>, w: &mut Workspace) -> Result<Option<DMatrix<f64>>> {
        self.constraint.matrix_into(&w.kin, &mut w.a);
        self.constraint.task_into(&w.kin, &mut w.b);
        let svd = w.factor();
        task_part(&w.basis, svd.as_ref().map(|(pinv, _)| pinv), &w.b, &mut w.c, &mut w.task);
        match svd {
            None => w.basis.projection_into(&mut w.n),
            Some((_, n)) => w.n = n,
        }
        self.projection.map(|p| p.projection(state, &w.kin, phi_a)).transpose()
    }

    /// `u_full = A⁺b + N(π + ε)` at `state` with the noise `eps` held (docs/methods.md §2.4),
    /// `N` replaced by [`Rollout::projection`]'s when given, written over `w.u`.
    fn full_action(&self, chain: &Chain, state: &[f64], eps: &DVector<f64>, w: &mut Workspace) -> Result<()> {
        w.kin.update_along(chain, &state[..chain.dof()]);
        self.policy.action_into(state, &w.kin, &mut w.v);
        w.v += eps;
        self.constraint.matrix_into(&w.kin, &mut w.a);
        self.constraint.task_into(&w.kin, &mut w.b);
        let svd = w.factor();
        match (self.projection, &svd) {
            // A⁺b + N v without forming A⁺ or N
            (None, None) => w.basis.constrained_into(&w.b, &w.v, &mut w.u, &mut w.c),
            (None, Some((pinv, n))) => w.u = pinv * &w.b + n * &w.v,
            (Some(p), svd) => {
                let learnt = p.projection(state, &w.kin, &self.constraint.phi_a(&w.kin))?;
                task_part(&w.basis, svd.as_ref().map(|(pinv, _)| pinv), &w.b, &mut w.c, &mut w.u);
                w.u += learnt * &w.v;
            }
        }
        Ok(())
    }

    /// Runs from `q0`, drawing noise from `rng`, and records one sample per step: the state
    /// `x = (q, context)` before the step, `u`, `u_full`, `π`, `N`, `Φ_A` and the labels.
    ///
    /// `U_full` holds the full action as observed: the executed action, plus the same sensor noise
    /// as `U` for [`NoiseKind::Observation`].
    pub fn run(&self, q0: &[f64], labels: RolloutLabels, rng: &mut impl Rng) -> Result<Dataset> {
        self.robot.check_q(q0)?;
        if let Some(i) = q0.iter().position(|v| !(v.abs() <= MAX_ANGLE)) {
            return Err(Error::Invalid(format!(
                "start joint {} is {:e} rad: a rollout starts within ±{MAX_ANGLE:e} rad",
                i + 1,
                q0[i]
            )));
        }
        self.noise.validate()?;
        if self.steps == 0 {
            return Err(Error::Invalid("a rollout needs at least one step".into()));
        }
        if self.substeps == 0 {
            return Err(Error::Invalid("a rollout needs at least one substep per step".into()));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::Invalid(format!("time step must be positive, got {}", self.dt)));
        }
        let qn = self.robot.dof();
        self.policy.check(qn)?;
        let context = self.constraint.context();
        if context.len() != self.policy.context_dim() {
            return Err(Error::Shape(format!(
                "the policy reads {} context entries but constraint '{}' provides {}",
                self.policy.context_dim(),
                self.constraint.name(),
                context.len()
            )));
        }
        let p = qn + context.len();
        let t = self.constraint.phi_rows();
        let n_steps = self.steps;
        let mut x = Vec::with_capacity(n_steps * p);
        let mut u = Vec::with_capacity(n_steps * qn);
        let mut u_full = Vec::with_capacity(n_steps * qn);
        let mut pi = Vec::with_capacity(n_steps * qn);
        let mut nn = Vec::with_capacity(n_steps * qn * qn);
        let mut phi = Vec::with_capacity(n_steps * t * qn);
        let sqrt_q = (qn as f64).sqrt();
        let mut state: Vec<f64> = q0.iter().copied().chain(context.iter().copied()).collect();
        let chain = self.robot.chain();
        let mut work = Workspace::new(&chain, &state[..qn]);
        for step in 0..n_steps {
            work.kin.update_along(&chain, &state[..qn]);
            let clean = self.policy.action(&state, &work.kin);
            let phi_a = self.constraint.phi_a(&work.kin);
            let learnt_n = self.step_projections(&state, &phi_a, &mut work)?;
            let exec_n = learnt_n.as_ref().unwrap_or(&work.n);
            let task = &work.task;
            let mut gauss = |scale: f64| -> DVector<f64> {
                if self.noise.level == 0.0 || scale == 0.0 {
                    return DVector::zeros(qn);
                }
                let sigma = self.noise.level * scale / sqrt_q;
                DVector::from_iterator(qn, (0..qn).map(|_| sigma * rng.sample::<f64, _>(StandardNormal)))
            };
            // `held`: the policy noise executed over every substep of this step (zero for
            // observation noise, which the robot does not execute)
            let (observed, executed, observed_full, held) = match self.noise.kind {
                NoiseKind::Policy => {
                    let eps = gauss(clean.norm());
                    let ns = exec_n * (&clean + &eps);
                    let full = task + &ns;
                    (ns, full.clone(), full, eps)
                }
                NoiseKind::Observation => {
                    let ns = exec_n * &clean;
                    let eps = gauss(ns.norm());
                    let full = task + &ns;
                    (&ns + &eps, full.clone(), full + eps, DVector::zeros(qn))
                }
            };
            let recorded = [&clean, &observed, &observed_full];
            if recorded.iter().any(|v| v.iter().any(|a| !a.is_finite())) {
                return Err(Error::NonFinite(format!(
                    "rollout under '{}' diverged at step {step}: the actions overflow (a noise level or policy too large)",
                    self.constraint.name()
                )));
            }
            x.extend_from_slice(&state);
            u.extend_from_slice(observed.as_slice());
            u_full.extend_from_slice(observed_full.as_slice());
            pi.extend_from_slice(clean.as_slice());
            push_row_major(&mut nn, &work.n);
            push_row_major(&mut phi, &phi_a);
            let h = self.dt / self.substeps as f64;
            for sub in 0..self.substeps {
                let u = if sub == 0 {
                    &executed
                } else {
                    self.full_action(&chain, &state, &held, &mut work)?;
                    &work.u
                };
                for (qi, v) in state[..qn].iter_mut().zip(u.iter()) {
                    *qi += h * v;
                }
                // Stop at the first substep that leaves the finite numbers (or the range where
                // angles still mean anything), before the next substep computes from it.
                if let Some(i) = state[..qn].iter().position(|v| !(v.abs() <= MAX_ANGLE)) {
                    return Err(Error::NonFinite(format!(
                        "rollout under '{}' diverged at step {step}: joint {} is {:e}",
                        self.constraint.name(),
                        i + 1,
                        state[i]
                    )));
                }
            }
        }
        let n_steps = n_steps as i64;
        Ok(Dataset {
            p,
            q: qn,
            x,
            u,
            u_full: Some(u_full),
            pi: Some(pi),
            n: Some(nn),
            phi_a: Some((t, phi)),
            labels: Labels {
                constraint: vec![labels.constraint; n_steps as usize],
                pose: vec![labels.pose; n_steps as usize],
                trajectory: vec![labels.trajectory; n_steps as usize],
                step: (0..n_steps).collect(),
            },
            task_points: self.policy.task_points(qn),
        })
    }
}

/// Appends `m` row by row (nalgebra stores columns).
fn push_row_major(out: &mut Vec<f64>, m: &DMatrix<f64>) {
    for r in 0..m.nrows() {
        out.extend(m.row(r).iter());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_svd_gives_pinv_and_projection() {
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 2.0, 0.0, -1.0, 0.5, 0.0, 3.0, 1.0]);
        let (p, n) = pinv_and_projection(&a);
        assert!((&p - crate::linalg::pinv(&a, PINV_RTOL)).norm() < 1e-12);
        assert!((&n - crate::linalg::null_space_projection(&a)).norm() < 1e-12);
        // A rank-deficient A: the duplicate row adds nothing.
        let b = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        let (_, n) = pinv_and_projection(&b);
        assert!((n.trace() - 2.0).abs() < 1e-12);
    }
}
