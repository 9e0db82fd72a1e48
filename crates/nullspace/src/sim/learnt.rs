//! A learnt policy `π̃` as a simulator policy, and a learnt constraint `Ñ(x)` as the projection
//! the simulator executes, so that either can be rolled out under a constraint exactly as the true
//! ones are: `u_full = A⁺b + Ñ π̃(x)` (thesis eq. 2.2 with the learnt policy and projection).
//! This is how a policy learnt under some constraints is put to work under a new one.

use super::policy::NullSpacePolicy;
use super::rollout::Kinematics;
use crate::constraint::features::PhiSpec;
use crate::constraint::ConstraintModel;
use crate::error::{Error, Result};
use crate::policy::Policy;
use nalgebra::{DMatrix, DVector};

/// A null-space projection a rollout executes in place of the constraint's true
/// `N = I − A⁺A` (thesis eq. 2.3): `u_full = A⁺b + Ñ(x)(π + ε)`.
pub trait Projection: Send + Sync {
    /// `Ñ` (`Q×Q`) at `state` = `(q, context)`, with the kinematics `kin` of `q` and the
    /// constraint's own `Φ_A(x)` (for models whose features come with the data).
    fn projection(&self, state: &[f64], kin: &Kinematics, phi_a: &DMatrix<f64>) -> Result<DMatrix<f64>>;
}

/// One group of a learnt [`ConstraintModel`] as the executed projection:
/// `Ñ(x) = I − (Λ̃Φ_A(x))⁺(Λ̃Φ_A(x))` (thesis eq. 3.11's `Ñ_n`). A group whose `Φ_A` came with
/// the data (`phi: data`) is given the simulated constraint's `Φ_A(x)`, as the data held it.
#[derive(Debug, Clone, Copy)]
pub struct LearntConstraint<'a> {
    /// The model.
    pub model: &'a ConstraintModel,
    /// The group (constraint label) whose `Ñ` is executed.
    pub group: i64,
}

impl<'a> LearntConstraint<'a> {
    /// Group `group` of `model`, for states of dimension `p` and `q` actions: an error unless the
    /// model has the group and the same `P` and `Q`.
    pub fn new(model: &'a ConstraintModel, group: i64, p: usize, q: usize) -> Result<Self> {
        if model.q != q || model.p != p {
            return Err(Error::Shape(format!(
                "the constraint model maps {}-dimensional states to {}×{} projections but the rollout needs P = {p}, Q = {q}",
                model.p, model.q, model.q
            )));
        }
        model.group(group)?;
        Ok(LearntConstraint { model, group })
    }
}

impl Projection for LearntConstraint<'_> {
    fn projection(&self, state: &[f64], _kin: &Kinematics, phi_a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let data = self.model.group(self.group)?.phi == PhiSpec::Data;
        self.model.projection(self.group, state, data.then_some(phi_a))
    }
}

/// A learnt [`Policy`] of any model class driving the simulated arm: `π(x) = π̃(x)` (thesis eq.
/// 2.18 for local linear models, `G(x)θ` for the others). Its states are `(q, context)` with `Q`
/// joint angles first, so its context is the `P − Q` coordinates after them (for the wiping
/// policy the centre `(c_x, c_y)`).
#[derive(Debug, Clone, Copy)]
pub struct LearntPolicy<'a> {
    /// The learnt policy.
    pub policy: &'a Policy,
}

impl<'a> LearntPolicy<'a> {
    /// Wraps `policy`; its states must start with its `Q` action (joint) coordinates.
    pub fn new(policy: &'a Policy) -> Result<Self> {
        if policy.p() < policy.q() {
            return Err(Error::Shape(format!(
                "a learnt policy on {}-dimensional states cannot drive {} joints: the states must start with the joint angles",
                policy.p(),
                policy.q()
            )));
        }
        Ok(LearntPolicy { policy })
    }
}

impl NullSpacePolicy for LearntPolicy<'_> {
    fn context_dim(&self) -> usize {
        self.policy.p() - self.policy.q()
    }

    fn check(&self, dof: usize) -> Result<()> {
        if self.policy.q() != dof {
            return Err(Error::Shape(format!(
                "the learnt policy has {} actions but the robot has {dof} joints",
                self.policy.q()
            )));
        }
        Ok(())
    }

    /// `π̃(x)`; NaN where the model cannot be evaluated, so that the rollout stops there with a
    /// divergence error.
    fn action(&self, x: &[f64], _kin: &Kinematics) -> DVector<f64> {
        match self.policy {
            Policy::LocalLinear(p) => p.predict(x),
            other => match other.predict_all(x) {
                Ok(v) => DVector::from_vec(v),
                Err(_) => DVector::from_element(other.q(), f64::NAN),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{LocalLinearPolicy, Method, ReceptiveFields, Weighting};
    use crate::robot::Robot;
    use crate::sim::{CoordinateConstraint, LinearAttractor, Rollout, RolloutLabels, SurfaceConstraint, Wiping};

    /// One local model `π̃(x) = B x̄` with `B = [−I | 0]`: the linear attractor `π = −q`.
    fn attractor_as_learnt(q: usize, context: usize) -> Policy {
        let p = q + context;
        let f = ReceptiveFields::new(p, vec![0.0; p], 1.0, Weighting::Gaussian).unwrap();
        let mut b = vec![0.0; q * (p + 1)];
        for i in 0..q {
            b[i * (p + 1) + i] = -1.0;
        }
        Policy::LocalLinear(LocalLinearPolicy::new(Method::Lwcp, f, q, b).unwrap())
    }

    #[test]
    fn a_learnt_copy_of_a_policy_rolls_out_like_it() {
        let robot = Robot::lwr3();
        let learnt = attractor_as_learnt(7, 0);
        let lp = LearntPolicy::new(&learnt).unwrap();
        let truth = LinearAttractor::default();
        let c: CoordinateConstraint = "x,y,z".parse().unwrap();
        let q0 = [0.3, -0.5, 0.2, 1.1, -0.4, 0.6, 0.1];
        let run = |p: &dyn NullSpacePolicy| {
            Rollout::new(&robot, p, &c)
                .steps(40)
                .run(&q0, RolloutLabels::default(), &mut crate::rng::stream(0, &[]))
                .unwrap()
        };
        let (a, b) = (run(&lp), run(&truth));
        for (u, v) in a.x.iter().zip(&b.x) {
            assert!((u - v).abs() < 1e-12, "{u} vs {v}");
        }
        // the joints moved, so the comparison means something
        assert!(a.x[39 * 7..].iter().zip(&q0).any(|(u, v)| (u - v).abs() > 1e-3));
    }

    #[test]
    fn context_follows_the_joints_and_shapes_are_checked() {
        let robot = Robot::lwr3();
        let learnt = attractor_as_learnt(7, 2);
        let lp = LearntPolicy::new(&learnt).unwrap();
        assert_eq!(lp.context_dim(), 2);
        // under a wiping surface the state is (q, c_x, c_y), as for the true wiping policy
        let s = SurfaceConstraint::tilted(0.1, -0.2, [0.1, 0.05]);
        let q0 = crate::sim::recipe::Q0;
        let d = Rollout::new(&robot, &lp, &s)
            .steps(5)
            .run(&q0, RolloutLabels::default(), &mut crate::rng::stream(0, &[]))
            .unwrap();
        assert_eq!(d.p, 9);
        assert_eq!(&d.x[4 * 9 + 7..], &[0.1, 0.05]);
        // π recorded is π̃(x)
        let pi = d.pi.as_ref().unwrap();
        for (k, v) in pi[..7].iter().enumerate() {
            assert!((v + q0[k]).abs() < 1e-15);
        }
        // a 6-action policy cannot drive the 7-joint arm; a policy on fewer states than joints is refused
        let six = attractor_as_learnt(6, 3);
        let e = Rollout::new(&robot, &LearntPolicy::new(&six).unwrap(), &s)
            .run(&q0, RolloutLabels::default(), &mut crate::rng::stream(0, &[]))
            .unwrap_err();
        assert!(e.to_string().contains("6 actions"), "{e}");
        let f = ReceptiveFields::new(2, vec![0.0; 2], 1.0, Weighting::Gaussian).unwrap();
        let narrow = Policy::LocalLinear(LocalLinearPolicy::new(Method::Dpl, f, 3, vec![0.0; 9]).unwrap());
        assert!(LearntPolicy::new(&narrow).is_err());
        // the wiping policy's context is the same length, so either drives the same rollout
        assert_eq!(Wiping::default().context_dim(), lp.context_dim());
    }
}
