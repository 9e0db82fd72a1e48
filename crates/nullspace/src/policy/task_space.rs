//! The task-space model family `π̃(x) = J_F(q)⁺ v(y(x)) + L q̄` (docs/methods.md §4.4), linear in
//! `θ = (vec V, vec L)` with `v(y) = V ψ(y)`; the global linear term is in joint space,
//! `q̄ = (q, 1)` (the state's context columns, e.g. the wiping centre, enter only through `y`:
//! constant within a constraint group, they would give `L` one free offset per group).
//!
//! - `J_F`: rows of the geometric Jacobian `[J_p; J_ω]` expressed in the base or the tool frame
//!   (`blkdiag(Rᵀ, Rᵀ) J`), or the identity (joint space); `⁺` the damped inverse
//!   `Jᵀ(JJᵀ + λ²I)⁻¹`, `λ = 0.01` (as the wiping policy's eq. 3.4 in docs/methods.md §2.2).
//! - `y(x)`: the joint angles `q`; the tool pose `(t, x_T, y_T)`; or the task point
//!   `c_w` ([`TaskPoints`], from the data file) relative to the tool, `c_w − t` in base axes
//!   (`point.base`) or `Rᵀ(c_w − t)` in tool axes (`point.tool`).
//! - `ψ(y)`: `(y, 1)` (`linear`), `K` normalised Gaussian RBFs on k-means centres of the
//!   training `y` (`rbf:K`), or both, `(φ(y), y)` (`rbf+linear:K`: beyond the centres, where
//!   the normalised RBFs are constant, `v` keeps a linear trend in `y`).
//!
//! A member is named by a spec string, `task:J=tool.xy,y=point.tool,v=rbf:20` (see
//! [`TaskSpaceSpec`]); joint space is `task:J=joint,y=q,v=…`.

use super::kron::KronBlock;
use super::linear::LinearModel;
use super::model_class::{self, Class, ClassSpec, ModelClass, SetUp};
use crate::cluster::Rbf;
use crate::data::{Dataset, TaskPoints};
use crate::error::{Error, Result};
use crate::linalg::damped_pinv;
use crate::robot::Robot;
use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The class's registry entry: tag `task-space`, specs `task:…` ([`TaskSpaceSpec`]), members of
/// `--model auto`'s family by [`family`].
pub const CLASS: ModelClass = ModelClass {
    name: TaskSpaceModel::NAME,
    prefix: "task:",
    syntax: "task:J=...,y=...,v=...",
    parse: model_class::parse::<TaskSpaceSpec>,
    load: model_class::load::<TaskSpaceModel>,
    family,
};

/// The members in `--model auto`'s family (docs/policy.md): none unless `robot` moves the actions
/// (`Q` joints) and the states start with its joint angles; the task-point members only where
/// the data have task points.
pub fn family(data: &Dataset, robot: &Robot) -> Vec<String> {
    let mut specs = Vec::new();
    if robot.dof() == data.q && data.p >= data.q {
        specs.extend([
            "task:J=joint,y=q,v=linear",
            "task:J=joint,y=q,v=rbf:20",
            "task:J=tool.xyz,y=tool-pose,v=rbf:20",
        ]);
        if data.task_points.is_some() {
            // a task point's RBFs with the linear trend: where the data end (start poses far from
            // the point) the normalised RBFs are constant, the trend carries on
            specs.extend([
                "task:J=tool.xy,y=point.tool.xy,v=rbf+linear:50",
                "task:J=tool.xy,y=point.tool.xy,v=rbf+linear:200",
                "task:J=tool.xyz,y=point.tool,v=rbf+linear:100",
                "task:J=base.xy,y=point.base.xy,v=rbf+linear:100",
            ]);
        }
    }
    specs.into_iter().map(String::from).collect()
}

/// Damping `λ` of the inverse of `J_F`.
pub const DAMPING: f64 = 0.01;

/// The frame whose Jacobian rows map `v` to joint velocities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// `J_F = I`: `v` is a joint velocity.
    Joint,
    /// Rows of `J` in the base frame.
    Base,
    /// Rows of `blkdiag(Rᵀ, Rᵀ) J`, the tool frame.
    Tool,
}

/// Row names of the geometric Jacobian `[J_p; J_ω]`, in order.
const ROW_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// The task features `y(x)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Features {
    /// `y = q`.
    Joints,
    /// `y = (t, x_T, y_T)`, the tool position and its `x`, `y` axes (9 values).
    ToolPose,
    /// The task point relative to the tool: `c_w − t` (base axes) or `Rᵀ(c_w − t)` (tool axes);
    /// all three coordinates, or only the first two (`xy`: the point's position across the
    /// frame's `x`–`y` plane).
    Point {
        /// Base or tool axes.
        frame: Frame,
        /// Only the `x`, `y` coordinates.
        xy: bool,
    },
}

/// The basis `ψ` of `v(y) = V ψ(y)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Basis {
    /// `ψ(y) = (y, 1)`.
    Linear,
    /// `K` normalised Gaussian RBFs on k-means centres of `y`.
    Rbf(usize),
    /// Those `K` RBFs and `y` itself, `ψ(y) = (φ(y), y)`: far from every centre, where the
    /// normalised RBFs are constant, `v` still follows a linear trend in `y` (`rbf+linear:K`).
    #[serde(rename = "rbf+linear")]
    RbfLinear(usize),
}

/// One member of the task-space family, written `task:J=<frame>[.<rows>],y=<features>,v=<basis>`:
/// frame `joint|base|tool`, rows a run of `x y z rx ry rz` (e.g. `tool.xy`, `base.xyzrxryrz`;
/// none for `joint`), features `q|tool-pose|point.tool|point.base`, basis `linear|rbf:K|rbf+linear:K`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskSpaceSpec {
    /// Frame of `J_F`.
    pub frame: Frame,
    /// Rows of `J` (indices into `x, y, z, rx, ry, rz`), empty for the joint frame.
    pub rows: Vec<usize>,
    /// Task features.
    pub features: Features,
    /// Basis of `v`.
    pub basis: Basis,
}

fn parse_rows(s: &str) -> Result<Vec<usize>> {
    let mut rows = Vec::new();
    let mut rest = s;
    while !rest.is_empty() {
        let (k, len) = if let Some(r) = rest.strip_prefix('r') {
            let c = r
                .chars()
                .next()
                .ok_or_else(|| Error::Invalid(format!("rows '{s}': 'r' must be followed by x, y or z")))?;
            (ROW_NAMES[3..].iter().position(|n| n[1..].starts_with(c)).map(|i| i + 3), 2)
        } else {
            (ROW_NAMES[..3].iter().position(|n| rest.starts_with(n)), 1)
        };
        let k = k.ok_or_else(|| {
            Error::Invalid(format!("unknown Jacobian rows '{s}': write a run of x, y, z, rx, ry, rz, e.g. 'xy'"))
        })?;
        if rows.contains(&k) {
            return Err(Error::Invalid(format!("Jacobian rows '{s}' name '{}' twice", ROW_NAMES[k])));
        }
        rows.push(k);
        rest = &rest[len..];
    }
    Ok(rows)
}

impl FromStr for Basis {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        if s == "linear" {
            return Ok(Basis::Linear);
        }
        let bad = || Error::Invalid(format!("unknown basis '{s}' (expected linear, rbf:K or rbf+linear:K with K ≥ 1)"));
        if let Some(k) = s.strip_prefix("rbf+linear:") {
            return match k.parse::<usize>() {
                Ok(k) if k >= 1 => Ok(Basis::RbfLinear(k)),
                _ => Err(bad()),
            };
        }
        match crate::cluster::parse_rbf_count(s) {
            Some(Ok(k)) => Ok(Basis::Rbf(k)),
            _ => Err(bad()),
        }
    }
}

impl fmt::Display for Basis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Basis::Linear => f.write_str("linear"),
            Basis::Rbf(k) => write!(f, "rbf:{k}"),
            Basis::RbfLinear(k) => write!(f, "rbf+linear:{k}"),
        }
    }
}

impl FromStr for TaskSpaceSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let body = s
            .trim()
            .strip_prefix("task:")
            .ok_or_else(|| Error::Invalid(format!("a task-space model spec starts with 'task:', got '{s}'")))?;
        let (mut frame, mut rows, mut features, mut basis) = (None, Vec::new(), None, None);
        for part in body.split(',') {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| Error::Invalid(format!("'{part}' in '{s}' is not key=value (keys J, y, v)")))?;
            match key.trim() {
                "J" => {
                    let (f, r) = value.split_once('.').unwrap_or((value, ""));
                    frame = Some(match f {
                        "joint" => Frame::Joint,
                        "base" => Frame::Base,
                        "tool" => Frame::Tool,
                        other => {
                            return Err(Error::Invalid(format!(
                                "unknown frame '{other}' in '{s}' (expected joint, base or tool)"
                            )))
                        }
                    });
                    rows = parse_rows(r)?;
                }
                "y" => {
                    features = Some(match value {
                        "q" => Features::Joints,
                        "tool-pose" => Features::ToolPose,
                        "point.tool" => Features::Point { frame: Frame::Tool, xy: false },
                        "point.base" => Features::Point { frame: Frame::Base, xy: false },
                        "point.tool.xy" => Features::Point { frame: Frame::Tool, xy: true },
                        "point.base.xy" => Features::Point { frame: Frame::Base, xy: true },
                        other => {
                            return Err(Error::Invalid(format!(
                                "unknown task features '{other}' in '{s}' (expected q, tool-pose, point.tool, point.base, point.tool.xy or point.base.xy)"
                            )))
                        }
                    })
                }
                "v" => basis = Some(value.parse()?),
                other => return Err(Error::Invalid(format!("unknown key '{other}' in '{s}' (keys J, y, v)"))),
            }
        }
        let frame = frame.ok_or_else(|| Error::Invalid(format!("'{s}' does not say the frame (J=...)")))?;
        match (frame, rows.is_empty()) {
            (Frame::Joint, false) => {
                return Err(Error::Invalid(format!("'{s}': the joint frame takes no rows (write J=joint)")))
            }
            (Frame::Base | Frame::Tool, true) => {
                return Err(Error::Invalid(format!("'{s}': name the Jacobian rows, e.g. J=tool.xy")))
            }
            _ => {}
        }
        Ok(TaskSpaceSpec {
            frame,
            rows,
            features: features.unwrap_or(Features::Joints),
            basis: basis.unwrap_or(Basis::Linear),
        })
    }
}

impl fmt::Display for TaskSpaceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let frame = match self.frame {
            Frame::Joint => "joint".to_string(),
            Frame::Base => format!("base.{}", self.rows.iter().map(|&r| ROW_NAMES[r]).collect::<String>()),
            Frame::Tool => format!("tool.{}", self.rows.iter().map(|&r| ROW_NAMES[r]).collect::<String>()),
        };
        let y = match self.features {
            Features::Joints => "q",
            Features::ToolPose => "tool-pose",
            Features::Point { frame: Frame::Base, xy: false } => "point.base",
            Features::Point { frame: Frame::Base, xy: true } => "point.base.xy",
            Features::Point { xy: false, .. } => "point.tool",
            Features::Point { xy: true, .. } => "point.tool.xy",
        };
        write!(f, "task:J={frame},y={y},v={}", self.basis)
    }
}

impl ClassSpec for TaskSpaceSpec {
    /// Checks that `robot` moves the actions and sets the member up on the data's states and
    /// task points ([`TaskSpaceModel::new`]); a joint-space member (`J=joint,y=q`) reads no
    /// kinematics and is set up for any arm ([`Robot::joint_space`]).
    fn build(&self, data: &Dataset, robot: &Robot, seed: u64) -> Result<Box<dyn SetUp>> {
        if self.frame == Frame::Joint && self.features == Features::Joints {
            // The joint angles mapped by the identity: no kinematics, so any arm of Q joints.
            let model = TaskSpaceModel::new(self.clone(), Robot::joint_space(data.q), data.p, None, &data.x, seed)?;
            return Ok(Box::new(model));
        }
        if robot.dof() != data.q {
            return Err(Error::Shape(format!(
                "robot '{}' has {} joints but the actions have Q = {}",
                robot.name,
                robot.dof(),
                data.q
            )));
        }
        let model = TaskSpaceModel::new(self.clone(), robot.clone(), data.p, data.task_points.clone(), &data.x, seed)?;
        Ok(Box::new(model))
    }
}

/// A task-space model of a spec, set up for a robot and data (the basis placed on the training
/// `y`); the parameters live beside it in [`super::Policy`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSpaceModel {
    /// The member of the family.
    pub spec: TaskSpaceSpec,
    /// The arm whose kinematics give `J_F` and `y`.
    pub robot: Robot,
    /// State dimension `P` (the joint angles first).
    pub p: usize,
    /// Where the task point is (for `point.*` features).
    pub task_points: Option<TaskPoints>,
    /// RBFs of `ψ` (for `rbf:K`).
    pub rbf: Option<Rbf>,
}

impl TaskSpaceModel {
    /// Sets up `spec` for `robot` and states `x` (`N×P`): checks that the states start with the
    /// joint angles and that task points are known where needed, and places `ψ`'s RBFs on the
    /// states' `y` (k-means with `seed`).
    pub fn new(
        spec: TaskSpaceSpec,
        robot: Robot,
        p: usize,
        task_points: Option<TaskPoints>,
        x: &[f64],
        seed: u64,
    ) -> Result<Self> {
        let q = robot.dof();
        if p < q {
            return Err(Error::Shape(format!(
                "a task-space model reads the {q} joint angles of robot '{}' from the state, but states have {p} columns",
                robot.name
            )));
        }
        if let Some(&r) = spec.rows.iter().find(|&&r| r >= 6) {
            return Err(Error::Invalid(format!("Jacobian row {r} does not exist (rows 0-5: x y z rx ry rz)")));
        }
        let task_points = match spec.features {
            Features::Point { .. } => {
                let t = task_points.ok_or_else(|| {
                    Error::Invalid(format!(
                        "model '{spec}' uses task points, but the data do not say which state columns hold them \
                         (simulated wiping data record it; give a task-point map otherwise)"
                    ))
                })?;
                t.check(p)?;
                Some(t)
            }
            _ => None,
        };
        let mut model = TaskSpaceModel { spec, robot, p, task_points, rbf: None };
        if let Basis::Rbf(k) | Basis::RbfLinear(k) = model.spec.basis {
            let dy = model.feature_dim();
            let n = x.len() / p;
            let mut ys = Vec::with_capacity(n * dy);
            for xi in x.chunks_exact(p) {
                ys.extend(model.features(xi, model.frames_at(xi).as_ref()));
            }
            model.rbf = Some(Rbf::fit(&ys, dy, k, seed)?);
        }
        Ok(model)
    }

    /// Dimension of `y`.
    pub fn feature_dim(&self) -> usize {
        match self.spec.features {
            Features::Joints => self.robot.dof(),
            Features::ToolPose => 9,
            Features::Point { xy, .. } => {
                if xy {
                    2
                } else {
                    3
                }
            }
        }
    }

    /// Rows `r` of `J_F` (`Q` for joint space).
    pub fn task_dim(&self) -> usize {
        match self.spec.frame {
            Frame::Joint => self.robot.dof(),
            _ => self.spec.rows.len(),
        }
    }

    /// Length of `ψ(y)`.
    pub fn basis_dim(&self) -> usize {
        match (&self.spec.basis, &self.rbf) {
            (Basis::Rbf(_), Some(r)) => r.len(),
            (Basis::RbfLinear(_), Some(r)) => r.len() + self.feature_dim(),
            _ => self.feature_dim() + 1,
        }
    }

    /// The kinematics at state `x`, or `None` when neither `J_F` nor `y` reads them (joint frame,
    /// joint features).
    fn frames_at(&self, x: &[f64]) -> Option<crate::robot::Frames> {
        let needed = self.spec.frame != Frame::Joint || !matches!(self.spec.features, Features::Joints);
        needed.then(|| self.robot.frames(&x[..self.robot.dof()]))
    }

    /// `y(x)` from the state and its kinematics ([`TaskSpaceModel::frames_at`]).
    fn features(&self, x: &[f64], frames: Option<&crate::robot::Frames>) -> Vec<f64> {
        let q = self.robot.dof();
        let pose = || &frames.expect("the kinematics of pose features are computed").pose;
        match self.spec.features {
            Features::Joints => x[..q].to_vec(),
            Features::ToolPose => {
                let pose = pose();
                let (t, ex, ey) = (pose.translation, pose.x_axis(), pose.y_axis());
                vec![t.x, t.y, t.z, ex.x, ex.y, ex.z, ey.x, ey.y, ey.z]
            }
            Features::Point { frame, xy } => {
                let pose = pose();
                let tp = self.task_points.as_ref().expect("checked in new");
                let d: Vector3<f64> = tp.world(x) - pose.translation;
                let d = if frame == Frame::Tool { pose.rotation.transpose() * d } else { d };
                if xy {
                    vec![d.x, d.y]
                } else {
                    vec![d.x, d.y, d.z]
                }
            }
        }
    }

    /// `ψ(y)`.
    fn basis(&self, y: &[f64]) -> Vec<f64> {
        match &self.rbf {
            Some(r) => {
                let mut v = r.features(y).as_slice().to_vec();
                if matches!(self.spec.basis, Basis::RbfLinear(_)) {
                    v.extend_from_slice(y);
                }
                v
            }
            None => y.iter().copied().chain(std::iter::once(1.0)).collect(),
        }
    }

    /// `J_F(q)⁺` (`Q×r`), damped, from the kinematics ([`TaskSpaceModel::frames_at`]).
    fn inverse(&self, frames: Option<&crate::robot::Frames>) -> DMatrix<f64> {
        let q = self.robot.dof();
        match self.spec.frame {
            Frame::Joint => DMatrix::identity(q, q),
            frame => {
                let frames = frames.expect("the kinematics of a task frame are computed");
                let j = frames.jacobian();
                let rt = frames.pose.rotation.transpose();
                let mut jf = DMatrix::zeros(self.spec.rows.len(), q);
                for (i, &r) in self.spec.rows.iter().enumerate() {
                    let block = if r < 3 { 0 } else { 3 };
                    for c in 0..q {
                        jf[(i, c)] = if frame == Frame::Tool {
                            (0..3).map(|k| rt[(r - block, k)] * j[(block + k, c)]).sum()
                        } else {
                            j[(r, c)]
                        };
                    }
                }
                damped_pinv(&jf, DAMPING)
            }
        }
    }
}

impl Class for TaskSpaceModel {
    const NAME: &'static str = "task-space";
    fn spec(&self) -> Box<dyn ClassSpec> {
        Box::new(self.spec.clone())
    }
}

impl LinearModel for TaskSpaceModel {
    fn p(&self) -> usize {
        self.p
    }

    fn q(&self) -> usize {
        self.robot.dof()
    }

    fn dim(&self) -> usize {
        self.task_dim() * self.basis_dim() + self.q() * (self.q() + 1)
    }

    /// `G(x) = [J_F⁺ ⊗ ψ(y)ᵀ | I_Q ⊗ q̄ᵀ]`: column `i·K + k` is `ψ_k J_F⁺[:, i]` (parameter
    /// `V_ik`), column `rK + a(Q+1) + j` is `q̄_j e_a` (parameter `L_aj`).
    fn design(&self, x: &[f64], g: &mut [f64]) {
        let (q, d) = (self.q(), self.dim());
        let frames = self.frames_at(x);
        let jinv = self.inverse(frames.as_ref());
        let psi = self.basis(&self.features(x, frames.as_ref()));
        let (r, k) = (jinv.ncols(), psi.len());
        g.iter_mut().for_each(|v| *v = 0.0);
        for a in 0..q {
            let row = &mut g[a * d..(a + 1) * d];
            for i in 0..r {
                let ji = jinv[(a, i)];
                for (kk, &pk) in psi.iter().enumerate() {
                    row[i * k + kk] = ji * pk;
                }
            }
            let off = r * k + a * (q + 1);
            row[off..off + q].copy_from_slice(&x[..q]);
            row[off + q] = 1.0;
        }
    }

    /// Two blocks, `J_F⁺ ⊗ ψ(y)ᵀ` and `I_Q ⊗ (q, 1)ᵀ`.
    fn kron_blocks(&self) -> Vec<KronBlock> {
        let q = self.q();
        vec![
            // the joint frame's J_F⁺ is I_Q
            KronBlock { rows: self.task_dim(), features: self.basis_dim(), identity: self.spec.frame == Frame::Joint },
            KronBlock { rows: q, features: q + 1, identity: true },
        ]
    }

    fn kron_design(&self, x: &[f64], b: &mut [f64], phi: &mut [f64]) {
        let q = self.q();
        let frames = self.frames_at(x);
        let jinv = self.inverse(frames.as_ref());
        let psi = self.basis(&self.features(x, frames.as_ref()));
        let (r, k) = (jinv.ncols(), psi.len());
        for a in 0..q {
            for i in 0..r {
                b[a * r + i] = jinv[(a, i)];
            }
        }
        let b2 = &mut b[q * r..q * r + q * q];
        b2.fill(0.0);
        for a in 0..q {
            b2[a * q + a] = 1.0;
        }
        phi[..k].copy_from_slice(&psi);
        phi[k..k + q].copy_from_slice(&x[..q]);
        phi[k + q] = 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_round_trip_and_bad_specs_say_why() {
        for s in [
            "task:J=tool.xy,y=point.tool,v=rbf:20",
            "task:J=joint,y=q,v=linear",
            "task:J=base.xyzrxryrz,y=tool-pose,v=rbf:5",
            "task:J=tool.rz,y=point.base,v=linear",
            "task:J=tool.xy,y=point.tool.xy,v=rbf:7",
        ] {
            let spec: TaskSpaceSpec = s.parse().unwrap();
            assert_eq!(spec.to_string(), s);
        }
        for (bad, says) in [
            ("task:J=elbow.xy", "frame"),
            ("task:J=tool.xw", "rows"),
            ("task:J=tool.xx", "twice"),
            ("task:J=tool", "rows"),
            ("task:J=joint.x", "no rows"),
            ("task:J=tool.x,y=hand", "features"),
            ("task:J=tool.x,v=rbf:0", "basis"),
            ("rbf:4", "task:"),
        ] {
            let e = bad.parse::<TaskSpaceSpec>().unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn missing_task_points_and_short_states_are_errors() {
        let spec: TaskSpaceSpec = "task:J=tool.xy,y=point.tool,v=linear".parse().unwrap();
        let x = vec![0.1; 9];
        let e = TaskSpaceModel::new(spec.clone(), Robot::lwr3(), 9, None, &x, 0).unwrap_err().to_string();
        assert!(e.contains("task points"), "{e}");
        let far = TaskPoints::planar(8, [0.4, 0.0, 0.2]);
        assert!(TaskSpaceModel::new(spec.clone(), Robot::lwr3(), 9, Some(far), &x, 0).is_err());
        assert!(TaskSpaceModel::new(spec, Robot::lwr3(), 5, None, &x[..5], 0).is_err());
    }

    /// `G(x)θ` equals `J_F⁺ V ψ + L x̄` built from its definition.
    #[test]
    fn design_matches_its_definition() {
        let spec: TaskSpaceSpec = "task:J=tool.xy,y=point.tool,v=linear".parse().unwrap();
        let tp = TaskPoints::planar(7, [0.4, 0.0, 0.2]);
        let x = [0.1, -0.3, 0.2, 1.4, 0.1, -1.2, 0.3, 0.05, -0.1];
        let m = TaskSpaceModel::new(spec, Robot::lwr3(), 9, Some(tp.clone()), &x, 0).unwrap();
        let d = m.dim();
        assert_eq!(d, 2 * 4 + 7 * 8);
        let theta: Vec<f64> = (0..d).map(|i| ((i as f64) * 0.37).sin()).collect();
        let mut g = vec![0.0; 7 * d];
        m.design(&x, &mut g);
        let got: Vec<f64> = (0..7).map(|a| (0..d).map(|c| g[a * d + c] * theta[c]).sum()).collect();
        // direct: tool-frame x, y rows of J_p, damped inverse; y = Rᵀ(c_w − t)
        let robot = Robot::lwr3();
        let pose = robot.fk(&x[..7]);
        let jp = robot.jacobian(&x[..7]).rows(0, 3).into_owned();
        let jxy = (pose.rotation.transpose() * jp).rows(0, 2).into_owned();
        let jinv = damped_pinv(&jxy, DAMPING);
        let y = pose.rotation.transpose() * (tp.world(&x) - pose.translation);
        let psi = [y.x, y.y, y.z, 1.0];
        for a in 0..7 {
            let mut want = 0.0;
            for i in 0..2 {
                let v: f64 = (0..4).map(|k| theta[i * 4 + k] * psi[k]).sum();
                want += jinv[(a, i)] * v;
            }
            let l = &theta[8 + a * 8..8 + (a + 1) * 8];
            want += (0..7).map(|j| l[j] * x[j]).sum::<f64>() + l[7];
            assert!((got[a] - want).abs() < 1e-12, "row {a}: {} vs {want}", got[a]);
        }
    }
}
