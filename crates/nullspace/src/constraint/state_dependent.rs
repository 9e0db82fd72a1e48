//! A state-dependent constraint with no known Jacobian (docs/methods.md §3.1): `Φ_A(x) = φ(x) ⊗ I_Q`, with
//! `φ` normalised Gaussian RBFs on k-means centres, so that `A(x) = Σ_k φ_k(x) Λ_k` blends one
//! `S×Q` constraint per centre.
//!
//! With many features the plain normalisation `ΛΛᵀ = I` admits near-null solutions
//! `a(x) = n(x) f(x)` whose scale `f` vanishes on part of the data, so that `a(x)ᵀu ≈ 0` there for
//! the wrong reason. Normalising over the data instead — every row has `mean_n ‖a_k(x_n)‖² = 1`,
//! i.e. `Λ M Λᵀ = I` with `M = mean_n Φ_A(x_n) Φ_A(x_n)ᵀ = G ⊗ I_Q`, `G = mean_n φ(x_n)φ(x_n)ᵀ` —
//! turns the problem into the generalised symmetric eigenproblem `D̄ λ = μ M λ`, solved exactly by
//! a Cholesky factor of `M`. A ridge on `D̄` (relative to its mean eigenvalue) penalises large,
//! oscillating coefficients. `rbf:auto` chooses among the constant model and RBF models of several
//! sizes and ridges by cross-validated NPOE on contiguous blocks (`selection`).
//!
//! `S` is read from the mean normalised *local* action spectrum (the action scatter of small
//! clusters of states): inside one cluster the constraint is nearly constant, so the local
//! actions span `Q − S` directions. The global spectrum of `D` cannot be used here because the
//! near-null family above gives it about `K·S` small eigenvalues.

use super::features::{FeatureMap, PhiSpec, RbfFeatures};
use super::model::{ConstraintGroup, GroupEstimate, Method, Normalisation};
use super::scatter::group_scatter;
use super::scatter::{ascending_eigen, scatter};
use super::{check_group, ConstraintEstimator, ConstraintOptions};
use crate::cluster::Rbf;
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Hyper-parameters of the RBF variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbfOptions {
    /// Numbers of features tried by `rbf:auto`.
    pub k_grid: Vec<usize>,
    /// Ridges tried by `rbf:auto` (relative to the mean eigenvalue of `D̄`); extended by factors
    /// of 100 while the best is at an edge (see `selection`).
    pub ridge_grid: Vec<f64>,
    /// Ridge used with `rbf:K`.
    pub ridge: f64,
    /// Contiguous blocks of each group (in sample order: recordings are time series) that
    /// `rbf:auto` cross-validates its candidates on.
    #[serde(default = "default_folds")]
    pub folds: usize,
    /// k-means restarts per RBF candidate; the centres with the smallest within-cluster sum of
    /// squares are kept.
    #[serde(default = "default_restarts")]
    pub restarts: usize,
    /// Candidates whose held-out NPOE is within this fraction of the best count as tied; the
    /// simplest of them (constant, then fewer features) is chosen.
    #[serde(default = "default_tie")]
    pub tie_tolerance: f64,
    /// Each centre must keep at least this many samples per action dimension on average
    /// (larger `K` are skipped).
    pub min_samples_per_feature: usize,
    /// Samples per action dimension in each cluster of the local spectrum that chooses `S`.
    pub samples_per_cluster: usize,
    /// Seed of k-means and of the held-out split.
    pub seed: u64,
}

impl Default for RbfOptions {
    fn default() -> Self {
        RbfOptions {
            k_grid: vec![5, 10, 20, 40],
            ridge_grid: vec![1e-8, 1e-6, 1e-4, 1e-2],
            ridge: 1e-6,
            folds: default_folds(),
            restarts: default_restarts(),
            tie_tolerance: default_tie(),
            min_samples_per_feature: 4,
            samples_per_cluster: 10,
            seed: 0,
        }
    }
}

fn default_folds() -> usize {
    5
}

fn default_restarts() -> usize {
    3
}

fn default_tie() -> f64 {
    0.02
}

/// States of the samples `idx`, `n×P` row-major.
pub(crate) fn states(data: &Dataset, idx: &[usize]) -> Vec<f64> {
    idx.iter().flat_map(|&i| data.x(i).iter().copied()).collect()
}

/// The mean normalised local action spectrum (`Q` values, ascending, summing to one): the
/// samples are split into small k-means clusters of states (about `samples_per_cluster` each);
/// each cluster's action scatter `Σ u uᵀ` is divided by its trace, and the spectra are averaged
/// with the traces as weights. Small clusters keep the constraint's variation inside one cluster
/// (its curvature) well below the jump at `S`.
pub(crate) fn local_spectrum(data: &Dataset, idx: &[usize], samples_per_cluster: usize, seed: u64) -> Result<Vec<f64>> {
    let (p, q) = (data.p, data.q);
    let k = (idx.len() / samples_per_cluster.max(1)).clamp(1, 100);
    let xs = states(data, idx);
    let centres = crate::cluster::KMeans::new(k).seed(seed).max_iterations(10).fit(&xs, p)?;
    let k = centres.len() / p;
    let mut blocks = vec![DMatrix::<f64>::zeros(q, q); k];
    for &i in idx {
        let (c, _) = crate::cluster::kmeans::nearest(&centres, p, data.x(i));
        let u = data.u_view(i);
        blocks[c] += u * u.transpose();
    }
    let mut mean = vec![0.0; q];
    let mut total = 0.0;
    for block in blocks {
        let tr = block.trace();
        if tr <= 0.0 {
            continue;
        }
        let (values, _) = ascending_eigen(&(block / tr));
        for (m, v) in mean.iter_mut().zip(values) {
            *m += tr * v.max(0.0);
        }
        total += tr;
    }
    Ok(mean.iter().map(|m| m / total.max(f64::MIN_POSITIVE)).collect())
}

/// A fit of the generalised problem on given features: `(Λ̃ rows, generalised eigenvalues)`.
pub(crate) struct Solution {
    /// `Λ̃`, `S×T`, `Λ̃ M Λ̃ᵀ = I`.
    pub lambda: DMatrix<f64>,
    /// The generalised eigenvalues, ascending.
    pub eigenvalues: Vec<f64>,
    /// The metric `M = G ⊗ I_Q` (with its jitter).
    pub metric: DMatrix<f64>,
}

/// Solves `(D̄ + ρ s I) λ = μ M λ` for the `dim` smallest `μ`, `s = tr(D̄)/T`, rows `Λ M Λᵀ = I`,
/// on the samples `idx` (`D = Σ Φ_A u uᵀ Φ_Aᵀ` over them given).
pub(crate) fn solve(
    data: &Dataset,
    idx: &[usize],
    rbf: &Rbf,
    d: &DMatrix<f64>,
    ridge: f64,
    dim: usize,
    label: i64,
) -> Result<Solution> {
    let k = rbf.len();
    let n = idx.len() as f64;
    let g = scatter(idx.len(), k, |j, out| out.copy_from_slice(rbf.features(data.x(idx[j])).as_slice())) / n;
    solve_means(&g, &(d / n), data.q, ridge, dim, label)
}

/// [`solve`] from the means `G = mean φφᵀ` (`K×K`) and `D̄ = D/N` (`T×T`, `T = K·Q`), so that
/// callers holding scatters (e.g. of cross-validation blocks) need not recompute them.
pub(crate) fn solve_means(
    g: &DMatrix<f64>,
    dbar: &DMatrix<f64>,
    q: usize,
    ridge: f64,
    dim: usize,
    label: i64,
) -> Result<Solution> {
    let k = g.nrows();
    let t = k * q;
    let jitter = 1e-12 * g.trace() / k as f64;
    let mut m = DMatrix::zeros(t, t);
    for a in 0..k {
        for b in 0..k {
            let v = g[(a, b)] + if a == b { jitter } else { 0.0 };
            for i in 0..q {
                m[(a * q + i, b * q + i)] = v;
            }
        }
    }
    let chol = m.clone().cholesky().ok_or_else(|| {
        Error::InsufficientData(format!(
            "group {label}: the RBF features are linearly dependent on the data (fewer distinct states than features?)"
        ))
    })?;
    let l = chol.l();
    let s = dbar.trace() / t as f64;
    let dr = dbar + DMatrix::identity(t, t) * (ridge * s);
    // C = L⁻¹ D_ρ L⁻ᵀ, symmetric.
    let y =
        l.solve_lower_triangular(&dr).ok_or_else(|| Error::Invalid(format!("group {label}: singular RBF metric")))?;
    let c = l
        .solve_lower_triangular(&y.transpose())
        .ok_or_else(|| Error::Invalid(format!("group {label}: singular RBF metric")))?;
    let c = (&c + c.transpose()) * 0.5;
    let (eigenvalues, w) = ascending_eigen(&c);
    let lt = l.transpose();
    let lambda_cols = lt
        .solve_upper_triangular(&w.columns(0, dim).clone_owned())
        .ok_or_else(|| Error::Invalid(format!("group {label}: singular RBF metric")))?;
    Ok(Solution { lambda: lambda_cols.transpose(), eigenvalues, metric: m })
}

/// The largest number of features the group supports.
fn k_cap(n: usize, q: usize, o: &super::RbfOptions) -> usize {
    (n / (q * o.min_samples_per_feature).max(1)).max(1)
}

/// The numbers of features to try: the fixed `K`, or the grid's values the group supports.
pub(crate) fn candidates(n: usize, q: usize, features: &RbfFeatures, ro: &RbfOptions) -> Vec<usize> {
    match features {
        RbfFeatures::Fixed(k) => vec![*k],
        RbfFeatures::Auto => {
            let cap = k_cap(n, q, ro);
            let mut c: Vec<usize> = ro.k_grid.iter().copied().filter(|&k| k >= 1 && k <= cap).collect();
            if c.is_empty() {
                c.push(ro.k_grid.iter().copied().min().unwrap_or(1).clamp(1, cap));
            }
            c
        }
    }
}

/// The state-dependent estimator: RBF features `Φ_A(x) = φ(x) ⊗ I_Q` on each group's own k-means
/// centres, `Λ̃` from the generalised eigenproblem `D̄ λ = μ M λ` (see the module docs);
/// `StateDependent::new(options).fit(&data)` with `options.phi` = `rbf:K` or `rbf:auto`.
#[derive(Debug, Clone)]
pub struct StateDependent {
    /// Its options (`phi` must be RBF features; `rbf` holds their settings).
    pub options: ConstraintOptions,
}

impl StateDependent {
    /// An estimator with these options.
    pub fn new(options: ConstraintOptions) -> Self {
        StateDependent { options }
    }

    /// The RBF settings of `phi`, or an error for any other `Φ_A`.
    fn features(&self) -> Result<RbfFeatures> {
        match self.options.phi {
            PhiSpec::Rbf(f) => Ok(f),
            other => Err(Error::Invalid(format!(
                "the state-dependent estimator learns on RBF features (rbf:K or rbf:auto), not on Phi_A = {other}"
            ))),
        }
    }
}

impl ConstraintEstimator for StateDependent {
    fn options(&self) -> &ConstraintOptions {
        &self.options
    }

    fn check_options(&self) -> Result<()> {
        self.features()?;
        let ro = &self.options.rbf;
        if ro.folds < 2 {
            return Err(Error::Invalid(format!("rbf:auto needs at least 2 cross-validation blocks, not {}", ro.folds)));
        }
        if ro.k_grid.is_empty() || ro.ridge_grid.is_empty() {
            return Err(Error::Invalid("rbf:auto needs at least one feature count and one ridge to try".into()));
        }
        Ok(())
    }

    /// Checks one group's inputs with the largest candidate `T`.
    fn check_group(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<()> {
        let (o, features) = (&self.options, self.features()?);
        let q = data.q;
        let t_max = candidates(idx.len(), q, &features, &o.rbf).into_iter().max().unwrap_or(1) * q;
        if let Some(s) = o.dim {
            if s >= q {
                return Err(Error::Invalid(format!(
                    "group {label}: S = {s} must be smaller than Q = {q} (the constraint acts on {q}-dimensional actions)"
                )));
            }
        }
        check_group(data, label, idx, &o.phi, t_max, o.dim)
    }

    /// Fits one group with RBF features (fixed `K`, or the model `selection` chooses).
    fn fit_checked(&self, data: &Dataset, label: i64, idx: &[usize]) -> Result<ConstraintGroup> {
        fit_group(data, label, idx, &self.features()?, &self.options)
    }
}

/// Fits one group with RBF features (fixed `K`, or the model chosen by `selection` for
/// `rbf:auto`); the inputs have passed [`StateDependent::check_group`].
fn fit_group(
    data: &Dataset,
    label: i64,
    idx: &[usize],
    features: &RbfFeatures,
    o: &ConstraintOptions,
) -> Result<ConstraintGroup> {
    let q = data.q;
    let ro = &o.rbf;
    let seed = group_seed(ro.seed, label);
    let spectrum =
        local_spectrum(data, idx, ro.samples_per_cluster * q, seed).map_err(|e| e.within(format!("group {label}")))?;
    let dim = match o.dim {
        Some(s) => s,
        None => o.rule.choose(&spectrum).dim,
    };
    match features {
        RbfFeatures::Auto => super::selection::select(data, label, idx, dim, spectrum, o),
        RbfFeatures::Fixed(k) => {
            let rbf = Rbf::fit(&states(data, idx), data.p, *k, seed).map_err(|e| e.within(format!("group {label}")))?;
            fit_on_features(data, label, idx, rbf, ro.ridge, dim, spectrum, o)
        }
    }
}

/// The seed of a group's k-means: the options' seed mixed with its label.
pub(crate) fn group_seed(seed: u64, label: i64) -> u64 {
    seed ^ (label as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Fits one group on the RBF features `rbf` with ridge `ridge` and dimension `dim` (the closed
/// form of the generalised problem, then, when the options ask for it, the refinement on the
/// projection error with rows kept at `Λ M Λᵀ = I`, kept only when it lowers the held-out error
/// of a blocked cross-validation, `refine::refine_by_cv`); `spectrum` is the local spectrum `S`
/// was read from.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_on_features(
    data: &Dataset,
    label: i64,
    idx: &[usize],
    rbf: Rbf,
    ridge: f64,
    dim: usize,
    spectrum: Vec<f64>,
    o: &ConstraintOptions,
) -> Result<ConstraintGroup> {
    let q = data.q;
    let t = rbf.len() * q;
    if idx.len() < t {
        return Err(Error::InsufficientData(format!(
            "group {label} has {} samples but {} RBF features give T = {t}",
            idx.len(),
            rbf.len()
        )));
    }
    let map = FeatureMap::Rbf(&rbf);
    let d = group_scatter(data, idx, &map);
    super::scatter::check_finite(&d, label)?;
    let sol = solve(data, idx, &rbf, &d, ridge, dim, label)?;
    let (lambda, objectives) = match &o.refine {
        Some(r) => {
            let refined =
                super::refine::refine_checked(data, idx, &map, &sol.lambda, Some(&sol.metric), r, &|train| {
                    let s = solve(data, train, &rbf, &group_scatter(data, train, &map), ridge, dim, label)?;
                    Ok((s.lambda, Some(s.metric)))
                })?;
            (refined.lambda, Some(refined.objectives))
        }
        None => (sol.lambda, None),
    };
    Ok(rbf_group(label, idx.len(), rbf, ridge, dim, spectrum, lambda, sol.eigenvalues, objectives, o))
}

/// The group of an RBF fit: `Λ̃` (rows `Λ M Λᵀ = I`), the generalised eigenvalues, the features
/// and ridge, the local spectrum `S` was read from and the refinement's objectives.
#[allow(clippy::too_many_arguments)]
pub(crate) fn rbf_group(
    label: i64,
    samples: usize,
    rbf: Rbf,
    ridge: f64,
    dim: usize,
    spectrum: Vec<f64>,
    lambda: DMatrix<f64>,
    eigenvalues: Vec<f64>,
    objectives: Option<super::refine::Objectives>,
    o: &ConstraintOptions,
) -> ConstraintGroup {
    let t = lambda.ncols();
    let phi = FeatureMap::Rbf(&rbf).spec();
    ConstraintGroup {
        dim,
        lambda: lambda.row_iter().map(|r| r.iter().copied().collect()).collect(),
        eigenvalues,
        normalisation: Normalisation::Data,
        dim_spectrum: Some(spectrum),
        objectives,
        estimate: GroupEstimate::Rbf { rbf, ridge },
        ..ConstraintGroup::base(label, Method::ClosedForm, phi, t, samples, o.dim.is_none())
    }
}
