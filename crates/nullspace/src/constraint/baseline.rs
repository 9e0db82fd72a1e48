//! The literature's constraint estimator (docs/methods.md §3.2): hyperspherical angles fitted by Levenberg–Marquardt.
//!
//! This is the method of the thesis' §2.3 (Howard et al., Lin et al.), kept to be compared against
//! the exact closed form on accuracy and time. Each constraint row `a_k` is a unit vector written
//! in hyperspherical angles (thesis §2.3.2), so the residual cannot be made small by shrinking the
//! row: the optimiser cannot collapse onto `a = 0`. Rows are found one after another, each in an
//! orthonormal basis of the complement of the rows before (so the rows are orthonormal by
//! construction), by minimising `Σ_n r_n²`, `r_n = a_k(x_n)ᵀ v_n` with `v_n = Φ_A(x_n) u_n`
//! (the projection objective (2.24)/(2.27) written as residuals), with Levenberg–Marquardt.
//!
//! * **Constant angles** (state independent, `A(x) = Λ Φ_A(x)`, thesis eq. (2.25)–(2.27)):
//!   row `k` has `T − k` angles (1-based `k`).
//! * **State-dependent angles** (thesis eq. (2.28)): `θ_k(x) = W_k φ(x)` with `φ` given
//!   (normalised RBF features, [`crate::cluster::Rbf`]), `W_k ∈ R^{(T−k)×M}`. The basis of the
//!   complement is carried along per sample: the rotation that turns `e_1` onto `a_k(x)` also maps
//!   the remaining axes onto a smooth orthonormal basis of its complement
//!   ([`hyperspherical::rotate_basis`]).
//!
//! **Random restarts** (to be fair to a method with local minima): every row is fitted from
//! [`BaselineOptions::restarts`] starting points, each drawn from its own stream
//! `rng::stream(seed, [row, restart])` as a direction uniform on the sphere, and the lowest
//! objective wins (ties: the lowest restart index; restarts run in parallel with identical
//! results). For state-dependent angles restart 0 starts from the best constant-angle fit of the
//! row (`W = θ cᵀ` with `φ(x)ᵀ c ≈ 1`, i.e. the constant model), the others from random constant
//! angles.
//!
//! **Dimension** (when [`BaselineOptions::dim`] is `None`): row `k` has the normalised residual
//! `e_k = Σ_n r_n² / Σ_n ‖v_n‖²` and the relative residual `ρ_k = d Σ_n r_n² / Σ_n ‖w_n‖²`, its
//! residual against that of an average direction of the `d`-dimensional space it was sought in
//! (`w_n` the samples' coordinates there; `0 ≤ ρ_k ≤ 1`). Row `k` is kept while
//! `ρ_k < max_relative_residual` and, from the second row on,
//! `e_k ≤ max_jump · max(e_{k−1}, residual_floor)`: true constraint rows all sit at the noise
//! level, well below the motion the data show, and the first spurious row jumps above it. The
//! first rejected row is not part of the model; its residuals are reported. At most `T − 1` rows
//! (or `max_rows`); if the first row is rejected the model has `S = 0` (no constraint found).

pub mod hyperspherical;

use crate::error::{Error, Result};
use hyperspherical::{rotate_basis, rotate_into_complement};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hyper-parameters of the baseline estimator.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default)]
pub struct BaselineOptions {
    /// Constraint dimension `S`; `None` chooses it by the residual criterion (module docs).
    pub dim: Option<usize>,
    /// Cap on the rows tried when `dim` is `None` (default and upper bound `T − 1`).
    pub max_rows: Option<usize>,
    /// Random starting points per row (at least 1).
    pub restarts: usize,
    /// Master seed of the restarts' random streams.
    pub seed: u64,
    /// A row is kept only if its relative residual `ρ_k` is below this.
    pub max_relative_residual: f64,
    /// A row is kept only if `e_k ≤ max_jump · max(e_{k−1}, residual_floor)` (from row 2 on).
    pub max_jump: f64,
    /// Normalised residual regarded as exact (rounding level) in the jump test.
    pub residual_floor: f64,
    /// Levenberg–Marquardt: relative reduction of the objective at which it stops.
    pub ftol: f64,
    /// Levenberg–Marquardt: relative change of the parameters at which it stops.
    pub xtol: f64,
    /// Levenberg–Marquardt: cosine between residual and Jacobian columns at which it stops.
    pub gtol: f64,
    /// Levenberg–Marquardt: at most `patience · (parameters + 1)` residual evaluations per start.
    pub patience: usize,
    /// Constant-angle fits (also the warm start of state-dependent rows): run LM on the `d` rows
    /// of the QR factor `R` of the `N×d` sample matrix instead of the `N` per-sample residuals.
    /// Same objective, `JᵀJ` and `Jᵀr`, hence the same LM steps (up to rounding), at a cost
    /// independent of `N`. Off by default so that the baseline is timed as the literature runs it.
    pub compress: bool,
}

impl Default for BaselineOptions {
    fn default() -> Self {
        BaselineOptions {
            dim: None,
            max_rows: None,
            restarts: 3,
            seed: 0,
            max_relative_residual: 0.1,
            max_jump: 100.0,
            residual_floor: 1e-10,
            ftol: 1e-8,
            xtol: 1e-8,
            gtol: 1e-8,
            patience: 100,
            compress: false,
        }
    }
}

impl BaselineOptions {
    fn validate(&self) -> Result<()> {
        if self.restarts == 0 {
            return Err(Error::Invalid("baseline restarts must be at least 1".into()));
        }
        if self.patience == 0 {
            return Err(Error::Invalid("baseline patience must be at least 1".into()));
        }
        for (name, v) in [("ftol", self.ftol), ("xtol", self.xtol), ("gtol", self.gtol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Invalid(format!("baseline {name} must be finite and ≥ 0, got {v}")));
            }
        }
        for (name, v) in [
            ("max_relative_residual", self.max_relative_residual),
            ("max_jump", self.max_jump),
            ("residual_floor", self.residual_floor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Invalid(format!("baseline {name} must be finite and > 0, got {v}")));
            }
        }
        if self.max_rows == Some(0) {
            return Err(Error::Invalid("baseline max_rows must be at least 1".into()));
        }
        Ok(())
    }

    fn lm(&self) -> LevenbergMarquardt<f64> {
        LevenbergMarquardt::new()
            .with_ftol(self.ftol)
            .with_xtol(self.xtol)
            .with_gtol(self.gtol)
            .with_patience(self.patience)
    }
}

/// How well one constraint row fits its training data (module docs).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RowResidual {
    /// Normalised residual `e_k = Σ r_n² / Σ ‖v_n‖²`.
    pub residual: f64,
    /// Relative residual `ρ_k = d Σ r_n² / Σ ‖w_n‖²` against an average direction of the space searched.
    pub relative: f64,
}

/// A fitted baseline constraint: the angle parameters of each row, in the order found.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BaselineGroup {
    /// Task dimension `T` (columns of `Λ`).
    pub t: usize,
    /// Number `M` of state features the angles depend on; `None` for constant angles.
    pub features: Option<usize>,
    /// Row `k` (0-based): its `T − k − 1` angles, or for state-dependent angles the weights
    /// `W_k` (`(T − k − 1) × M`, row-major: angle by angle).
    pub rows: Vec<Vec<f64>>,
    /// Residuals of each row on the training data.
    pub residuals: Vec<RowResidual>,
    /// Residuals of the first row tried and rejected by the dimension criterion.
    pub rejected: Option<RowResidual>,
    /// Residual evaluations of Levenberg–Marquardt over all rows and restarts.
    pub evaluations: usize,
}

impl BaselineGroup {
    /// Constraint dimension `S` (number of rows).
    pub fn dim(&self) -> usize {
        self.rows.len()
    }

    /// Λ at a state: S×T with orthonormal rows (features = φ(x) for the state-dependent variant,
    /// None for constant). Features missing or of the wrong length for a state-dependent model
    /// give a matrix of NaN (use [`BaselineGroup::try_lambda`] for the error).
    pub fn lambda(&self, features: Option<&DVector<f64>>) -> DMatrix<f64> {
        self.try_lambda(features).unwrap_or_else(|_| DMatrix::from_element(self.dim(), self.t, f64::NAN))
    }

    /// Λ at a state, or an error if the features do not fit the model.
    pub fn try_lambda(&self, features: Option<&DVector<f64>>) -> Result<DMatrix<f64>> {
        let phi: Option<&[f64]> = match (self.features, features) {
            (None, _) => None,
            (Some(m), Some(f)) if f.len() == m => Some(f.as_slice()),
            (Some(m), Some(f)) => {
                return Err(Error::Shape(format!("the baseline model expects {m} state features, got {}", f.len())))
            }
            (Some(m), None) => {
                return Err(Error::Invalid(format!(
                    "the baseline model has state-dependent angles: give its {m} state features"
                )))
            }
        };
        let m = self.features.unwrap_or(1);
        // a model read from a file may be malformed: check before indexing
        if self.dim() >= self.t.max(1) || m == 0 {
            return Err(Error::Invalid(format!(
                "baseline model with {} rows, T = {} and {m} features is malformed",
                self.dim(),
                self.t
            )));
        }
        if let Some((k, w)) = self.rows.iter().enumerate().find(|(k, w)| w.len() != (self.t - k - 1) * m) {
            return Err(Error::Invalid(format!(
                "baseline model row {} has {} parameters, expected {}",
                k + 1,
                w.len(),
                (self.t - k - 1) * m
            )));
        }
        let mut lambda = DMatrix::zeros(self.dim(), self.t);
        let mut basis = DMatrix::identity(self.t, self.t);
        let mut th = Vec::with_capacity(self.t);
        for (k, w) in self.rows.iter().enumerate() {
            let d = self.t - k;
            row_angles(w, phi, m, d - 1, &mut th);
            rotate_basis(&mut basis, &th);
            lambda.row_mut(k).copy_from(&basis.column(0).transpose());
            basis = basis.columns(1, d - 1).into_owned();
        }
        Ok(lambda)
    }
}

/// Angles `θ = W φ` of one row at one state (`phi = None`: the constant angles `w`).
fn row_angles(w: &[f64], phi: Option<&[f64]>, m: usize, n_angles: usize, out: &mut Vec<f64>) {
    out.clear();
    match phi {
        None => out.extend_from_slice(&w[..n_angles]),
        Some(f) => {
            out.extend((0..n_angles).map(|j| w[j * m..(j + 1) * m].iter().zip(f).map(|(a, b)| a * b).sum::<f64>()))
        }
    }
}

/// Fits the baseline constraint of one group (docs/methods.md §3.2): `v_n = Φ_A(x_n) u_n` (length `T`) and,
/// for state-dependent angles, the features `φ(x_n)` of each sample.
pub fn fit_group(
    v: &[DVector<f64>],
    features: Option<&[DVector<f64>]>,
    opts: &BaselineOptions,
) -> Result<BaselineGroup> {
    opts.validate()?;
    let (n, t) = check_samples(v)?;
    let phi = match features {
        Some(f) => Some(check_features(f, n)?),
        None => None,
    };
    let max_rows = match opts.dim {
        Some(0) => return Err(Error::Invalid("constraint dimension S must be at least 1".into())),
        Some(s) if s >= t => return Err(Error::Invalid(format!("constraint dimension S = {s} must be below T = {t}"))),
        Some(s) => s,
        None => opts.max_rows.unwrap_or(t - 1).min(t - 1),
    };
    let m = phi.as_ref().map_or(1, |(_, m)| *m);
    let total: f64 = v.iter().map(|x| x.norm_squared()).sum();

    // w: the samples' coordinates in the basis of the complement of the rows found so far
    let mut w: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    let mut group = BaselineGroup {
        t,
        features: phi.as_ref().map(|(_, m)| *m),
        rows: Vec::new(),
        residuals: Vec::new(),
        rejected: None,
        evaluations: 0,
    };
    for k in 0..max_rows {
        let d = t - k;
        let data = RowData { w: &w, phi: phi.as_ref().map(|(p, _)| p.as_slice()), n, d, m };
        let (params, evaluations) = fit_row(&data, k, opts)?;
        group.evaluations += evaluations;
        let (next, sq) = data.deflate(&params);
        let here: f64 = w.iter().map(|x| x * x).sum();
        let fit = RowResidual { residual: sq / total, relative: if here > 0.0 { d as f64 * sq / here } else { 0.0 } };
        if opts.dim.is_none() {
            let jump_ok = match group.residuals.last() {
                Some(prev) => fit.residual <= opts.max_jump * prev.residual.max(opts.residual_floor),
                None => true,
            };
            if !(fit.relative < opts.max_relative_residual && jump_ok) {
                group.rejected = Some(fit);
                break;
            }
        }
        group.rows.push(params.as_slice().to_vec());
        group.residuals.push(fit);
        w = next;
    }
    Ok(group)
}

/// Checks the samples and returns `(N, T)`.
fn check_samples(v: &[DVector<f64>]) -> Result<(usize, usize)> {
    let first = v.first().ok_or_else(|| Error::InsufficientData("no samples to learn the constraint from".into()))?;
    let t = first.len();
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| x.len() != t) {
        return Err(Error::Shape(format!("sample {i} has {} task components but sample 0 has {t}", x.len())));
    }
    if t < 2 {
        return Err(Error::Invalid(format!("a constraint needs a task space of at least 2 dimensions, got T = {t}")));
    }
    if let Some(i) = v.iter().position(|x| x.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinite(format!("sample {i} of Φ_A u has a NaN or infinite component")));
    }
    if v.len() < t {
        return Err(Error::InsufficientData(format!("{} samples are fewer than the task dimension T = {t}", v.len())));
    }
    if v.iter().all(|x| x.iter().all(|&c| c == 0.0)) {
        return Err(Error::InsufficientData("every sample of Φ_A u is zero: nothing constrains the estimate".into()));
    }
    Ok((v.len(), t))
}

/// Checks the features and returns them row-major (`N × M`) with `M`.
fn check_features(f: &[DVector<f64>], n: usize) -> Result<(Vec<f64>, usize)> {
    if f.len() != n {
        return Err(Error::Shape(format!("{} feature vectors for {n} samples", f.len())));
    }
    let m = f[0].len();
    if m == 0 {
        return Err(Error::Shape("feature vectors are empty".into()));
    }
    if let Some((i, x)) = f.iter().enumerate().find(|(_, x)| x.len() != m) {
        return Err(Error::Shape(format!("feature vector {i} has {} entries but feature vector 0 has {m}", x.len())));
    }
    if let Some(i) = f.iter().position(|x| x.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinite(format!("feature vector {i} has a NaN or infinite entry")));
    }
    Ok((f.iter().flat_map(|x| x.iter().copied()).collect(), m))
}

/// The data of one row's fit: sample coordinates in the current complement basis.
struct RowData<'a> {
    /// `N × d`, row-major.
    w: &'a [f64],
    /// `N × M` features, row-major; `None` for constant angles.
    phi: Option<&'a [f64]>,
    n: usize,
    d: usize,
    m: usize,
}

impl RowData<'_> {
    fn phi_row(&self, i: usize) -> Option<&[f64]> {
        self.phi.map(|p| &p[i * self.m..(i + 1) * self.m])
    }

    /// The samples' coordinates in the complement of the fitted row (`N × (d−1)`), and `Σ r_n²`.
    fn deflate(&self, params: &DVector<f64>) -> (Vec<f64>, f64) {
        let (d, m) = (self.d, self.m);
        let mut next = vec![0.0; self.n * (d - 1)];
        let (mut th, mut grad) = (Vec::with_capacity(d), vec![0.0; d - 1]);
        let mut sq = 0.0;
        for i in 0..self.n {
            row_angles(params.as_slice(), self.phi_row(i), m, d - 1, &mut th);
            let r = rotate_into_complement(
                &th,
                &self.w[i * d..(i + 1) * d],
                &mut grad,
                &mut next[i * (d - 1)..(i + 1) * (d - 1)],
            );
            sq += r * r;
        }
        (next, sq)
    }
}

/// Where the residuals of one row's Levenberg–Marquardt problem come from.
#[derive(Clone, Copy)]
enum Residuals<'a> {
    /// Constant angles: `r = W α(θ)`, `J = W ∂α/∂θ` for the `N×d` (or compressed `d×d`) matrix
    /// `W` of sample coordinates: two matrix products per evaluation.
    Constant(&'a DMatrix<f64>),
    /// State-dependent angles `θ(x_n) = W φ(x_n)`: one pass of plane rotations per sample.
    StateDependent(&'a RowData<'a>),
}

/// Levenberg–Marquardt problem of one row: residuals `r_n = α(θ(x_n))ᵀ w_n`.
struct RowProblem<'a> {
    residuals: Residuals<'a>,
    params: DVector<f64>,
}

impl RowProblem<'_> {
    /// Residuals and, if asked, the analytic Jacobian (`∂r_n/∂W_{jm} = ∂r_n/∂θ_j · φ_m(x_n)`).
    fn evaluate(&self, jacobian: Option<&mut DMatrix<f64>>) -> DVector<f64> {
        match self.residuals {
            Residuals::Constant(w) => {
                let th = self.params.as_slice();
                let alpha = DVector::from_vec(hyperspherical::unit_vector(th));
                if let Some(j) = jacobian {
                    *j = w * unit_vector_jacobian(th);
                }
                w * alpha
            }
            Residuals::StateDependent(data) => {
                let RowData { n, d, m, .. } = *data;
                let mut r = DVector::zeros(n);
                let (mut th, mut grad, mut rest) = (Vec::with_capacity(d), vec![0.0; d - 1], vec![0.0; d - 1]);
                let mut jac = jacobian;
                for i in 0..n {
                    let phi = data.phi_row(i);
                    row_angles(self.params.as_slice(), phi, m, d - 1, &mut th);
                    r[i] = rotate_into_complement(&th, &data.w[i * d..(i + 1) * d], &mut grad, &mut rest);
                    if let (Some(j), Some(f)) = (jac.as_deref_mut(), phi) {
                        for a in 0..d - 1 {
                            for (b, &fb) in f.iter().enumerate() {
                                j[(i, a * m + b)] = grad[a] * fb;
                            }
                        }
                    }
                }
                r
            }
        }
    }

    fn rows(&self) -> usize {
        match self.residuals {
            Residuals::Constant(w) => w.nrows(),
            Residuals::StateDependent(data) => data.n,
        }
    }
}

/// `∂α/∂θ` (`d × (d−1)`): row `i` is the gradient of `α(θ)ᵀ e_i`.
fn unit_vector_jacobian(th: &[f64]) -> DMatrix<f64> {
    let d = th.len() + 1;
    let mut jac = DMatrix::zeros(d, d - 1);
    let (mut e, mut grad, mut rest) = (vec![0.0; d], vec![0.0; d - 1], vec![0.0; d - 1]);
    for i in 0..d {
        e.fill(0.0);
        e[i] = 1.0;
        rotate_into_complement(th, &e, &mut grad, &mut rest);
        for (j, &g) in grad.iter().enumerate() {
            jac[(i, j)] = g;
        }
    }
    jac
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for RowProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.params.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.evaluate(None))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let mut j = DMatrix::zeros(self.rows(), self.params.len());
        self.evaluate(Some(&mut j));
        Some(j)
    }
}

/// One Levenberg–Marquardt run from `start`: the parameters, `Σ r²` (∞ if it failed) and the evaluations.
fn minimise(residuals: Residuals<'_>, start: DVector<f64>, opts: &BaselineOptions) -> (DVector<f64>, f64, usize) {
    use levenberg_marquardt::TerminationReason::{Numerical, User};
    let (problem, report) = opts.lm().minimize(RowProblem { residuals, params: start });
    let failed = report.termination.was_usage_issue() || matches!(report.termination, Numerical(_) | User(_));
    let f = 2.0 * report.objective_function;
    let f = if !failed && f.is_finite() && problem.params.iter().all(|p| p.is_finite()) { f } else { f64::INFINITY };
    (problem.params, f, report.number_of_evaluations)
}

/// Fits row `k` (0-based) over all restarts; returns the best parameters and the evaluations used.
fn fit_row(data: &RowData<'_>, k: usize, opts: &BaselineOptions) -> Result<(DVector<f64>, usize)> {
    let d = data.d;
    let full = DMatrix::from_row_slice(data.n, d, data.w);
    // constant angles: optionally compress the N residuals to the d rows of R (W = QR)
    let wm = if opts.compress && data.n > d { full.qr().r() } else { full };
    let ones = data.phi.map(|p| constant_coefficients(p, data.n, data.m));

    let runs: Vec<(DVector<f64>, f64, usize)> = (0..opts.restarts)
        .into_par_iter()
        .map(|restart| {
            let mut rng = crate::rng::stream(opts.seed, &[k as u64, restart as u64]);
            let dir: Vec<f64> = (0..d).map(|_| rng.sample::<f64, _>(StandardNormal)).collect();
            let start = DVector::from_vec(hyperspherical::angles(&dir));
            let Some(c) = &ones else {
                return minimise(Residuals::Constant(&wm), start, opts);
            };
            // state-dependent: restart 0 from the best constant fit, the others from random constant angles
            let (theta, evals0) = if restart == 0 {
                let (p, _, e) = minimise(Residuals::Constant(&wm), start, opts);
                (p, e)
            } else {
                (start, 0)
            };
            let m = data.m;
            let w0 = DVector::from_iterator(
                (d - 1) * m,
                (0..d - 1).flat_map(|a| (0..m).map(move |b| (a, b))).map(|(a, b)| theta[a] * c[b]),
            );
            let (p, f, e) = minimise(Residuals::StateDependent(data), w0, opts);
            (p, f, e + evals0)
        })
        .collect();
    let evaluations = runs.iter().map(|r| r.2).sum();
    let best = runs.into_iter().enumerate().fold(None::<(usize, DVector<f64>, f64)>, |acc, (i, (p, f, _))| match acc {
        Some(b) if b.2 <= f => Some(b),
        _ if f.is_finite() => Some((i, p, f)),
        other => other,
    });
    match best {
        Some((_, p, _)) => Ok((p, evaluations)),
        None => Err(Error::Invalid(format!("Levenberg–Marquardt failed from every start on constraint row {}", k + 1))),
    }
}

/// `c` with `φ(x_n)ᵀ c ≈ 1` over the data (least squares, slightly ridged), so that `W = θ cᵀ`
/// is the constant-angle model; `c = 1` exactly for normalised features.
fn constant_coefficients(phi: &[f64], n: usize, m: usize) -> DVector<f64> {
    let p = DMatrix::from_row_slice(n, m, phi);
    let mut g = p.transpose() * &p;
    let ridge = 1e-10 * g.trace().max(f64::MIN_POSITIVE) / m as f64;
    for i in 0..m {
        g[(i, i)] += ridge;
    }
    let rhs = p.transpose() * DVector::from_element(n, 1.0);
    match g.cholesky() {
        Some(ch) => ch.solve(&rhs),
        None => DVector::from_element(m, 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use levenberg_marquardt::differentiate_numerically;
    use rand::Rng;

    #[test]
    fn analytic_jacobian_matches_finite_differences_for_state_dependent_angles() {
        let mut rng = crate::rng::stream(3, &[]);
        let (n, d, m) = (7, 4, 3);
        let w: Vec<f64> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
        let phi: Vec<f64> = (0..n * m).map(|_| rng.random_range(0.0..1.0)).collect();
        let params = DVector::from_iterator((d - 1) * m, (0..(d - 1) * m).map(|_| rng.random_range(-2.0..2.0)));
        let data = RowData { w: &w, phi: Some(&phi), n, d, m };
        let wm = DMatrix::from_row_slice(n, d, &w);
        for residuals in [Residuals::StateDependent(&data), Residuals::Constant(&wm)] {
            let np = if matches!(residuals, Residuals::Constant(_)) { d - 1 } else { (d - 1) * m };
            let mut problem = RowProblem { residuals, params: params.rows(0, np).into_owned() };
            let analytic = problem.jacobian().unwrap();
            let numeric = differentiate_numerically(&mut problem).unwrap();
            let err = (&analytic - &numeric).abs().max();
            assert!(err < 1e-6, "Jacobian mismatch {err}");
        }
    }

    #[test]
    fn compressed_residuals_give_the_same_row() {
        let mut rng = crate::rng::stream(4, &[]);
        let v: Vec<DVector<f64>> =
            (0..50).map(|_| DVector::from_fn(5, |i, _| rng.random_range(-1.0..1.0) * (i as f64 + 0.1))).collect();
        let opts = BaselineOptions { dim: Some(2), ..Default::default() };
        let a = fit_group(&v, None, &opts).unwrap().lambda(None);
        let b = fit_group(&v, None, &BaselineOptions { compress: true, ..opts }).unwrap().lambda(None);
        let pa = a.transpose() * &a;
        let pb = b.transpose() * &b;
        assert!((pa - pb).abs().max() < 1e-8);
    }
}
