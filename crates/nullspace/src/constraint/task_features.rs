//! Task features `Φ_b(x)` of the forced-action estimator (docs/methods.md §3.1, "forced action"): the
//! known functions of the state in which the task-space policy is linear, `b(x) = W_b Φ_b(x)`.
//!
//! - `constant`: `Φ_b = 1`, a constant task `b`;
//! - `state`: `Φ_b = (x, 1)`, a task affine in the state;
//! - `fk`: `Φ_b = (t, x_T, y_T, 1)` from the robot's forward kinematics at `q` = the first `Q`
//!   state entries (`R = 10`). The wiping task of docs/methods.md §2.3,
//!   `b = −K_t [nᵀ(t − p_s); nᵀx_T; nᵀy_T]` (thesis eq. 3.9), is exactly linear in it, because
//!   `nᵀp_s = nᵀo` is the same for every centre on the plane;
//! - `data`: an array `Phi_b` (`N×R`) supplied with the data.

use crate::error::{Error, Result};
use crate::robot::Robot;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which task features `Φ_b(x)` the forced-action estimator uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskFeatures {
    /// `Φ_b = 1` (`R = 1`).
    Constant,
    /// `Φ_b = (x, 1)` (`R = P + 1`).
    State,
    /// `Φ_b = (t, x_T, y_T, 1)` of the robot's end effector (`R = 10`).
    Fk,
    /// The data's own `Phi_b` array (`N×R`).
    Data,
}

/// The names `TaskFeatures` parses, in order.
pub const TASK_FEATURE_NAMES: [&str; 4] = ["constant", "state", "fk", "data"];

impl TaskFeatures {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            TaskFeatures::Constant => "constant",
            TaskFeatures::State => "state",
            TaskFeatures::Fk => "fk",
            TaskFeatures::Data => "data",
        }
    }

    /// True when the features need a robot's forward kinematics.
    pub fn needs_robot(self) -> bool {
        self == TaskFeatures::Fk
    }

    /// `Φ_b(x_n)` of the `N×P` row-major states `x`, as `(R, N×R row-major)`. `robot` is needed
    /// by `fk` (its joint count must be the action count `q`, at most `p`); `given` (shape and
    /// values, as read from the file's `Phi_b`) by `data`.
    pub fn evaluate(
        self,
        x: &[f64],
        p: usize,
        q: usize,
        robot: Option<&Robot>,
        given: Option<&(Vec<usize>, Vec<f64>)>,
    ) -> Result<(usize, Vec<f64>)> {
        if p == 0 || !x.len().is_multiple_of(p) {
            return Err(Error::Shape(format!("{} state values are not whole states of P = {p}", x.len())));
        }
        let n = x.len() / p;
        let finite_states = || match x.iter().position(|v| !v.is_finite()) {
            Some(k) => Err(Error::NonFinite(format!(
                "task features '{}': X of sample {} holds {} in column {}",
                self.name(),
                k / p,
                x[k],
                k % p
            ))),
            None => Ok(()),
        };
        match self {
            TaskFeatures::Constant => Ok((1, vec![1.0; n])),
            TaskFeatures::State => {
                finite_states()?;
                let mut out = Vec::with_capacity(n * (p + 1));
                for xi in x.chunks_exact(p) {
                    out.extend_from_slice(xi);
                    out.push(1.0);
                }
                Ok((p + 1, out))
            }
            TaskFeatures::Fk => {
                let robot = robot.ok_or_else(|| {
                    Error::Invalid("task features 'fk' need a robot (its forward kinematics): give --robot".into())
                })?;
                if robot.dof() != q || p < q {
                    return Err(Error::Shape(format!(
                        "task features 'fk': robot '{}' has {} joints but the data have Q = {q} actions and P = {p} \
                         state entries (the first Q state entries must be its joint angles)",
                        robot.name,
                        robot.dof()
                    )));
                }
                finite_states()?;
                let mut out = Vec::with_capacity(n * 10);
                for xi in x.chunks_exact(p) {
                    let pose = robot.fk(&xi[..q]);
                    out.extend(pose.translation.iter());
                    out.extend(pose.x_axis().iter());
                    out.extend(pose.y_axis().iter());
                    out.push(1.0);
                }
                Ok((10, out))
            }
            TaskFeatures::Data => {
                let (shape, v) = given.ok_or_else(|| {
                    Error::Invalid("task features 'data' need an array 'Phi_b' (N×R) in the data file".into())
                })?;
                if shape.len() != 2 || shape[0] != n || shape[1] == 0 {
                    return Err(Error::Shape(format!(
                        "array 'Phi_b' has shape {shape:?}, expected [{n}, R] with R ≥ 1"
                    )));
                }
                if let Some(k) = v.iter().position(|a| !a.is_finite()) {
                    return Err(Error::NonFinite(format!(
                        "array 'Phi_b' holds {} in row {}, column {}",
                        v[k],
                        k / shape[1],
                        k % shape[1]
                    )));
                }
                Ok((shape[1], v.clone()))
            }
        }
    }
}

impl FromStr for TaskFeatures {
    type Err = Error;
    /// Parses `constant`, `state`, `fk` or `data`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "constant" => Ok(TaskFeatures::Constant),
            "state" => Ok(TaskFeatures::State),
            "fk" => Ok(TaskFeatures::Fk),
            "data" => Ok(TaskFeatures::Data),
            _ => {
                Err(Error::Invalid(format!("unknown task features '{s}' (expected {})", TASK_FEATURE_NAMES.join(", "))))
            }
        }
    }
}

impl fmt::Display for TaskFeatures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_is_an_error() {
        for name in TASK_FEATURE_NAMES {
            let f: TaskFeatures = name.parse().unwrap();
            assert_eq!(f.to_string(), name);
            assert_eq!(serde_json::to_string(&f).unwrap(), format!("\"{name}\""));
        }
        let e = "fkk".parse::<TaskFeatures>().unwrap_err().to_string();
        assert!(e.contains("fkk") && e.contains("constant, state, fk, data"), "{e}");
    }

    #[test]
    fn fk_features_are_the_pose_and_a_one() {
        let robot = Robot::lwr3();
        let q = [0.1, -0.4, 0.3, 1.1, -0.2, 0.5, 0.7];
        let mut x = q.to_vec();
        x.extend([0.2, -0.1]);
        let (r, v) = TaskFeatures::Fk.evaluate(&x, 9, 7, Some(&robot), None).unwrap();
        assert_eq!(r, 10);
        let pose = robot.fk(&q);
        assert_eq!(&v[0..3], pose.translation.as_slice());
        assert_eq!(&v[3..6], pose.x_axis().as_slice());
        assert_eq!(&v[6..9], pose.y_axis().as_slice());
        assert_eq!(v[9], 1.0);
        // Wrong joint count, missing robot.
        assert!(TaskFeatures::Fk.evaluate(&x, 3, 3, Some(&robot), None).is_err());
        assert!(TaskFeatures::Fk.evaluate(&x, 9, 7, None, None).is_err());
    }

    #[test]
    fn state_constant_and_data_features() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(
            TaskFeatures::State.evaluate(&x, 2, 2, None, None).unwrap(),
            (3, vec![1.0, 2.0, 1.0, 3.0, 4.0, 1.0])
        );
        assert_eq!(TaskFeatures::Constant.evaluate(&x, 2, 2, None, None).unwrap(), (1, vec![1.0, 1.0]));
        let given = (vec![2, 1], vec![5.0, 6.0]);
        assert_eq!(TaskFeatures::Data.evaluate(&x, 2, 2, None, Some(&given)).unwrap(), (1, vec![5.0, 6.0]));
        assert!(TaskFeatures::Data.evaluate(&x, 2, 2, None, None).is_err());
        assert!(TaskFeatures::Data.evaluate(&x, 2, 2, None, Some(&(vec![3, 1], vec![0.0; 3]))).is_err());
        assert!(TaskFeatures::Data.evaluate(&x, 2, 2, None, Some(&(vec![2, 1], vec![f64::NAN, 0.0]))).is_err());
    }
}
