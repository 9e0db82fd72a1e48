//! A learnt policy `π̃` as a simulator policy, so that it can be rolled out under a constraint
//! exactly as the true policy is: `u_full = A⁺b + N π̃(x)` (thesis eq. 2.2 with the learnt policy).
//! This is how a policy learnt under some constraints is put to work under a new one.

use super::policy::NullSpacePolicy;
use super::rollout::Kinematics;
use crate::error::{Error, Result};
use crate::policy::Policy;
use nalgebra::DVector;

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
