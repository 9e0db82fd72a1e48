//! Model selection for a state-dependent constraint with no known Jacobian (`rbf:auto`,
//! docs/methods.md §3.1): the constant model `A(x) = Λ` (`Φ_A = I_Q`, which the RBF features contain
//! since the normalised features sum to one) and RBF models `A(x) = Σ_k φ_k(x) Λ_k` of several
//! sizes `K`, scored by cross-validated NPOE on contiguous blocks of the group.
//!
//! - **Folds**: the group's samples, in their order in the data (recordings are time series, so
//!   random folds would leak neighbouring samples), are cut into `folds` contiguous blocks; each
//!   block is predicted by a fit on the others. The score is
//!   `CV-NPOE = Σ_blocks Σ_{n ∈ block} ‖A_n⁺A_n u_n‖² / (N Σ_d Var_d(u))`.
//! - **Centres**: per `K`, `restarts` k-means runs on the group's states (unsupervised: the
//!   actions the score is about are not read); each placement is scored by the CV and the best
//!   kept, so the candidate's score is that of the very features the final model uses and the
//!   choice does not hang on one k-means seed. With the centres fixed, the scatters `D_b`, `G_b`
//!   of every block are summed once and a fold's are `D − D_b`, `G − G_b`, shared by every ridge.
//! - **Sizes**: `K` grows through `k_grid` until the CV error turns up (a size scoring above the
//!   best so far by more than `tie_tolerance`); larger sizes are not tried.
//! - **Ridge**: for the first placement of each `K`, the ridge is chosen from `ridge_grid`,
//!   extended by factors of 100 while the best value is at an edge of the grid (down to `1e-16`,
//!   up to `1e4`); the other placements are scored at that ridge.
//! - **Refinement**: with `ConstraintOptions::refine` set, the constant model and the best RBF
//!   candidate (by closed-form score) are refined on the projection error (`refine`) on every
//!   training block (at `refine::CV_REFINE`'s limits) and scored so. A candidate's score is the
//!   lower of the two, and the final fit is refined only when refinement lowered the held-out
//!   error: it never makes the held-out error worse than the closed form it starts from.
//! - **Choice**: the lowest score; a candidate counts as tied with it when its score is within
//!   `tie_tolerance` (relative) of it or within one standard error of the paired per-sample
//!   difference (`Σ_n d_n ≤ √(N Var(d))`, `d_n` the difference of the two candidates' held-out
//!   errors on sample `n`: a CV score of `N` noisy samples is itself uncertain), and the simplest
//!   tied candidate wins (constant, then the fewest features). The chosen model is then fitted on
//!   the whole group with the chosen centres and ridge.

use super::features::{PhiSpec, RbfFeatures};
use super::model::{ConstraintGroup, Method};
use super::refine::{blocks, cv_errors, keep_if, Features, FoldStart};
use super::scatter::{scatter, smallest_rows};
use super::state_dependent::{candidates, group_seed, rbf_group, solve_means, states};
use super::ConstraintOptions;
use crate::cluster::Rbf;
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Smallest and largest ridge the grid is extended to.
const RIDGE_RANGE: (f64, f64) = (1e-16, 1e4);

/// One candidate model and its cross-validated NPOE.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

impl Candidate {
    /// The score it is ranked by: the lower of the refined and the closed-form CV-NPOE.
    pub fn score(&self) -> f64 {
        self.refined.map_or(self.closed_form, |r| r.min(self.closed_form))
    }

    /// True when the refinement lowered its held-out error (so the final fit is refined).
    pub fn refine_wins(&self) -> bool {
        self.refined.is_some_and(|r| r < self.closed_form)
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
#[serde(deny_unknown_fields)]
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

/// Scatters of a fixed feature map summed per block: `D_b = Σ_{n∈b} (φ_n⊗u_n)(φ_n⊗u_n)ᵀ` and
/// `G_b = Σ_{n∈b} φ_nφ_nᵀ`, and their totals.
struct BlockScatters {
    d: Vec<DMatrix<f64>>,
    g: Vec<DMatrix<f64>>,
    d_all: DMatrix<f64>,
    g_all: DMatrix<f64>,
}

impl BlockScatters {
    /// The scatters of features `phi` (`K` per sample) and actions `u` over `parts`.
    fn new(k: usize, q: usize, phi: &[f64], u: &[f64], parts: &[Range<usize>]) -> Self {
        let t = k * q;
        let (mut d, mut g) = (Vec::new(), Vec::new());
        for b in parts {
            d.push(scatter(b.len(), t, |j, out| {
                let (f, uu) =
                    (&phi[(b.start + j) * k..(b.start + j + 1) * k], &u[(b.start + j) * q..(b.start + j + 1) * q]);
                for (kk, &fk) in f.iter().enumerate() {
                    for (o, &ui) in out[kk * q..(kk + 1) * q].iter_mut().zip(uu) {
                        *o = fk * ui;
                    }
                }
            }));
            g.push(scatter(b.len(), k, |j, out| out.copy_from_slice(&phi[(b.start + j) * k..(b.start + j + 1) * k])));
        }
        let d_all = d.iter().fold(DMatrix::zeros(t, t), |a, b| a + b);
        let g_all = g.iter().fold(DMatrix::zeros(k, k), |a, b| a + b);
        BlockScatters { d, g, d_all, g_all }
    }

    /// The means `(G, D̄)` over every block but `f` (`n_train` samples); all blocks for `None`.
    fn means(&self, f: Option<usize>, n_train: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = n_train.max(1) as f64;
        match f {
            Some(f) => ((&self.g_all - &self.g[f]) / n, (&self.d_all - &self.d[f]) / n),
            None => (&self.g_all / n, &self.d_all / n),
        }
    }
}

/// One RBF placement with its scatters and scores.
struct Placement {
    rbf: Rbf,
    feat: Features,
    scat: BlockScatters,
    ridge: f64,
    ridges_tried: Vec<f64>,
    score: f64,
    errors: Vec<f64>,
}

/// The fold starts of the RBF closed form with features `scat` and ridge `ridge`.
fn rbf_start<'a>(
    scat: &'a BlockScatters,
    parts: &'a [Range<usize>],
    n: usize,
    q: usize,
    ridge: f64,
    dim: usize,
    label: i64,
) -> Box<FoldStart<'a>> {
    Box::new(move |f: usize| {
        let (g, d) = scat.means(Some(f), n - parts[f].len());
        let sol = solve_means(&g, &d, q, ridge, dim, label)?;
        Ok((sol.lambda, Some(sol.metric)))
    })
}

/// Scores one placement of `K` centres over the ridge grid (extended at its edges); `None` when
/// no ridge gives a finite score.
#[allow(clippy::too_many_arguments)]
fn score_placement(
    rbf: Rbf,
    u: &[f64],
    xs: &[f64],
    parts: &[Range<usize>],
    dim: usize,
    denom: f64,
    ridges: &[f64],
    label: i64,
) -> Option<Placement> {
    let (p, k) = (rbf.p, rbf.len());
    let n = xs.len() / p;
    let q = u.len() / n;
    let phi: Vec<f64> =
        (0..n).into_par_iter().flat_map_iter(|j| rbf.features(&xs[j * p..(j + 1) * p]).as_slice().to_vec()).collect();
    let scat = BlockScatters::new(k, q, &phi, u, parts);
    let feat = Features::Rbf { k, q, phi, u: u.to_vec() };
    let score = |ridge: f64| -> Option<(f64, Vec<f64>)> {
        let (e, _) = cv_errors(&feat, parts, &*rbf_start(&scat, parts, n, q, ridge, dim, label), None).ok()?;
        let s = e.iter().sum::<f64>() / denom;
        s.is_finite().then_some((s, e))
    };
    let mut grid: Vec<(f64, f64, Vec<f64>)> = ridges.iter().filter_map(|&r| score(r).map(|(s, e)| (r, s, e))).collect();
    if grid.is_empty() {
        return None;
    }
    grid.sort_by(|a, b| a.0.total_cmp(&b.0));
    while ridges.len() > 1 {
        let best = (0..grid.len()).min_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1)).unwrap_or(0);
        let next = if best == 0 && grid[0].0 / 100.0 >= RIDGE_RANGE.0 {
            grid[0].0 / 100.0
        } else if best == grid.len() - 1 && grid[best].0 * 100.0 <= RIDGE_RANGE.1 {
            grid[best].0 * 100.0
        } else {
            break;
        };
        match score(next) {
            Some((s, e)) => {
                grid.push((next, s, e));
                grid.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            None => break,
        }
    }
    let ridges_tried = grid.iter().map(|g| g.0).collect();
    let best = (0..grid.len()).min_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1)).unwrap_or(0);
    let (ridge, score, errors) = grid.swap_remove(best);
    Some(Placement { rbf, feat, scat, ridge, ridges_tried, score, errors })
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
    let parts = blocks(n, folds);
    let u: Vec<f64> = idx.iter().flat_map(|&i| data.u(i).iter().copied()).collect();
    let xs = states(data, idx);
    let denom = n as f64 * crate::metrics::policy_variance(&u, q).max(f64::MIN_POSITIVE);
    let seed = group_seed(ro.seed, label);
    let within = |e: Error| e.within(format!("group {label}"));

    // The constant model: K = 1 feature equal to one, rows ΛΛᵀ = I.
    let ones = vec![1.0; n];
    let c_scat = BlockScatters::new(1, q, &ones, &u, &parts);
    let c_feat = Features::Rbf { k: 1, q, phi: ones, u: u.clone() };
    let c_start = |f: usize| -> Result<(DMatrix<f64>, Option<DMatrix<f64>>)> {
        let (_, d) = c_scat.means(Some(f), n - parts[f].len());
        let (rows, _) = smallest_rows(&d, dim);
        Ok((DMatrix::from_fn(dim, q, |s, c| rows[s][c]), None))
    };
    let (c_closed, c_refined) = cv_errors(&c_feat, &parts, &c_start, o.refine.as_ref()).map_err(within)?;
    let sum = |e: &[f64]| e.iter().sum::<f64>() / denom;
    let mut table = vec![Candidate {
        features: 0,
        ridge: None,
        ridges_tried: Vec::new(),
        closed_form: sum(&c_closed),
        refined: c_refined.as_deref().map(sum),
    }];
    let mut errors = vec![match (&c_refined, table[0].refine_wins()) {
        (Some(r), true) => r.clone(),
        _ => c_closed,
    }];

    // RBF models of the sizes every training block supports; per size the best placement.
    let min_train = parts.iter().map(|b| n - b.len()).min().unwrap_or(0);
    let mut placements: Vec<Placement> = Vec::new();
    for k in candidates(min_train, q, &RbfFeatures::Auto, ro) {
        if k < 2 || min_train < k * q {
            continue;
        }
        let mut best: Option<Placement> = None;
        for r in 0..ro.restarts.max(1) as u64 {
            let Ok(rbf) = Rbf::fit(&xs, p, k, seed.wrapping_add(r.wrapping_mul(0x51_7cc1_b727_220a))) else {
                continue;
            };
            if rbf.len() != k {
                continue; // fewer distinct states than centres
            }
            // The first placement searches the ridge; the others are scored at its choice.
            let ridges = best.as_ref().map_or(ro.ridge_grid.clone(), |b| vec![b.ridge]);
            if let Some(pl) = score_placement(rbf, &u, &xs, &parts, dim, denom, &ridges, label) {
                if best.as_ref().is_none_or(|b| pl.score < b.score) {
                    best = Some(pl);
                }
            }
        }
        let Some(pl) = best else { continue };
        // The CV error has turned up: larger K (costlier, and fitting noise) are not tried.
        let so_far = table.iter().map(|c| c.closed_form).fold(f64::INFINITY, f64::min);
        let turned_up = pl.score > so_far * (1.0 + ro.tie_tolerance);
        table.push(Candidate {
            features: k,
            ridge: Some(pl.ridge),
            ridges_tried: pl.ridges_tried.clone(),
            closed_form: pl.score,
            refined: None,
        });
        errors.push(pl.errors.clone());
        placements.push(pl);
        if turned_up {
            break;
        }
    }
    // The best RBF candidate by closed-form score, refined on every training block.
    if let (Some(r), Some(c)) =
        (&o.refine, (1..table.len()).min_by(|&a, &b| table[a].closed_form.total_cmp(&table[b].closed_form)))
    {
        let pl = &placements[c - 1];
        let start = rbf_start(&pl.scat, &parts, n, q, pl.ridge, dim, label);
        let (_, refined) = cv_errors(&pl.feat, &parts, &*start, Some(r)).map_err(within)?;
        let refined = refined.unwrap_or_default();
        table[c].refined = Some(sum(&refined));
        if table[c].refine_wins() {
            errors[c] = refined;
        }
    }

    let best = (0..table.len()).min_by(|&a, &b| table[a].score().total_cmp(&table[b].score())).unwrap_or(0);
    let tied = |c: usize| {
        let (sc, sb) = (table[c].score(), table[best].score());
        if sc <= sb * (1.0 + ro.tie_tolerance) {
            return true;
        }
        let d: Vec<f64> = errors[c].iter().zip(&errors[best]).map(|(a, b)| a - b).collect();
        let m = d.len() as f64;
        let mean = d.iter().sum::<f64>() / m;
        let var = d.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (m - 1.0).max(1.0);
        d.iter().sum::<f64>() <= (m * var).sqrt()
    };
    let chosen = (0..table.len()).find(|&c| tied(c)).unwrap_or(best);
    let pick = table[chosen].clone();
    let refine = |feat: &Features, start: &DMatrix<f64>, metric: Option<&DMatrix<f64>>| -> Result<_> {
        // Refined only when the cross-validation refined this candidate and that won; a
        // candidate the cross-validation did not refine stays the closed form (no `cv`).
        match (&o.refine, pick.refined) {
            (Some(r), Some(refined)) => {
                let kept = keep_if(feat, start, metric, r, (pick.closed_form, refined))?;
                Ok((kept.lambda, Some(kept.objectives)))
            }
            _ => Ok((start.clone(), None)),
        }
    };
    let group = if pick.features == 0 {
        let (_, d) = c_scat.means(None, n);
        super::scatter::check_finite(&d, label)?;
        let (rows, eigenvalues) = smallest_rows(&d, dim);
        let start = DMatrix::from_fn(dim, q, |s, c| rows[s][c]);
        let (lambda, objectives) = refine(&c_feat, &start, None)?;
        ConstraintGroup {
            dim,
            lambda: lambda.row_iter().map(|r| r.iter().copied().collect()).collect(),
            eigenvalues,
            dim_spectrum: Some(spectrum),
            objectives,
            ..ConstraintGroup::base(label, Method::ClosedForm, PhiSpec::Identity, q, n, o.dim.is_none())
        }
    } else {
        let pl = placements.swap_remove(chosen - 1);
        let (g, d) = pl.scat.means(None, n);
        super::scatter::check_finite(&d, label)?;
        let sol = solve_means(&g, &d, q, pl.ridge, dim, label)?;
        let (lambda, objectives) = refine(&pl.feat, &sol.lambda, Some(&sol.metric))?;
        rbf_group(label, n, pl.rbf, pl.ridge, dim, spectrum, lambda, sol.eigenvalues, objectives, o)
    };
    Ok(ConstraintGroup {
        selection: Some(Selection { folds, tie_tolerance: ro.tie_tolerance, candidates: table, chosen }),
        ..group
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_contiguous_and_cover_the_group() {
        let b = blocks(23, 5);
        let all: Vec<usize> = b.iter().flat_map(|r| r.clone()).collect();
        assert_eq!(all, (0..23).collect::<Vec<_>>());
        for r in &b {
            let train = super::super::refine::outside(23, r);
            assert_eq!(train.len() + r.len(), 23);
            assert!(train.iter().all(|i| !r.contains(i)));
        }
    }

    #[test]
    fn block_scatters_sum_to_the_whole_and_leave_one_block_out() {
        let (k, q, n) = (3, 2, 17);
        let phi: Vec<f64> = (0..n * k).map(|i| ((i * 37 % 11) as f64).sin().abs()).collect();
        let u: Vec<f64> = (0..n * q).map(|i| ((i * 13 % 7) as f64).cos()).collect();
        let parts = blocks(n, 4);
        let s = BlockScatters::new(k, q, &phi, &u, &parts);
        // Direct D over the samples outside block 1.
        let train = super::super::refine::outside(n, &parts[1]);
        let mut d = DMatrix::<f64>::zeros(k * q, k * q);
        for &j in &train {
            let v = nalgebra::DVector::from_fn(k * q, |r, _| phi[j * k + r / q] * u[j * q + r % q]);
            d += &v * v.transpose();
        }
        let (_, dm) = s.means(Some(1), train.len());
        assert!((dm * train.len() as f64 - d).norm() < 1e-12);
    }
}
