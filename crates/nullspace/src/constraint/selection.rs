//! Model selection for a state-dependent constraint with no known Jacobian (`rbf:auto`, SPEC
//! §3.1): the constant model `A(x) = Λ` (`Φ_A = I_Q`, which the RBF features contain since the
//! normalised features sum to one) and RBF models `A(x) = Σ_k φ_k(x) Λ_k` of several sizes `K`,
//! scored by cross-validated NPOE on contiguous blocks of the group.
//!
//! - **Folds**: the group's samples, in their order in the data (recordings are time series, so
//!   random folds would leak neighbouring samples), are cut into `folds` contiguous blocks; each
//!   block is predicted by a fit on the others. The score is
//!   `CV-NPOE = Σ_blocks Σ_{n ∈ block} ‖A_n⁺A_n u_n‖² / (N Σ_d Var_d(u))`.
//! - **Ridge**: per `K`, the closed form's ridge is chosen from `ridge_grid`, extended by factors
//!   of 100 while the best value is at an edge of the grid (down to `1e-16`, up to `1e4`).
//! - **k-means restarts**: each RBF fit keeps the best of `restarts` k-means runs (smallest
//!   within-cluster sum of squares), so the choice does not hang on one seed.
//! - **Refinement**: with `ConstraintOptions::refine` set, the constant model and the
//!   [`REFINED_RBF`] RBF candidates with the lowest closed-form scores (at their best ridges) are
//!   refined on the projection error (`refine`) on every training block and scored so (the
//!   refinement of a training block stops at [`CV_REFINE`]'s looser limits); the other RBF
//!   candidates keep their closed-form scores.
//! - **Choice**: the lowest score; a candidate counts as tied with it when its score is within
//!   `tie_tolerance` (relative) of it or within one standard error of the paired per-sample
//!   difference (`Σ_n d_n ≤ √(N Var(d))`, `d_n` the difference of the two candidates' held-out
//!   errors on sample `n`: a CV score of `N` noisy samples is itself uncertain), and the simplest
//!   tied candidate wins (constant, then the fewest features). The chosen model is then fitted on
//!   the whole group.

use super::features::{FeatureMap, PhiSpec, RbfFeatures};
use super::model::{ConstraintGroup, Method};
use super::scatter::{group_scatter, smallest_rows};
use super::refine::{projection_objective, refine, sample_errors, RefineOptions};
use super::state_dependent::{candidates, fit_on_features, group_seed, solve, states};
use super::ConstraintOptions;
use crate::cluster::Rbf;
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// RBF candidates refined in the cross-validation (those with the lowest closed-form scores).
pub const REFINED_RBF: usize = 2;

/// Limits of the refinement on a training block: at most 10 iterations, stopping when a step
/// gains less than `1e-4` of the objective.
pub const CV_REFINE: RefineOptions = RefineOptions { max_iterations: 10, tolerance: 1e-4 };

/// Smallest and largest ridge the grid is extended to.
const RIDGE_RANGE: (f64, f64) = (1e-16, 1e4);

/// One candidate model and its cross-validated NPOE.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// RBF features `K`; 0 for the constant model.
    pub features: usize,
    /// The ridge chosen for it (RBF models).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ridge: Option<f64>,
    /// The ridges tried (after any extension of the grid).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ridges_tried: Vec<f64>,
    /// CV-NPOE of the closed form (at the chosen ridge).
    pub closed_form: f64,
    /// CV-NPOE after refinement, when refined.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<f64>,
}

/// The refinement limits on a training block: the options', no looser than [`CV_REFINE`].
fn cv_limits(r: &RefineOptions) -> RefineOptions {
    RefineOptions {
        max_iterations: r.max_iterations.min(CV_REFINE.max_iterations),
        tolerance: r.tolerance.max(CV_REFINE.tolerance),
    }
}

impl Candidate {
    /// The score it is ranked by: refined CV-NPOE, or the closed form's.
    pub fn score(&self) -> f64 {
        self.refined.unwrap_or(self.closed_form)
    }

    /// `constant` or `rbf:K`.
    pub fn name(&self) -> String {
        if self.features == 0 {
            "constant".into()
        } else {
            format!("rbf:{}", self.features)
        }
    }
}

/// The candidates of one group and the choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Contiguous blocks used.
    pub folds: usize,
    /// Relative tie tolerance.
    pub tie_tolerance: f64,
    /// Candidates, simplest first.
    pub candidates: Vec<Candidate>,
    /// Index of the chosen candidate.
    pub chosen: usize,
}

/// The `folds` contiguous blocks of `idx` as `(train, test)` pairs.
pub fn blocks(idx: &[usize], folds: usize) -> Vec<(Vec<usize>, Vec<usize>)> {
    let n = idx.len();
    (0..folds)
        .map(|f| {
            let (a, b) = (f * n / folds, (f + 1) * n / folds);
            let train = idx[..a].iter().chain(&idx[b..]).copied().collect();
            (train, idx[a..b].to_vec())
        })
        .collect()
}

/// `K` centres by k-means from `restarts` seeds, keeping the smallest within-cluster sum of
/// squares.
pub fn best_of_restarts(x: &[f64], p: usize, k: usize, seed: u64, restarts: usize) -> Result<Rbf> {
    let mut best: Option<(f64, Rbf)> = None;
    for r in 0..restarts.max(1) as u64 {
        let rbf = Rbf::fit(x, p, k, seed.wrapping_add(r.wrapping_mul(0x51_7cc1_b727_220a)))?;
        let sse: f64 = x.chunks_exact(p).map(|pt| crate::cluster::kmeans::nearest(&rbf.centres, p, pt).1).sum();
        if best.as_ref().is_none_or(|b| sse < b.0) {
            best = Some((sse, rbf));
        }
    }
    best.map(|b| b.1).ok_or_else(|| Error::InsufficientData("no k-means run".into()))
}

/// One fold of an RBF candidate: its features and scatter on the training block.
struct RbfFold {
    rbf: Rbf,
    d: DMatrix<f64>,
}

/// Chooses and fits the model of one group (module docs); `dim` and the local `spectrum` it was
/// read from are given.
pub(crate) fn select(
    data: &Dataset,
    label: i64,
    idx: &[usize],
    dim: usize,
    spectrum: Vec<f64>,
    o: &ConstraintOptions,
) -> Result<ConstraintGroup> {
    let (p, q) = (data.p, data.q);
    let ro = &o.rbf;
    let n = idx.len();
    let folds = ro.folds.clamp(2, (n / (2 * q).max(1)).max(2));
    let parts = blocks(idx, folds);
    let u: Vec<f64> = idx.iter().flat_map(|&i| data.u(i).iter().copied()).collect();
    let denom = n as f64 * crate::metrics::policy_variance(&u, q).max(f64::MIN_POSITIVE);
    let seed = group_seed(ro.seed, label);
    let within = |e: Error| e.within(format!("group {label}"));

    // Per candidate, its held-out error on every sample (blocks in order).
    let mut errors: Vec<Vec<f64>> = Vec::new();
    // The constant model.
    let constant = {
        let scores: Vec<Vec<f64>> = parts
            .par_iter()
            .map(|(train, test)| -> Result<Vec<f64>> {
                let map = FeatureMap::Identity;
                let d = group_scatter(data, train, &map);
                let (rows, _) = smallest_rows(&d, dim);
                let mut l = DMatrix::from_fn(dim, q, |s, c| rows[s][c]);
                if let Some(r) = &o.refine {
                    l = refine(data, train, &map, &l, None, &cv_limits(r))?.lambda;
                }
                Ok(sample_errors(data, test, &map, &l))
            })
            .collect::<Result<_>>()?;
        let e: Vec<f64> = scores.concat();
        let score = e.iter().sum::<f64>() / denom;
        errors.push(e);
        Candidate {
            features: 0,
            ridge: None,
            ridges_tried: Vec::new(),
            closed_form: score,
            refined: o.refine.map(|_| score),
        }
    };
    let mut table = vec![constant];
    let mut fits: Vec<Vec<RbfFold>> = Vec::new();

    // RBF models of the sizes every training block supports.
    let min_train = parts.iter().map(|(t, _)| t.len()).min().unwrap_or(0);
    for k in candidates(min_train, q, &RbfFeatures::Auto, ro) {
        if k < 2 || min_train < k * q {
            continue;
        }
        let fold_fits: Vec<RbfFold> = match parts
            .par_iter()
            .map(|(train, _)| -> Result<RbfFold> {
                let rbf = best_of_restarts(&states(data, train), p, k, seed, ro.restarts)?;
                let d = group_scatter(data, train, &FeatureMap::Rbf(&rbf));
                super::scatter::check_finite(&d, label)?;
                Ok(RbfFold { rbf, d })
            })
            .collect::<Result<Vec<_>>>()
        {
            Ok(f) if f.iter().all(|f| f.rbf.len() == k) => f,
            _ => continue, // fewer distinct states than centres, or a degenerate fit
        };
        let score_ridge = |ridge: f64| -> Option<f64> {
            let parts_scores: Option<Vec<f64>> = parts
                .par_iter()
                .zip(&fold_fits)
                .map(|((train, test), ff)| {
                    let sol = solve(data, train, &ff.rbf, &ff.d, ridge, dim, label).ok()?;
                    Some(projection_objective(data, test, &FeatureMap::Rbf(&ff.rbf), &sol.lambda))
                })
                .collect();
            let s = parts_scores?.iter().sum::<f64>() / denom;
            s.is_finite().then_some(s)
        };
        let mut grid: Vec<(f64, f64)> = ro.ridge_grid.iter().filter_map(|&r| score_ridge(r).map(|s| (r, s))).collect();
        if grid.is_empty() {
            continue;
        }
        grid.sort_by(|a, b| a.0.total_cmp(&b.0));
        loop {
            let best = (0..grid.len()).min_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1)).unwrap_or(0);
            let next = if best == 0 && grid[0].0 / 100.0 >= RIDGE_RANGE.0 {
                grid[0].0 / 100.0
            } else if best == grid.len() - 1 && grid[best].0 * 100.0 <= RIDGE_RANGE.1 {
                grid[best].0 * 100.0
            } else {
                break;
            };
            match score_ridge(next) {
                Some(s) => {
                    grid.push((next, s));
                    grid.sort_by(|a, b| a.0.total_cmp(&b.0));
                }
                None => break,
            }
        }
        let (ridge, closed_form) = *grid.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or(&grid[0]);
        let e: Option<Vec<Vec<f64>>> = parts
            .par_iter()
            .zip(&fold_fits)
            .map(|((train, test), ff)| {
                let sol = solve(data, train, &ff.rbf, &ff.d, ridge, dim, label).ok()?;
                Some(sample_errors(data, test, &FeatureMap::Rbf(&ff.rbf), &sol.lambda))
            })
            .collect();
        let Some(e) = e else { continue };
        errors.push(e.concat());
        table.push(Candidate {
            features: k,
            ridge: Some(ridge),
            ridges_tried: grid.iter().map(|g| g.0).collect(),
            closed_form,
            refined: None,
        });
        fits.push(fold_fits);
    }
    if let Some(r) = &o.refine {
        let mut order: Vec<usize> = (1..table.len()).collect();
        order.sort_by(|&a, &b| table[a].closed_form.total_cmp(&table[b].closed_form));
        for &c in order.iter().take(REFINED_RBF) {
            let ridge = table[c].ridge.unwrap_or(ro.ridge);
            let parts_errors: Result<Vec<Vec<f64>>> = parts
                .par_iter()
                .zip(&fits[c - 1])
                .map(|((train, test), ff)| {
                    let map = FeatureMap::Rbf(&ff.rbf);
                    let sol = solve(data, train, &ff.rbf, &ff.d, ridge, dim, label)?;
                    let l = refine(data, train, &map, &sol.lambda, Some(&sol.metric), &cv_limits(r))?.lambda;
                    Ok(sample_errors(data, test, &map, &l))
                })
                .collect();
            let e = parts_errors.map_err(within)?.concat();
            table[c].refined = Some(e.iter().sum::<f64>() / denom);
            errors[c] = e;
        }
    }

    let best = (0..table.len()).min_by(|&a, &b| table[a].score().total_cmp(&table[b].score())).unwrap_or(0);
    let tied = |c: usize| {
        let (sc, sb) = (table[c].score(), table[best].score());
        if sc <= sb * (1.0 + ro.tie_tolerance) {
            return true;
        }
        let d: Vec<f64> = errors[c].iter().zip(&errors[best]).map(|(a, b)| a - b).collect();
        let n = d.len() as f64;
        let mean = d.iter().sum::<f64>() / n;
        let var = d.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0).max(1.0);
        d.iter().sum::<f64>() <= (n * var).sqrt()
    };
    let chosen = (0..table.len()).find(|&c| tied(c)).unwrap_or(best);
    let selection = Selection { folds, tie_tolerance: ro.tie_tolerance, candidates: table, chosen };
    let pick = &selection.candidates[chosen];
    let group = if pick.features == 0 {
        fit_constant(data, label, idx, dim, spectrum, o)?
    } else {
        let rbf = best_of_restarts(&states(data, idx), p, pick.features, seed, ro.restarts).map_err(within)?;
        fit_on_features(data, label, idx, rbf, pick.ridge.unwrap_or(ro.ridge), dim, spectrum, o)?
    };
    Ok(ConstraintGroup { selection: Some(selection), ..group })
}

/// The constant model `A = Λ` (`Φ_A = I_Q`) on the whole group: the closed form, refined when
/// the options ask for it.
fn fit_constant(
    data: &Dataset,
    label: i64,
    idx: &[usize],
    dim: usize,
    spectrum: Vec<f64>,
    o: &ConstraintOptions,
) -> Result<ConstraintGroup> {
    let q = data.q;
    let map = FeatureMap::Identity;
    let d = group_scatter(data, idx, &map) / idx.len() as f64;
    super::scatter::check_finite(&d, label)?;
    let (rows, eigenvalues) = smallest_rows(&d, dim);
    let (lambda, objectives) = match &o.refine {
        Some(r) => {
            let start = DMatrix::from_fn(dim, q, |s, c| rows[s][c]);
            let refined = refine(data, idx, &map, &start, None, r)?;
            (refined.lambda.row_iter().map(|r| r.iter().copied().collect()).collect(), Some(refined.objectives))
        }
        None => (rows, None),
    };
    Ok(ConstraintGroup {
        dim,
        lambda,
        eigenvalues,
        dim_spectrum: Some(spectrum),
        objectives,
        ..ConstraintGroup::base(label, Method::ClosedForm, PhiSpec::Identity, q, idx.len(), o.dim.is_none())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_contiguous_and_cover_the_group() {
        let idx: Vec<usize> = (10..33).collect();
        let b = blocks(&idx, 5);
        let mut tests: Vec<usize> = b.iter().flat_map(|(_, t)| t.clone()).collect();
        assert_eq!(tests, idx);
        for (train, test) in &b {
            assert!(test.windows(2).all(|w| w[1] == w[0] + 1));
            assert_eq!(train.len() + test.len(), idx.len());
            assert!(train.iter().all(|i| !test.contains(i)));
        }
        tests.dedup();
        assert_eq!(tests.len(), 23);
    }

    #[test]
    fn restarts_keep_the_tightest_clustering() {
        let x: Vec<f64> = (0..200).map(|i| ((i * 37 % 101) as f64).sin() * (i % 7) as f64).collect();
        let sse =
            |r: &Rbf| -> f64 { x.chunks_exact(2).map(|pt| crate::cluster::kmeans::nearest(&r.centres, 2, pt).1).sum() };
        let best = best_of_restarts(&x, 2, 6, 3, 4).unwrap();
        for r in 0..4u64 {
            let one = Rbf::fit(&x, 2, 6, 3u64.wrapping_add(r.wrapping_mul(0x51_7cc1_b727_220a))).unwrap();
            assert!(sse(&best) <= sse(&one) + 1e-12);
        }
    }
}
