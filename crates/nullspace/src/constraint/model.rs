//! The fitted constraint model: one estimate `Λ̃` per constraint group, and the projection
//! `Ñ(x) = I − (Λ̃Φ_A(x))⁺(Λ̃Φ_A(x))` (docs/methods.md §3.1) it answers for any state. Saved as JSON
//! (format in docs/constraint.md).

use super::baseline::BaselineGroup;
use super::features::{FeatureMap, PhiSpec};
use crate::cluster::Rbf;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::metrics::projection::{self, ProjectionErrors};
use crate::robot::Robot;
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The tag written as `"format"` so that other JSON files are recognised as such.
pub const FORMAT: &str = "nullspace-constraint-model";
/// Version of the model file layout.
pub const VERSION: u32 = 1;

/// Which estimator produced a group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The exact closed form (docs/methods.md §3.1).
    ClosedForm,
    /// The closed form on forced actions `u_full` with task features (docs/methods.md §3.1, forced action).
    ForcedAction,
    /// The literature's hyperspherical-angle estimator (docs/methods.md §3.2).
    Baseline,
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Method::ClosedForm => "closed-form",
            Method::ForcedAction => "forced-action",
            Method::Baseline => "baseline",
        })
    }
}

/// How the rows of `lambda` are normalised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalisation {
    /// `Λ̃Λ̃ᵀ = I` (thesis eq. 3.13).
    Orthonormal,
    /// `Λ̃ M Λ̃ᵀ = I` with `M = mean_n Φ_A(x_n)Φ_A(x_n)ᵀ`: every row has mean `‖a_k(x_n)‖² = 1` over
    /// the data (RBF features; see [`super::state_dependent`]).
    Data,
}

/// What a group's estimate consists of beyond `Λ̃`: the one place that says which parts a group
/// carries, so that no reader checks optional fields by hand.
#[derive(Debug, Clone, PartialEq)]
pub enum GroupEstimate {
    /// A fixed `Λ̃` on a fixed `Φ_A` (closed form, forced action).
    Fixed,
    /// A fixed `Λ̃` on RBF features `φ(x) ⊗ I_Q` of the group's own centres (state-dependent
    /// estimator, [`super::state_dependent`]).
    Rbf {
        /// The feature map (centres, width).
        rbf: Rbf,
        /// Ridge of the fit (relative to the mean eigenvalue of `D`).
        ridge: f64,
    },
    /// The baseline's hyperspherical angles (docs/methods.md §3.2): constant (`rbf` is `None`, `lambda`
    /// holds the `Λ̃` they give), or linear in RBF features of the state (`lambda` empty, as `Λ`
    /// changes with the state).
    Angles {
        /// The fitted angles.
        angles: BaselineGroup,
        /// RBF features of the state the angles depend on.
        rbf: Option<Rbf>,
    },
}

/// One constraint group's estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GroupFile", into = "GroupFile")]
pub struct ConstraintGroup {
    /// The group's `constraint` label.
    pub constraint: i64,
    /// Constraint dimension `S`.
    pub dim: usize,
    /// `Λ̃`, `S×T`, row by row.
    pub lambda: Vec<Vec<f64>>,
    /// Spectrum the estimate was read from, ascending (`T` values: `D`'s eigenvalues divided by
    /// the number of samples, or the generalised ones for RBF features).
    pub eigenvalues: Vec<f64>,
    /// The `Φ_A` the group expects.
    pub phi: PhiSpec,
    /// Rows `T` of `Φ_A`.
    pub t: usize,
    /// Samples the group was fitted on.
    pub samples: usize,
    /// Estimator that produced the group.
    pub method: Method,
    /// True when `S` was chosen from the spectrum, false when given.
    pub dim_auto: bool,
    /// Row normalisation of `lambda`.
    pub normalisation: Normalisation,
    /// Spectrum the dimension was chosen from when it differs from `eigenvalues`, ascending: the
    /// closed form's noise-whitened spectrum (`T` generalised eigenvalues of `D w = μ M w`,
    /// `constraint::dimension`) when `S` was chosen (the forced action's always); with RBF features the mean
    /// normalised local action spectrum (`Q` values).
    pub dim_spectrum: Option<Vec<f64>>,
    /// The parts of the estimate beside `Λ̃`.
    pub estimate: GroupEstimate,
    /// The projection error `mean_n ‖A_n⁺A_n u_n‖²` of the closed form and after refinement
    /// (`constraint::refine`), when refined.
    pub objectives: Option<super::refine::Objectives>,
    /// The candidates `rbf:auto` scored by cross-validated NPOE and its choice
    /// (`constraint::selection`).
    pub selection: Option<super::selection::Selection>,
    /// The rank of `Φ_A`'s rows over the group's samples when it is below `T` (rows zero or
    /// dependent there, left out of the estimate: `constraint::closed_form::FeatureSpan`).
    pub feature_rank: Option<usize>,
}

/// The file layout of a [`ConstraintGroup`] (docs/constraint.md): the estimate's parts as
/// optional fields, as version 1 has always written them.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GroupFile {
    constraint: i64,
    dim: usize,
    lambda: Vec<Vec<f64>>,
    eigenvalues: Vec<f64>,
    phi: PhiSpec,
    t: usize,
    samples: usize,
    method: Method,
    dim_auto: bool,
    normalisation: Normalisation,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rbf: Option<Rbf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ridge: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    dim_spectrum: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    baseline: Option<BaselineGroup>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    angle_rbf: Option<Rbf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    objectives: Option<super::refine::Objectives>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    selection: Option<super::selection::Selection>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    feature_rank: Option<usize>,
}

impl TryFrom<GroupFile> for ConstraintGroup {
    type Error = String;
    fn try_from(f: GroupFile) -> std::result::Result<Self, String> {
        let g = f.constraint;
        let estimate = match (f.rbf, f.baseline, f.angle_rbf) {
            (None, None, None) => GroupEstimate::Fixed,
            (Some(rbf), None, None) => GroupEstimate::Rbf { rbf, ridge: f.ridge.unwrap_or(0.0) },
            (None, Some(angles), rbf) => GroupEstimate::Angles { angles, rbf },
            (_, None, Some(_)) => return Err(format!("group {g}: \"angle_rbf\" without \"baseline\" angles")),
            (Some(_), Some(_), _) => return Err(format!("group {g}: both \"rbf\" features and \"baseline\" angles")),
        };
        Ok(ConstraintGroup {
            constraint: f.constraint,
            dim: f.dim,
            lambda: f.lambda,
            eigenvalues: f.eigenvalues,
            phi: f.phi,
            t: f.t,
            samples: f.samples,
            method: f.method,
            dim_auto: f.dim_auto,
            normalisation: f.normalisation,
            dim_spectrum: f.dim_spectrum,
            estimate,
            objectives: f.objectives,
            selection: f.selection,
            feature_rank: f.feature_rank,
        })
    }
}

impl From<ConstraintGroup> for GroupFile {
    fn from(g: ConstraintGroup) -> Self {
        let (rbf, ridge, baseline, angle_rbf) = match g.estimate {
            GroupEstimate::Fixed => (None, None, None, None),
            GroupEstimate::Rbf { rbf, ridge } => (Some(rbf), Some(ridge), None, None),
            GroupEstimate::Angles { angles, rbf } => (None, None, Some(angles), rbf),
        };
        GroupFile {
            constraint: g.constraint,
            dim: g.dim,
            lambda: g.lambda,
            eigenvalues: g.eigenvalues,
            phi: g.phi,
            t: g.t,
            samples: g.samples,
            method: g.method,
            dim_auto: g.dim_auto,
            normalisation: g.normalisation,
            rbf,
            ridge,
            dim_spectrum: g.dim_spectrum,
            baseline,
            angle_rbf,
            objectives: g.objectives,
            selection: g.selection,
            feature_rank: g.feature_rank,
        }
    }
}

/// A group's `Λ̃`: fixed, or depending on the state through the baseline's angles.
#[derive(Debug, Clone)]
pub enum GroupLambda<'a> {
    /// One `S×T` matrix for every state.
    Fixed(DMatrix<f64>),
    /// `Λ(x)` from angles linear in RBF features of `x`.
    Angles {
        /// The fitted angles.
        group: &'a BaselineGroup,
        /// The features the angles depend on.
        rbf: &'a Rbf,
    },
}

impl GroupLambda<'_> {
    /// `Λ̃` at state `x`.
    pub fn at(&self, x: &[f64]) -> Result<std::borrow::Cow<'_, DMatrix<f64>>> {
        match self {
            GroupLambda::Fixed(l) => Ok(std::borrow::Cow::Borrowed(l)),
            GroupLambda::Angles { group, rbf } => {
                Ok(std::borrow::Cow::Owned(group.try_lambda(Some(&rbf.features(x)))?))
            }
        }
    }
}

impl ConstraintGroup {
    /// A group of `samples` samples labelled `constraint`, fitted by `method` on `Φ_A` of kind
    /// `phi` with `t` rows and `S` chosen automatically when `dim_auto`: orthonormal rows, no
    /// `Λ̃` or spectrum yet, no RBF or baseline parts. Estimators fill in the rest with struct
    /// update syntax.
    pub fn base(constraint: i64, method: Method, phi: PhiSpec, t: usize, samples: usize, dim_auto: bool) -> Self {
        ConstraintGroup {
            constraint,
            dim: 0,
            lambda: Vec::new(),
            eigenvalues: Vec::new(),
            phi,
            t,
            samples,
            method,
            dim_auto,
            normalisation: Normalisation::Orthonormal,
            dim_spectrum: None,
            estimate: GroupEstimate::Fixed,
            objectives: None,
            selection: None,
            feature_rank: None,
        }
    }

    /// The note a report gives when rows of `Φ_A` were left out of the estimate, or `None`.
    pub fn feature_note(&self) -> Option<String> {
        self.feature_rank.map(|r| {
            format!(
                "group {}: {} of the T = {} rows of Phi_A ({}) are zero or dependent over the group's samples and are \
                 left out: Λ̃ is learnt in their rank-{r} span",
                self.constraint,
                self.t.saturating_sub(r),
                self.t,
                self.phi
            )
        })
    }

    /// The feature map this group evaluates `Φ_A` with (`robot`: the model's, for Jacobians).
    pub fn feature_map<'a>(&'a self, robot: Option<&'a Robot>) -> Result<FeatureMap<'a>> {
        let g = self.constraint;
        let need_robot = || Error::Invalid(format!("group {g}: phi is {} but the model holds no robot", self.phi));
        Ok(match (self.phi, &self.estimate) {
            (PhiSpec::Data, _) => FeatureMap::Data { t: self.t },
            (PhiSpec::Jacobian, _) => FeatureMap::Jacobian(robot.ok_or_else(need_robot)?),
            (PhiSpec::Axes, _) => FeatureMap::Axes(robot.ok_or_else(need_robot)?),
            (PhiSpec::Identity, _) => FeatureMap::Identity,
            (PhiSpec::Rbf(_), GroupEstimate::Rbf { rbf, .. }) => FeatureMap::Rbf(rbf),
            (PhiSpec::Rbf(_), _) => {
                return Err(Error::Invalid(format!("group {g}: phi is rbf but no \"rbf\" centres are given")))
            }
        })
    }

    /// `Λ̃` as an `S×T` matrix (empty rows for state-dependent baseline angles; see
    /// [`ConstraintGroup::lambda_at`]).
    pub fn lambda_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.lambda.len(), self.t, |r, c| self.lambda[r][c])
    }

    /// `Λ̃`, fixed or as a function of the state.
    pub fn lambda_at(&self) -> GroupLambda<'_> {
        match &self.estimate {
            GroupEstimate::Angles { angles, rbf: Some(rbf) } => GroupLambda::Angles { group: angles, rbf },
            _ => GroupLambda::Fixed(self.lambda_matrix()),
        }
    }

    /// `Ñ` for `Φ_A(x)` already evaluated (`T×Q`): `I − (Λ̃Φ_A)⁺(Λ̃Φ_A)` ([`null_space_of`]).
    fn projection_from(lambda: &DMatrix<f64>, phi: &DMatrix<f64>) -> DMatrix<f64> {
        null_space_of(&(lambda * phi))
    }

    fn validate(&self, p: usize, q: usize, robot: Option<&Robot>) -> Result<()> {
        let g = self.constraint;
        let baseline_free = self.method == Method::Baseline && self.dim == 0;
        if (self.dim == 0 && !baseline_free) || self.dim >= self.t {
            return Err(Error::Invalid(format!(
                "group {g}: dim {} must be in 1..{} (T = {})",
                self.dim, self.t, self.t
            )));
        }
        let state_dependent = matches!(self.estimate, GroupEstimate::Angles { rbf: Some(_), .. });
        if let GroupEstimate::Angles { angles: b, rbf } = &self.estimate {
            if b.dim() != self.dim || b.t != self.t {
                return Err(Error::Shape(format!(
                    "group {g}: the baseline angles describe {}×{} but the group is {}×{}",
                    b.dim(),
                    b.t,
                    self.dim,
                    self.t
                )));
            }
            if let Some(r) = rbf {
                if b.features != Some(r.len()) || r.p != p {
                    return Err(Error::Shape(format!(
                        "group {g}: the baseline angles expect {:?} features but angle_rbf has {} on P = {}",
                        b.features,
                        r.len(),
                        r.p
                    )));
                }
            }
        }
        let rows_ok = if state_dependent { self.lambda.is_empty() } else { self.lambda.len() == self.dim };
        if !rows_ok || self.lambda.iter().any(|r| r.len() != self.t) {
            return Err(Error::Shape(format!(
                "group {g}: lambda must be {}×{} (dim × T){}",
                self.dim,
                self.t,
                if state_dependent { ", empty for state-dependent baseline angles" } else { "" }
            )));
        }
        if self.lambda.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("group {g}: lambda holds NaN or infinite values")));
        }
        if !self.lambda.is_empty() {
            // Ñ = I − (ΛΦ_A)⁺ΛΦ_A needs dim independent rows: a zero or dependent row is no constraint.
            // NaN (no SVD: a lambda too large) fails the test below, as a rank deficiency
            let sv = crate::linalg::singular_values(&self.lambda_matrix());
            let (lo, hi) = sv.map_or((f64::NAN, f64::NAN), |sv| (sv.min(), sv.max()));
            if !(hi > 0.0 && lo > 1e-10 * hi) {
                return Err(Error::Invalid(format!(
                    "group {g}: lambda is rank-deficient (singular values from {lo:.3e} to {hi:.3e}): its {} rows must \
                     be independent; relearn the constraint or lower dim",
                    self.dim
                )));
            }
        }
        if let (GroupEstimate::Rbf { .. }, false) = (&self.estimate, matches!(self.phi, PhiSpec::Rbf(_))) {
            return Err(Error::Invalid(format!("group {g}: \"rbf\" centres are given but phi is {}", self.phi)));
        }
        let want_t = match self.phi {
            PhiSpec::Data => self.t,
            PhiSpec::Jacobian | PhiSpec::Axes => {
                let map = self.feature_map(robot)?;
                map.check_dims(p, q).map_err(|e| e.within(format!("group {g}")))?;
                map.rows(q)
            }
            PhiSpec::Identity => q,
            PhiSpec::Rbf(_) => {
                let GroupEstimate::Rbf { rbf: r, .. } = &self.estimate else {
                    return Err(Error::Invalid(format!("group {g}: phi is rbf but no \"rbf\" centres are given")));
                };
                Rbf::new(r.p, r.centres.clone(), r.var).map_err(|e| e.within(format!("group {g}")))?;
                if r.p != p {
                    return Err(Error::Shape(format!(
                        "group {g}: RBF centres have dimension {} but the model's states have P = {p}",
                        r.p
                    )));
                }
                r.len() * q
            }
        };
        if want_t != self.t {
            return Err(Error::Shape(format!(
                "group {g}: phi {} needs T = {want_t} but the group has T = {}",
                self.phi, self.t
            )));
        }
        Ok(())
    }
}

/// `Ñ = I − EᵀE` of a constraint matrix `A = Λ̃Φ_A(x)` (`S×Q`), `E` the orthonormal basis of its
/// rows by `orthonormalise_rows`: the one projection every use of a constraint model computes
/// (fitting scores, `evaluate`, `predict`, `rollout`, bundles, Python), with its one rank rule.
pub fn null_space_of(a: &DMatrix<f64>) -> DMatrix<f64> {
    let q = a.ncols();
    let mut rows: Vec<f64> = (0..a.nrows()).flat_map(|r| (0..q).map(move |c| a[(r, c)])).collect();
    let rank = orthonormalise_rows(&mut rows, q);
    let mut n = DMatrix::identity(q, q);
    for b in rows[..rank * q].chunks_exact(q) {
        for i in 0..q {
            for j in 0..q {
                n[(i, j)] -= b[i] * b[j];
            }
        }
    }
    n
}

/// Turns the `s` rows of `a` (row-major, `s×q`) in place into an orthonormal basis of their span
/// by Gram–Schmidt, each row orthogonalised against the basis so far and a second time where
/// the first pass cancelled much of it (the DGKS criterion: its remainder below `1/√2` of its
/// norm; "twice is enough"); returns the basis size. The rank rule: a row whose remainder falls
/// to [`crate::linalg::PINV_RTOL`] of the largest row's norm or below adds nothing (as the
/// pseudo-inverse's cut-off relative to the largest singular value), so rounding-level rows of
/// `Λ̃Φ_A` (a `Λ̃` row along a zero row of `Φ_A`) never count as constraints.
fn orthonormalise_rows(a: &mut [f64], q: usize) -> usize {
    let norm2 = |w: &[f64]| w.iter().map(|x| x * x).sum::<f64>();
    let s = a.len() / q;
    let largest = a.chunks_exact(q.max(1)).map(norm2).fold(0.0, f64::max);
    let cut = crate::linalg::PINV_RTOL * crate::linalg::PINV_RTOL * largest;
    let mut r = 0;
    for k in 0..s {
        let (done, rest) = a.split_at_mut(k * q);
        let v = &mut rest[..q];
        let first = norm2(v);
        let mut left = first;
        for _ in 0..2 {
            if r == 0 {
                break;
            }
            for b in done[..r * q].chunks_exact(q) {
                let d: f64 = b.iter().zip(v.iter()).map(|(x, y)| x * y).sum();
                v.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
            }
            let before = left;
            left = norm2(v);
            if left > 0.5 * before {
                break;
            }
        }
        // ‖v‖ > 1e-10 max_k ‖a_k‖ (and of its own norm), compared squared
        if left > cut && left > 1e-20 * first && left > 0.0 {
            let inv = 1.0 / left.sqrt();
            v.iter_mut().for_each(|x| *x *= inv);
            if r < k {
                a.copy_within(k * q..(k + 1) * q, r * q);
            }
            r += 1;
        }
    }
    r
}

/// A fitted constraint model: state and action dimensions and one estimate per group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintModel {
    /// Always [`FORMAT`].
    pub format: String,
    /// File layout version, [`VERSION`].
    pub version: u32,
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// The robot (DH table) whose Jacobians the `jacobian` and `axes` groups expect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<Robot>,
    /// The groups, in ascending label order.
    pub groups: Vec<ConstraintGroup>,
    /// What `learn-constraint` found about the data (ranks, how clear `S` was, directions
    /// constrained in every group; `constraint::diagnostics`), when recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diagnostics: Option<super::diagnostics::Diagnostics>,
}

impl ConstraintModel {
    /// A model from fitted groups (checked as a loaded file would be).
    pub fn new(p: usize, q: usize, robot: Option<Robot>, groups: Vec<ConstraintGroup>) -> Result<Self> {
        let m = ConstraintModel { format: FORMAT.into(), version: VERSION, p, q, robot, groups, diagnostics: None };
        m.validate()?;
        Ok(m)
    }

    /// Checks every group's shapes against `P`, `Q` and its `Φ_A`.
    pub fn validate(&self) -> Result<()> {
        if self.format != FORMAT {
            return Err(Error::Invalid(format!(
                "not a constraint model (format is '{}', expected '{FORMAT}')",
                self.format
            )));
        }
        if self.version != VERSION {
            return Err(Error::Invalid(format!(
                "constraint model version {} is not supported (expected {VERSION})",
                self.version
            )));
        }
        if self.p == 0 || self.q == 0 {
            return Err(Error::Shape("a constraint model needs positive P and Q".into()));
        }
        let mut seen = std::collections::BTreeSet::new();
        for g in &self.groups {
            if !seen.insert(g.constraint) {
                return Err(Error::Invalid(format!("group {} appears twice in the model", g.constraint)));
            }
            g.validate(self.p, self.q, self.robot.as_ref())?;
        }
        Ok(())
    }

    /// The group with label `constraint`.
    pub fn group(&self, constraint: i64) -> Result<&ConstraintGroup> {
        self.groups.iter().find(|g| g.constraint == constraint).ok_or_else(|| {
            let have: Vec<String> = self.groups.iter().map(|g| g.constraint.to_string()).collect();
            Error::Invalid(format!(
                "the constraint model has no group {constraint} (it has {})",
                if have.is_empty() { "none".to_string() } else { have.join(", ") }
            ))
        })
    }

    /// The model file's JSON text (checked first).
    pub fn to_json(&self) -> Result<String> {
        self.validate()?;
        serde_json::to_string_pretty(self).map_err(|e| Error::Invalid(format!("the constraint model: {e}")))
    }

    /// Parses and checks a model file's JSON text; `source` names it in errors.
    pub fn from_json(text: &str, source: &str) -> Result<ConstraintModel> {
        let m: ConstraintModel = serde_json::from_str(text).map_err(|e| Error::parse(source, Some(e.line()), e))?;
        m.validate().map_err(|e| Error::parse(source, None, e))?;
        Ok(m)
    }

    /// Writes the model as JSON, atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::data::atomic::write_string_atomic(path, &(self.to_json()? + "\n"))
    }

    /// Reads and checks a model written by [`ConstraintModel::save`].
    pub fn load(path: &Path) -> Result<ConstraintModel> {
        let text = crate::data::read_text(path, "a JSON constraint model")?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// `Ñ(x)` (`Q×Q`) for one state `x` (length `P`) of group `group`; `phi_a` is required (`T×Q`)
    /// when the group's `phi` is `data`.
    pub fn projection(&self, group: i64, x: &[f64], phi_a: Option<&DMatrix<f64>>) -> Result<DMatrix<f64>> {
        let g = self.group(group)?;
        if x.len() != self.p {
            return Err(Error::Shape(format!(
                "group {group}: state has {} entries but the model expects P = {}",
                x.len(),
                self.p
            )));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("group {group}: state entry {i} is {}", x[i])));
        }
        let phi = g
            .feature_map(self.robot.as_ref())?
            .matrix(x, self.q, phi_a)
            .map_err(|e| e.within(format!("group {group}")))?;
        Ok(ConstraintGroup::projection_from(&*g.lambda_at().at(x)?, &phi))
    }

    /// `Ñ_n v_n` for every sample of `data` and each of the `N×Q` row-major arrays in `vectors`
    /// (e.g. `U` and `Pi`), without forming `Ñ_n`: `Ñv = v − Σ_k (b_kᵀv) b_k` with `b_k` an
    /// orthonormal basis of the rows of `Λ̃Φ_A(x_n)`. The same projection as
    /// [`ConstraintModel::projections`] (to rounding) at a fraction of the cost, for metrics on
    /// large data.
    pub fn project(&self, data: &Dataset, vectors: &[&[f64]]) -> Result<Vec<Vec<f64>>> {
        let q = self.q;
        for v in vectors {
            if v.len() != data.len() * q {
                return Err(Error::Shape(format!(
                    "{} values to project but the data have {} samples of Q = {q}",
                    v.len(),
                    data.len()
                )));
            }
        }
        let lambdas = self.resolve(data)?;
        // Row-major Λ̃ of fixed-Λ groups with Φ_A from the data: A = Λ̃Φ_A is then formed in
        // place from the file's matrix, with no per-sample allocation.
        let direct: std::collections::BTreeMap<i64, (usize, usize, Vec<f64>)> = lambdas
            .iter()
            .filter_map(|(label, (map, lambda))| match (map, lambda) {
                (FeatureMap::Data { t }, GroupLambda::Fixed(l)) => Some((
                    *label,
                    (l.nrows(), *t, (0..l.nrows()).flat_map(|r| (0..*t).map(move |c| l[(r, c)])).collect()),
                )),
                _ => None,
            })
            .collect();
        let k = vectors.len();
        let width = k * q;
        const CHUNK: usize = 512;
        let mut buf = vec![0.0; data.len() * width];
        buf.par_chunks_mut(CHUNK * width.max(1)).enumerate().try_for_each(|(c, chunk)| -> Result<()> {
            let mut a: Vec<f64> = Vec::new();
            for (j, slot) in chunk.chunks_mut(width.max(1)).enumerate() {
                let i = c * CHUNK + j;
                let label = data.labels.constraint[i];
                a.clear();
                match (direct.get(&label), &data.phi_a) {
                    (Some((srows, t, l)), Some((_, v))) => {
                        let phi = &v[i * t * q..(i + 1) * t * q];
                        a.resize(srows * q, 0.0);
                        for (r, arow) in a.chunks_exact_mut(q).enumerate() {
                            for (kk, &lv) in l[r * t..(r + 1) * t].iter().enumerate() {
                                if lv != 0.0 {
                                    arow.iter_mut().zip(&phi[kk * q..(kk + 1) * q]).for_each(|(x, y)| *x += lv * y);
                                }
                            }
                        }
                    }
                    _ => {
                        let (map, lambda) = &lambdas[&label];
                        let given = map.given(data, i);
                        let m = map.constraint_matrix(&*lambda.at(data.x(i))?, data.x(i), q, given)?;
                        for r in 0..m.nrows() {
                            a.extend((0..q).map(|col| m[(r, col)]));
                        }
                    }
                }
                let rank = orthonormalise_rows(&mut a, q);
                for (kk, v) in vectors.iter().enumerate() {
                    let w = &mut slot[kk * q..(kk + 1) * q];
                    w.copy_from_slice(&v[i * q..(i + 1) * q]);
                    for b in a[..rank * q].chunks_exact(q) {
                        let d: f64 = b.iter().zip(w.iter()).map(|(x, y)| x * y).sum();
                        w.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
                    }
                }
            }
            Ok(())
        })?;
        Ok((0..k)
            .map(|kk| buf.chunks_exact(width).flat_map(|s| s[kk * q..(kk + 1) * q].iter().copied()).collect())
            .collect())
    }

    /// The feature map and `Λ̃` of every group `data` uses; an unknown group or missing `Phi_A`
    /// is an error before any work is done.
    fn resolve(&self, data: &Dataset) -> Result<std::collections::BTreeMap<i64, (FeatureMap<'_>, GroupLambda<'_>)>> {
        // Shapes only: non-finite values give non-finite projections, not a failure.
        let n = data.len();
        if data.p == 0 || data.x.len() != n * data.p || data.u.len() != n * data.q || data.labels.constraint.len() != n
        {
            return Err(Error::Shape(format!(
                "the data's X, U and constraint labels do not describe the same {n} samples"
            )));
        }
        if let Some((t, v)) = &data.phi_a {
            if v.len() != n * t * data.q {
                return Err(Error::Shape(format!("Phi_A holds {} values, not {n} samples of {t}×{}", v.len(), data.q)));
            }
        }
        if data.p != self.p || data.q != self.q {
            return Err(Error::Shape(format!(
                "the data have P = {}, Q = {} but the constraint model was fitted on P = {}, Q = {}",
                data.p, data.q, self.p, self.q
            )));
        }
        let mut lambdas = std::collections::BTreeMap::new();
        for (label, _) in data.groups() {
            let g = self.group(label)?;
            if g.phi == PhiSpec::Data && data.phi_rows() != Some(g.t) {
                return Err(Error::Shape(format!(
                    "group {label} expects Phi_A with {} rows per sample but the data hold {}",
                    g.t,
                    data.phi_rows().map_or("none".to_string(), |t| t.to_string())
                )));
            }
            lambdas.insert(label, (g.feature_map(self.robot.as_ref())?, g.lambda_at()));
        }
        Ok(lambdas)
    }

    /// NPOE, and NPPE where the data hold `Pi` and `N` (thesis eqs. 3.24, 3.25), of this model on
    /// `data`, through [`ConstraintModel::project`] (no `Q×Q` matrix per sample; the same values to
    /// rounding as `metrics::projection::projection_errors` on [`ConstraintModel::projections`]).
    pub fn errors(&self, data: &Dataset) -> Result<ProjectionErrors> {
        let with_truth = projection::check_truth(data)?;
        let mut vectors: Vec<&[f64]> = vec![&data.u];
        if let (true, Some(pi)) = (with_truth, &data.pi) {
            vectors.push(pi);
        }
        let projected = self.project(data, &vectors)?;
        projection::projected_errors(data, &projected[0], projected.get(1).map(Vec::as_slice))
    }

    /// `Ñ_n` for every sample of `data`, each by its `constraint` label (thesis eq. 3.11's `Ñ_n`).
    pub fn projections(&self, data: &Dataset) -> Result<Vec<DMatrix<f64>>> {
        let lambdas = self.resolve(data)?;
        (0..data.len())
            .into_par_iter()
            .map(|i| {
                let (map, lambda) = &lambdas[&data.labels.constraint[i]];
                let given = if matches!(map, FeatureMap::Data { .. }) { data.phi_a(i) } else { None };
                let phi = map.matrix(data.x(i), self.q, given.as_ref())?;
                Ok(ConstraintGroup::projection_from(&*lambda.at(data.x(i))?, &phi))
            })
            .collect()
    }
}
