//! The known constraint features `Φ_A(x)` of `A(x) = Λ Φ_A(x)` (thesis eq. 3.12, docs/methods.md §3.1): where
//! they come from (the user's choice, [`PhiSpec`]) and how one group evaluates them ([`FeatureMap`]).

use crate::cluster::Rbf;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// How the RBF variant chooses its number of features `K` and its ridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RbfFeatures {
    /// `K` features with the default ridge.
    Fixed(usize),
    /// `K` and the ridge chosen by held-out NPOE over a small grid (`rbf:auto`).
    Auto,
}

impl RbfFeatures {
    /// The one parser of `rbf:K` (`K ≥ 1`) and `rbf:auto` (also bare `rbf`); `None` when `s` does
    /// not start with `rbf`, an error naming `s` when it does but `K` is not a positive integer.
    pub fn parse(s: &str) -> Option<Result<Self>> {
        match s {
            "rbf" | "rbf:auto" => Some(Ok(RbfFeatures::Auto)),
            _ => crate::cluster::parse_rbf_count(s).map(|k| {
                k.map(RbfFeatures::Fixed)
                    .map_err(|_| Error::Invalid(format!("'{s}': K in rbf:K must be a positive integer (or 'auto')")))
            }),
        }
    }
}

/// The one specification of `Φ_A` (thesis eq. 3.12): the user's choice (`--phi`), the
/// estimator's option and what a fitted group records in the model file (`"phi"`). Parsed from
/// and printed as `data`, `jacobian`, `axes`, `identity`, `rbf:K` or `rbf:auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhiSpec {
    /// A per-sample `T×Q` matrix supplied with the data (`Phi_A` in the Dataset file).
    Data,
    /// The robot's geometric Jacobian `J(q)` (6×Q), `q` the first `Q` state coordinates.
    Jacobian,
    /// The robot's frame-axes Jacobian `J_axes(q)` (9×Q).
    Axes,
    /// The identity `I_Q`: a state-independent constraint in joint (action) space.
    Identity,
    /// Normalised Gaussian RBF features `φ(x) ⊗ I_Q` (`T = K·Q`) on k-means centres of the
    /// group's states (a fitted group stores its centres).
    Rbf(RbfFeatures),
}

impl PhiSpec {
    /// Parses `rbf:K` with a fixed K ≥ 1 (a model bundle needs the number of features).
    pub fn fixed_rbf(s: &str) -> Result<PhiSpec> {
        match RbfFeatures::parse(s) {
            Some(Ok(f @ RbfFeatures::Fixed(_))) => Ok(PhiSpec::Rbf(f)),
            _ => Err(Error::Invalid("expected rbf:K with K a positive integer, e.g. rbf:10".into())),
        }
    }

    /// Every name [`PhiSpec::from_str`] accepts, for help texts and messages.
    pub const NAMES: &'static str = "data, jacobian, axes, identity, rbf:K or rbf:auto";

    /// True for the robot's Jacobians, which need a robot (carried by the model).
    pub fn uses_robot(&self) -> bool {
        matches!(self, PhiSpec::Jacobian | PhiSpec::Axes)
    }

    /// True when `Φ_A` is computed from the state (so states must be finite).
    pub fn reads_state(&self) -> bool {
        matches!(self, PhiSpec::Jacobian | PhiSpec::Axes | PhiSpec::Rbf(_))
    }

    /// The fixed map `Φ_A(x)` this spec evaluates with `robot` for the Jacobians and `t` rows for
    /// `Data`; `None` for RBF features, whose centres are fitted per group.
    pub fn fixed_map<'r>(&self, t: usize, robot: &'r Robot) -> Option<FeatureMap<'r>> {
        match self {
            PhiSpec::Data => Some(FeatureMap::Data { t }),
            PhiSpec::Jacobian => Some(FeatureMap::Jacobian(robot)),
            PhiSpec::Axes => Some(FeatureMap::Axes(robot)),
            PhiSpec::Identity => Some(FeatureMap::Identity),
            PhiSpec::Rbf(_) => None,
        }
    }

    /// A phrase for reports ("robot Jacobian", "rbf:10").
    pub fn describe(&self) -> String {
        match self {
            PhiSpec::Data => "Phi_A from the data".into(),
            PhiSpec::Jacobian => "robot Jacobian".into(),
            PhiSpec::Axes => "robot frame-axes Jacobian".into(),
            PhiSpec::Identity => "identity".into(),
            PhiSpec::Rbf(_) => self.to_string(),
        }
    }
}

impl fmt::Display for PhiSpec {
    /// The name [`PhiSpec::from_str`] parses back.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PhiSpec::Data => f.write_str("data"),
            PhiSpec::Jacobian => f.write_str("jacobian"),
            PhiSpec::Axes => f.write_str("axes"),
            PhiSpec::Identity => f.write_str("identity"),
            PhiSpec::Rbf(RbfFeatures::Fixed(k)) => write!(f, "rbf:{k}"),
            PhiSpec::Rbf(RbfFeatures::Auto) => f.write_str("rbf:auto"),
        }
    }
}

impl FromStr for PhiSpec {
    type Err = Error;
    /// Parses `data`, `jacobian`, `axes`, `identity`, `rbf:K` or `rbf:auto` (bare `rbf` too).
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "data" => Ok(PhiSpec::Data),
            "jacobian" => Ok(PhiSpec::Jacobian),
            "axes" => Ok(PhiSpec::Axes),
            "identity" => Ok(PhiSpec::Identity),
            _ => match RbfFeatures::parse(s) {
                Some(r) => r.map(PhiSpec::Rbf),
                None => Err(Error::Invalid(format!("unknown Phi_A source '{s}' (expected {})", PhiSpec::NAMES))),
            },
        }
    }
}

impl Serialize for PhiSpec {
    /// Written as its name (`"jacobian"`, `"rbf:10"`).
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// The layouts a `PhiSpec` is read from: its name, or the tagged object bundles of version 1
/// wrote (`{"kind": "rbf", "k": 10}`).
#[derive(Deserialize)]
#[serde(untagged)]
enum PhiSpecFile {
    Name(String),
    Tagged { kind: String, k: Option<usize> },
}

impl<'de> Deserialize<'de> for PhiSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = match PhiSpecFile::deserialize(d)? {
            PhiSpecFile::Name(s) => s,
            PhiSpecFile::Tagged { kind, k: Some(k) } if kind == "rbf" => format!("rbf:{k}"),
            PhiSpecFile::Tagged { kind, .. } => kind,
        };
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// `Φ_A` as one fitted group evaluates it.
#[derive(Debug, Clone, Copy)]
pub enum FeatureMap<'a> {
    /// Per-sample matrices with `t` rows, supplied by the caller.
    Data {
        /// Rows `T` of every matrix.
        t: usize,
    },
    /// `J(q)`, 6×Q, `q` the first `Q` state coordinates.
    Jacobian(&'a Robot),
    /// `J_axes(q)`, 9×Q.
    Axes(&'a Robot),
    /// `I_Q`.
    Identity,
    /// `φ(x) ⊗ I_Q`, block `k` of the `K·Q` rows being `φ_k(x) I_Q`.
    Rbf(&'a Rbf),
}

impl FeatureMap<'_> {
    /// The spec written in the model file (`rbf:K` with this map's `K`).
    pub fn spec(&self) -> PhiSpec {
        match self {
            FeatureMap::Data { .. } => PhiSpec::Data,
            FeatureMap::Jacobian(_) => PhiSpec::Jacobian,
            FeatureMap::Axes(_) => PhiSpec::Axes,
            FeatureMap::Identity => PhiSpec::Identity,
            FeatureMap::Rbf(r) => PhiSpec::Rbf(RbfFeatures::Fixed(r.len())),
        }
    }

    /// Rows `T` of `Φ_A` for actions of dimension `q`.
    pub fn rows(&self, q: usize) -> usize {
        match self {
            FeatureMap::Data { t } => *t,
            FeatureMap::Jacobian(_) => 6,
            FeatureMap::Axes(_) => 9,
            FeatureMap::Identity => q,
            FeatureMap::Rbf(r) => r.len() * q,
        }
    }

    /// Checks that the map can be evaluated on states of dimension `p` and actions of dimension `q`.
    pub fn check_dims(&self, p: usize, q: usize) -> Result<()> {
        match self {
            FeatureMap::Jacobian(r) | FeatureMap::Axes(r) if r.dof() != q || p < q => Err(Error::Shape(format!(
                "robot '{}' has {} joints but the actions have Q = {q} and the states P = {p} (the joint angles are the first Q state coordinates)",
                r.name,
                r.dof()
            ))),
            FeatureMap::Rbf(r) if r.p != p => {
                Err(Error::Shape(format!("the RBF features are on {}-dimensional states but the data have P = {p}", r.p)))
            }
            _ => Ok(()),
        }
    }

    /// The file's `Φ_A` of sample `i` of `data` (row-major `T×Q`, read in place) when this map
    /// reads the data's matrices (`Data`); `None` for every other map, which computes its own.
    pub fn given<'d>(&self, data: &'d crate::data::Dataset, i: usize) -> Option<&'d [f64]> {
        match (self, &data.phi_a) {
            (FeatureMap::Data { .. }, Some((t, v))) => Some(&v[i * t * data.q..(i + 1) * t * data.q]),
            _ => None,
        }
    }

    /// `v = Φ_A(x) u` written into `out` (length `rows(q)`); `given` is the row-major `T×Q`
    /// matrix for `Data`.
    pub fn apply(&self, x: &[f64], given: Option<&[f64]>, u: &[f64], out: &mut [f64]) {
        let q = u.len();
        match self {
            FeatureMap::Data { t } => {
                let m = given.unwrap_or(&[]);
                for (r, o) in out.iter_mut().enumerate().take(*t) {
                    let row = &m[r * q..(r + 1) * q];
                    *o = row.iter().zip(u).map(|(a, b)| a * b).sum();
                }
            }
            FeatureMap::Jacobian(_) | FeatureMap::Axes(_) => {
                let m = self.robot_matrix(x, q);
                for (r, o) in out.iter_mut().enumerate() {
                    *o = (0..q).map(|c| m[(r, c)] * u[c]).sum();
                }
            }
            FeatureMap::Identity => out.copy_from_slice(u),
            FeatureMap::Rbf(rbf) => {
                let phi = rbf.features(x);
                for (k, &f) in phi.iter().enumerate() {
                    for (o, &ui) in out[k * q..(k + 1) * q].iter_mut().zip(u) {
                        *o = f * ui;
                    }
                }
            }
        }
    }

    /// `Φ_A(x)` written column-major into `out` (length `rows(q)·q`); `given` is the row-major
    /// `T×Q` matrix for `Data`.
    pub fn fill_matrix(&self, x: &[f64], given: Option<&[f64]>, q: usize, out: &mut [f64]) {
        let t = self.rows(q);
        match self {
            FeatureMap::Data { .. } => {
                let m = given.unwrap_or(&[]);
                for (c, col) in out.chunks_mut(t).enumerate() {
                    for (r, o) in col.iter_mut().enumerate() {
                        *o = m[r * q + c];
                    }
                }
            }
            FeatureMap::Jacobian(_) | FeatureMap::Axes(_) => out.copy_from_slice(self.robot_matrix(x, q).as_slice()),
            FeatureMap::Identity | FeatureMap::Rbf(_) => {
                let mut e = vec![0.0; q];
                for (c, col) in out.chunks_mut(t).enumerate() {
                    e[c] = 1.0;
                    self.apply(x, given, &e, col);
                    e[c] = 0.0;
                }
            }
        }
    }

    /// `A(x) = Λ Φ_A(x)` (`S×Q`) for `Λ` (`S×T`); `given` is the row-major `T×Q` matrix for
    /// `Data` (read in place, no copy).
    pub fn constraint_matrix(
        &self,
        lambda: &DMatrix<f64>,
        x: &[f64],
        q: usize,
        given: Option<&[f64]>,
    ) -> Result<DMatrix<f64>> {
        match (self, given) {
            (FeatureMap::Data { t }, Some(m)) if m.len() == t * q => {
                let mut a = DMatrix::zeros(lambda.nrows(), q);
                for r in 0..lambda.nrows() {
                    for k in 0..*t {
                        let l = lambda[(r, k)];
                        for c in 0..q {
                            a[(r, c)] += l * m[k * q + c];
                        }
                    }
                }
                Ok(a)
            }
            (FeatureMap::Data { t }, _) => {
                Err(Error::Shape(format!("the constraint expects a {t}×{q} Phi_A with every sample")))
            }
            _ => Ok(lambda * self.matrix(x, q, None)?),
        }
    }

    /// `Φ_A(x)` (`T×Q`); `given` is required for `Data` and must then be `T×Q`.
    pub fn matrix(&self, x: &[f64], q: usize, given: Option<&DMatrix<f64>>) -> Result<DMatrix<f64>> {
        match self {
            FeatureMap::Data { t } => {
                let m = given.ok_or_else(|| {
                    Error::Invalid(
                        "this constraint expects Phi_A with every sample (\"phi\": \"data\") but none was given".into(),
                    )
                })?;
                if m.shape() != (*t, q) {
                    return Err(Error::Shape(format!(
                        "Phi_A is {}×{} but the constraint expects {t}×{q}",
                        m.nrows(),
                        m.ncols()
                    )));
                }
                Ok(m.clone())
            }
            FeatureMap::Jacobian(_) | FeatureMap::Axes(_) => {
                self.check_dims(x.len(), q)?;
                Ok(self.robot_matrix(x, q))
            }
            FeatureMap::Identity => Ok(DMatrix::identity(q, q)),
            FeatureMap::Rbf(rbf) => {
                let phi = rbf.features(x);
                let mut m = DMatrix::zeros(phi.len() * q, q);
                for (k, &f) in phi.iter().enumerate() {
                    for i in 0..q {
                        m[(k * q + i, i)] = f;
                    }
                }
                Ok(m)
            }
        }
    }
}

impl FeatureMap<'_> {
    /// The robot Jacobian at `q = x[..Q]` (dimensions checked by the caller).
    fn robot_matrix(&self, x: &[f64], q: usize) -> DMatrix<f64> {
        match self {
            FeatureMap::Jacobian(r) => r.jacobian(&x[..q]),
            FeatureMap::Axes(r) => r.axes_jacobian(&x[..q]),
            _ => DMatrix::identity(q, q),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apply_equals_matrix_times_u() {
        let rbf = Rbf::new(2, vec![0.0, 0.0, 1.0, 0.5, -1.0, 0.2], 0.3).unwrap();
        let x = [0.3, -0.1];
        let u = [0.5, -2.0, 1.5];
        let given = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, -1.0, 0.0, 4.0]);
        let given_rm: Vec<f64> = given.transpose().iter().copied().collect();
        for map in [FeatureMap::Data { t: 2 }, FeatureMap::Identity, FeatureMap::Rbf(&rbf)] {
            let m = map.matrix(&x, 3, Some(&given)).unwrap();
            assert_eq!(m.nrows(), map.rows(3));
            let want = &m * nalgebra::DVector::from_column_slice(&u);
            let mut got = vec![0.0; map.rows(3)];
            map.apply(&x, Some(&given_rm), &u, &mut got);
            assert!((nalgebra::DVector::from_vec(got) - want).norm() < 1e-14);
            let mut full = vec![0.0; m.len()];
            map.fill_matrix(&x, Some(&given_rm), 3, &mut full);
            assert_eq!(full, m.as_slice());
        }
        let robot = Robot::lwr3();
        let q7 = [0.1, -0.4, 0.3, 1.2, -0.2, 0.5, 0.05, 9.0];
        let u7 = [0.3, -0.1, 0.2, 0.5, -0.7, 0.1, 0.4];
        for map in [FeatureMap::Jacobian(&robot), FeatureMap::Axes(&robot)] {
            let m = map.matrix(&q7, 7, None).unwrap();
            assert_eq!(m.nrows(), map.rows(7));
            let want = &m * nalgebra::DVector::from_column_slice(&u7);
            let mut got = vec![0.0; map.rows(7)];
            map.apply(&q7, None, &u7, &mut got);
            assert!((nalgebra::DVector::from_vec(got) - want).norm() < 1e-14);
            assert!(map.matrix(&q7[..6], 7, None).is_err());
        }
        assert!(FeatureMap::Data { t: 3 }.matrix(&x, 3, Some(&given)).is_err());
        assert!(FeatureMap::Data { t: 2 }.matrix(&x, 3, None).is_err());
    }

    #[test]
    fn parses_sources() {
        assert_eq!("rbf:12".parse::<PhiSpec>().unwrap(), PhiSpec::Rbf(RbfFeatures::Fixed(12)));
        assert_eq!("rbf:auto".parse::<PhiSpec>().unwrap(), PhiSpec::Rbf(RbfFeatures::Auto));
        assert!("rbf:0".parse::<PhiSpec>().is_err());
        assert!("bogus".parse::<PhiSpec>().is_err());
    }

    #[test]
    fn spec_round_trips_through_its_name_and_json() {
        for s in ["data", "jacobian", "axes", "identity", "rbf:7", "rbf:auto"] {
            let spec: PhiSpec = s.parse().unwrap();
            assert_eq!(spec.to_string(), s);
            let json = serde_json::to_string(&spec).unwrap();
            assert_eq!(serde_json::from_str::<PhiSpec>(&json).unwrap(), spec);
        }
        // Bundles of version 1 wrote a tagged object.
        let old: PhiSpec = serde_json::from_str(r#"{"kind": "rbf", "k": 4}"#).unwrap();
        assert_eq!(old, PhiSpec::Rbf(RbfFeatures::Fixed(4)));
        assert_eq!(serde_json::from_str::<PhiSpec>(r#"{"kind": "axes"}"#).unwrap(), PhiSpec::Axes);
        assert!(serde_json::from_str::<PhiSpec>(r#""rbf:0""#).is_err());
    }
}
