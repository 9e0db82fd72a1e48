//! Serial-arm kinematics: forward kinematics and Jacobians (docs/methods.md §2.1, docs/robots.md).
//!
//! A robot is data, not code: a chain of joints from its base to its tool, each an origin on its
//! parent plus a motion (a rotation about, or a translation along, an axis) with lower and upper
//! limits. Two ways build one: a standard Denavit–Hartenberg table in a small TOML file
//! ([`Robot::from_toml_file`], each joint `Rz(q_i + θ_offset,i) · Tz(d_i) · Tx(a_i) · Rx(α_i)`),
//! and a URDF file, the chain from a base link to a tip link ([`Robot::from_urdf_file`]; fixed
//! joints fold into the next origin). The DLR LWR-III / KUKA LWR of the thesis is built in
//! ([`Robot::lwr3`]); the presets are files under `crates/nullspace/presets/`.

mod file;
mod kinematics;
mod stored;
mod urdf;

pub use kinematics::{Chain, Frames, Pose};

use crate::error::{Error, Result};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// Most joints a robot file may declare (a URDF counts every joint, moving or fixed, before it is
/// parsed): a serial arm has a few dozen at most, and the budget keeps a crafted file's memory
/// bounded.
pub const MAX_JOINTS: usize = 1000;

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    /// A rotation about the axis, between the limits.
    #[default]
    Revolute,
    /// A rotation about the axis without stops; its limits are `[−π, π]` for sampling poses.
    Continuous,
    /// A translation along the axis, between the limits (m).
    Prismatic,
}

impl JointKind {
    /// True for a joint that rotates (revolute or continuous).
    pub fn rotates(self) -> bool {
        self != JointKind::Prismatic
    }
}

/// A rigid transform: `x ↦ rotation · x + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Rotation (parent ← child).
    pub rotation: Matrix3<f64>,
    /// Translation of the child's origin in the parent frame (m).
    pub translation: Vector3<f64>,
}

impl Transform {
    /// The identity.
    pub fn identity() -> Self {
        Transform { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    /// `self · other`: first `other`, then `self`.
    pub fn then(&self, other: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }
}

/// Where a joint sits on its parent link and which axis it moves about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointFrame {
    /// A standard DH row: the joint turns about the parent frame's `z` axis, then the link's
    /// constants follow, `T = Rz(q + theta_offset) · Tz(d) · Tx(a) · Rx(alpha)`.
    Dh {
        /// Offset along the previous `z` axis (m).
        d: f64,
        /// Length along the rotated `x` axis (m).
        a: f64,
        /// Twist about the new `x` axis (rad).
        alpha: f64,
        /// Constant added to the joint angle before `Rz` (rad).
        theta_offset: f64,
    },
    /// A URDF joint: `T = origin · motion(q)`, the motion about or along the unit `axis` given in
    /// the joint's own frame.
    Origin {
        /// The joint frame in the parent frame (fixed joints before it folded in).
        origin: Transform,
        /// Unit axis of the motion in the joint frame.
        axis: Vector3<f64>,
    },
}

/// One moving joint of a serial arm: its name, motion, frame and limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name, as a URDF or a ROS `JointState` message spells it (e.g.
    /// "shoulder_pan_joint"); model files written before names existed leave it empty.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// Where it sits and which axis it moves about.
    pub frame: JointFrame,
    /// Lower limit (rad, or m for a prismatic joint).
    pub lower: f64,
    /// Upper limit, above `lower`.
    pub upper: f64,
}

impl Joint {
    /// A revolute DH joint named `name` with no angle offset and the symmetric limit
    /// `[−limit, limit]`; `alpha` and `limit` in radians.
    pub fn dh(name: &str, d: f64, a: f64, alpha: f64, limit: f64) -> Self {
        Joint {
            name: name.into(),
            kind: JointKind::Revolute,
            frame: JointFrame::Dh { d, a, alpha, theta_offset: 0.0 },
            lower: -limit,
            upper: limit,
        }
    }

    /// The middle of the joint's range, `(lower + upper) / 2`.
    pub fn centre(&self) -> f64 {
        (self.lower + self.upper) / 2.0
    }

    /// Half the joint's range, `(upper − lower) / 2`.
    pub fn half_range(&self) -> f64 {
        (self.upper - self.lower) / 2.0
    }
}

/// A serial arm: a named chain of moving joints from the base frame to the tool frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Name used in reports and files (e.g. "lwr3").
    pub name: String,
    /// Moving joints from base to end effector.
    pub joints: Vec<Joint>,
    /// The tool frame in the last joint's frame (fixed joints after the last moving joint, e.g.
    /// a URDF's flange and hand); the identity for a DH table.
    pub tool: Transform,
}

/// Names accepted by [`Robot::preset`], first the canonical one of each arm.
pub const PRESETS: &[&str] = &["lwr3", "ur5", "panda"];

impl Robot {
    /// `q` joints whose kinematics nothing reads: what a joint-space policy model
    /// (`task:J=joint,y=q`, a function of the joint angles mapped by the identity) records as its
    /// arm, so that it needs no robot. Every joint turns about the base's z axis.
    pub fn joint_space(q: usize) -> Robot {
        let joints = (0..q).map(|i| Joint::dh(&format!("q{i}"), 0.0, 0.0, 0.0, std::f64::consts::PI)).collect();
        Robot { name: "joint-space".into(), joints, tool: Transform::identity() }
    }

    /// The 7-DOF DLR LWR-III / KUKA LWR of the thesis (docs/methods.md §2.1 DH table), joints
    /// named after KUKA's A1, A2, E1, A3, A4, A5, A6.
    pub fn lwr3() -> Robot {
        let deg = |x: f64| x.to_radians();
        let joints = vec![
            Joint::dh("lwr_a1_joint", 0.31, 0.0, FRAC_PI_2, deg(170.0)),
            Joint::dh("lwr_a2_joint", 0.0, 0.0, -FRAC_PI_2, deg(120.0)),
            Joint::dh("lwr_e1_joint", 0.40, 0.0, -FRAC_PI_2, deg(170.0)),
            Joint::dh("lwr_a3_joint", 0.0, 0.0, FRAC_PI_2, deg(120.0)),
            Joint::dh("lwr_a4_joint", 0.39, 0.0, FRAC_PI_2, deg(170.0)),
            Joint::dh("lwr_a5_joint", 0.0, 0.0, -FRAC_PI_2, deg(120.0)),
            Joint::dh("lwr_a6_joint", 0.078, 0.0, 0.0, deg(170.0)),
        ];
        Robot { name: "lwr3".into(), joints, tool: Transform::identity() }
    }

    /// A built-in arm by name: "lwr3" (aliases "lwr", "lwr-iii", "kuka-lwr"), "ur5" (the 6-DOF
    /// Universal Robots UR5, standard DH) or "panda" (the 7-DOF Franka Emika Panda from its URDF,
    /// base `panda_link0` to tip `panda_hand`).
    pub fn preset(name: &str) -> Result<Robot> {
        match name.trim().to_ascii_lowercase().as_str() {
            "lwr3" | "lwr" | "lwr-iii" | "lwr3-iii" | "kuka-lwr" => Ok(Robot::lwr3()),
            "ur5" => Robot::from_toml_str(include_str!("../../presets/ur5.toml")),
            "panda" | "franka" | "franka-panda" => Robot::from_urdf_str(
                include_str!("../../presets/panda.urdf"),
                "panda.urdf",
                &ChainEnds { base: None, tip: Some("panda_hand".into()) },
            ),
            other => {
                Err(Error::Invalid(format!("unknown robot preset '{other}'; valid presets: {}", PRESETS.join(", "))))
            }
        }
    }

    /// Parses a robot from TOML text (format in `docs/robots.md`); see [`Robot::from_toml_file`].
    pub fn from_toml_str(text: &str) -> Result<Robot> {
        file::parse(text, "<robot TOML>")
    }

    /// Loads a robot from a TOML file holding its name and DH table; a missing or malformed field
    /// is an error naming the field, the joint and the file.
    pub fn from_toml_file(path: &std::path::Path) -> Result<Robot> {
        let text = crate::data::read_text(path, "a robot TOML file")?;
        file::parse(&text, &path.display().to_string())
    }

    /// The chain of a URDF document from `ends.base` to `ends.tip` (defaults: the root link and
    /// the end of the only, or the longest, chain); `src` names the file in error messages.
    pub fn from_urdf_str(text: &str, src: &str, ends: &ChainEnds) -> Result<Robot> {
        urdf::parse(text, src, ends)
    }

    /// Loads the chain from `ends.base` to `ends.tip` of a URDF file (meshes, inertia and
    /// collision read past); see [`Robot::from_urdf_str`].
    pub fn from_urdf_file(path: &std::path::Path, ends: &ChainEnds) -> Result<Robot> {
        let text = crate::data::read_text(path, "a URDF file")?;
        urdf::parse(&text, &path.display().to_string(), ends)
    }

    /// A preset name or the path of a robot file: a URDF (`.urdf`, chain from `ends`) or a DH
    /// table (`.toml`, or anything containing `/` or `\`).
    pub fn from_name_or_file(s: &str) -> Result<Robot> {
        Robot::load(s, &ChainEnds::default())
    }

    /// [`Robot::from_name_or_file`] with the chain's ends for a URDF; `--base`/`--tip` given
    /// with a preset or a TOML file are an error.
    pub fn load(s: &str, ends: &ChainEnds) -> Result<Robot> {
        let lower = s.to_ascii_lowercase();
        if lower.ends_with(".urdf") || lower.ends_with(".xml") {
            return Robot::from_urdf_file(std::path::Path::new(s), ends);
        }
        if ends.base.is_some() || ends.tip.is_some() {
            return Err(Error::Invalid(format!(
                "--base and --tip choose a chain of a URDF file; '{s}' is a preset or a DH table"
            )));
        }
        if lower.ends_with(".toml") || s.contains('/') || s.contains('\\') {
            Robot::from_toml_file(std::path::Path::new(s))
        } else {
            Robot::preset(s)
        }
    }

    /// The robot as TOML text that [`Robot::from_toml_str`] reads back; `None` when it is not a
    /// DH table (a URDF chain).
    pub fn to_toml_string(&self) -> Option<String> {
        file::render(self)
    }

    /// Number of joints `Q`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The joints' names from base to tip, one per joint (match a `JointState`'s names against
    /// these to put its positions in joint order). A joint without a name (a model file written
    /// before names existed) is `joint<i>`, 1-based.
    pub fn joint_names(&self) -> Vec<String> {
        let name = |(i, j): (usize, &Joint)| if j.name.is_empty() { format!("joint{}", i + 1) } else { j.name.clone() };
        self.joints.iter().enumerate().map(name).collect()
    }

    /// Joint limits `[lower, upper]` (rad, or m for a prismatic joint), one pair per joint.
    pub fn limits(&self) -> Vec<[f64; 2]> {
        self.joints.iter().map(|j| [j.lower, j.upper]).collect()
    }

    /// The same arm up to rounding: the same limits and tool pose at a few configurations (a DH
    /// file in degrees converts with an ulp of error; a URDF of a DH arm places its frames
    /// differently).
    pub fn same_arm(&self, other: &Robot) -> bool {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9;
        self.dof() == other.dof()
            && self.limits().iter().flatten().zip(other.limits().iter().flatten()).all(|(&x, &y)| close(x, y))
            && [0.0, 0.4, -0.9].iter().all(|&s| {
                let q: Vec<f64> = (0..self.dof()).map(|i| s * (1.0 + i as f64 * 0.3).sin()).collect();
                let (p, r) = (self.fk(&q), other.fk(&q));
                (p.translation - r.translation).norm() <= 1e-9 && (p.rotation - r.rotation).norm() <= 1e-9
            })
    }

    /// Checks that `q` has one entry per joint and is finite.
    pub fn check_q(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(Error::Shape(format!(
                "joint vector has {} entries but robot '{}' has {} joints",
                q.len(),
                self.name,
                self.dof()
            )));
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("joint {} angle is {}", i + 1, q[i])));
        }
        Ok(())
    }
}

/// The ends of the chain to take from a URDF file: link names, `None` for the default (the root
/// link; the end of the only, or the longest, chain).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChainEnds {
    /// The base link (`--base LINK`).
    pub base: Option<String>,
    /// The tip link (`--tip LINK`).
    pub tip: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lwr_matches_its_preset_file() {
        let f = Robot::from_toml_str(include_str!("../../presets/lwr3.toml")).unwrap();
        assert_eq!(f.name, "lwr3");
        assert_eq!(f.dof(), 7);
        for (a, b) in f.joints.iter().zip(&Robot::lwr3().joints) {
            let (
                JointFrame::Dh { d, a: la, alpha, theta_offset },
                JointFrame::Dh { d: d2, a: la2, alpha: al2, theta_offset: t2 },
            ) = (a.frame, b.frame)
            else {
                panic!("DH joints expected");
            };
            assert!((d - d2).abs() < 1e-15 && (la - la2).abs() < 1e-15);
            assert!(
                (alpha - al2).abs() < 1e-12 && (a.upper - b.upper).abs() < 1e-12 && (a.lower - b.lower).abs() < 1e-12
            );
            assert_eq!(theta_offset, t2);
            assert_eq!(a.name, b.name);
        }
    }

    #[test]
    fn presets_and_round_trip() {
        assert_eq!(Robot::preset("KUKA-LWR").unwrap(), Robot::lwr3());
        assert_eq!(Robot::preset("ur5").unwrap().dof(), 6);
        assert_eq!(Robot::preset("panda").unwrap().dof(), 7);
        let e = Robot::preset("puma").unwrap_err().to_string();
        assert!(e.contains("puma") && e.contains("lwr3"), "{e}");
        let r = Robot::preset("ur5").unwrap();
        assert_eq!(Robot::from_toml_str(&r.to_toml_string().unwrap()).unwrap(), r);
        assert!(Robot::preset("panda").unwrap().to_toml_string().is_none());
        let e = Robot::load("ur5", &ChainEnds { tip: Some("tool0".into()), base: None }).unwrap_err().to_string();
        assert!(e.contains("URDF"), "{e}");
    }

    #[test]
    fn joint_names_of_presets_and_defaults() {
        let lwr = Robot::lwr3();
        assert_eq!(lwr.joint_names()[2], "lwr_e1_joint");
        let ur5 = Robot::preset("ur5").unwrap();
        let names = [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ];
        assert_eq!(ur5.joint_names(), names);
        let panda = Robot::preset("panda").unwrap();
        assert_eq!(panda.joint_names(), (1..=7).map(|i| format!("panda_joint{i}")).collect::<Vec<_>>());
        let two = "[[joint]]\nd = 0\na = 1\nalpha = 0\nlimit = 1\n[[joint]]\nname = \"b\"\nd = 0\na = 1\nalpha = 0\nlimit = 1\n";
        assert_eq!(Robot::from_toml_str(two).unwrap().joint_names(), ["joint1", "b"]);
        let e =
            Robot::from_toml_str(&two.replace("[[joint]]\nd", "[[joint]]\nname = \"b\"\nd")).unwrap_err().to_string();
        assert!(e.contains("'b'") && e.contains("twice"), "{e}");
    }

    #[test]
    fn bad_joint_vectors_are_errors() {
        let r = Robot::lwr3();
        assert!(matches!(r.check_q(&[0.0; 6]), Err(Error::Shape(_))));
        assert!(matches!(r.check_q(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]), Err(Error::NonFinite(_))));
        assert!(r.check_q(&[0.0; 7]).is_ok());
    }
}
