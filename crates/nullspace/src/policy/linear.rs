//! Policy models linear in their parameters, `π̃(x) = G(x) θ` (docs/methods.md §4.4), and the objectives
//! (LWCC, LWCP, DPL) as one least-squares problem over every sample.
//!
//! Each objective is a sum of per-sample squared residuals `‖t_n − R_n G(x_n) θ‖²`:
//!
//! | objective | rows `R_n` | target `t_n` | thesis |
//! |---|---|---|---|
//! | LWCC | `ûᵀ` (one row; `‖u‖ ≈ 0` skipped) | `‖u‖` | (2.14) |
//! | LWCP | `Ñ_n` | `u_n` | (3.11) |
//! | DPL  | `I` | `u_n` | (2.8) |
//!
//! so the normal equations are `H θ = g`, `H = Σ_n (R_n G_n)ᵀ(R_n G_n)`, `g = Σ_n (R_n G_n)ᵀ t_n`.
//! They are accumulated per constraint group ([`GroupScatter`]): the sums over the groups of a
//! cross-validation fold are then differences of totals, and a left-out group's residual
//! `θᵀH_kθ − 2θᵀg_k + c_k` needs no pass over its samples (the selection in
//! [`super::select`] scores every fold and ridge from one scatter).

use super::kron::KronBlock;
use super::objective::{check_projections, Method};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// A model class linear in its parameters: `π̃(x) = G(x) θ`, `G(x) ∈ R^{Q×D}` (docs/methods.md §4.4).
pub trait LinearModel: Send + Sync {
    /// State dimension `P`.
    fn p(&self) -> usize;
    /// Action dimension `Q`.
    fn q(&self) -> usize;
    /// Number of parameters `D`.
    fn dim(&self) -> usize;
    /// Writes `G(x)` (`Q×D`, row-major) into `g` (`g.len() == Q·D`, `x.len() == P`).
    fn design(&self, x: &[f64], g: &mut [f64]);
    /// The column blocks of `G(x) = [B_1(x) ⊗ φ_1(x)ᵀ | …]` when the design has that form
    /// ([`super::kron`]; column `off_j + α·K_j + k` is `B_j[:, α] φ_j[k]`), else none: the
    /// normal equations are then built from [`LinearModel::design`] alone.
    fn kron_blocks(&self) -> Vec<KronBlock> {
        Vec::new()
    }
    /// Writes every `B_j(x)` (`Q×r_j` row-major, one after the other) into `b` and every `φ_j(x)`
    /// into `phi` (only called when [`LinearModel::kron_blocks`] is not empty).
    fn kron_design(&self, _x: &[f64], _b: &mut [f64], _phi: &mut [f64]) {}
    /// Indices of the parameters the ridge leaves alone ([`ridge_solve_free`]): parts of the
    /// model a smoothness penalty should not shrink, as an additive model's linear terms and
    /// offsets. Default: none (every parameter penalised).
    fn unpenalised(&self) -> Vec<usize> {
        Vec::new()
    }
}

/// Samples per block of the scatter: big enough for an efficient matrix product, small enough to
/// keep one block's rows (`block · Q × D`) in cache-friendly memory.
const BLOCK: usize = 256;

/// The normal equations of one constraint group: `H = Σ AᵀA`, `g = Σ Aᵀt`, `c = Σ tᵀt`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroupScatter {
    /// The group's `constraint` label.
    pub label: i64,
    /// `H` (`D×D`).
    pub h: DMatrix<f64>,
    /// `g` (`D`).
    pub g: DVector<f64>,
    /// `Σ ‖t_n‖²`, the residual of `θ = 0`.
    pub c: f64,
}

impl GroupScatter {
    pub(crate) fn zeros(label: i64, d: usize) -> Self {
        GroupScatter { label, h: DMatrix::zeros(d, d), g: DVector::zeros(d), c: 0.0 }
    }

    pub(crate) fn add(&mut self, o: &GroupScatter) {
        self.h += &o.h;
        self.g += &o.g;
        self.c += o.c;
    }

    /// Residual `Σ ‖t_n − R_n G_n θ‖² = θᵀHθ − 2θᵀg + c` of the group's samples at `θ`.
    pub fn residual(&self, theta: &DVector<f64>) -> f64 {
        ((&self.h * theta).dot(theta) - 2.0 * self.g.dot(theta) + self.c).max(0.0)
    }
}

/// One sample's LWCP rows `R`, targets `t` and the constant `‖u‖² − ‖t‖²` of its residual.
type RowFactor = (DMatrix<f64>, DVector<f64>, f64);

/// The largest `‖u_n‖` of the `N×Q` actions `u`.
pub fn max_action_norm(u: &[f64], q: usize) -> f64 {
    u.chunks_exact(q).map(|u| u.iter().map(|v| v * v).sum::<f64>().sqrt()).fold(0.0, f64::max)
}

/// Accumulates the normal equations of `method` for `model` per constraint group of `data`
/// (groups in label order). `projections` are the `Ñ_n` (LWCP only); LWCC skips samples with
/// `‖u‖ ≤ zero_action · max_n ‖u_n‖`.
pub fn scatter(
    model: &dyn LinearModel,
    method: Method,
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    zero_action: f64,
) -> Result<Vec<GroupScatter>> {
    let umax = max_action_norm(&data.u, data.q);
    if umax == 0.0 && !data.is_empty() {
        return Err(Error::InsufficientData("every action is zero: the data say nothing about the policy".into()));
    }
    scatter_with_tolerance(model, method, data, projections, zero_action * umax)
}

/// [`scatter`] with LWCC's zero-action tolerance given as the absolute `zero_tol` (a chunk of a
/// larger data set takes it from the largest action of all of them); actions that are all zero
/// are no error here.
pub fn scatter_with_tolerance(
    model: &dyn LinearModel,
    method: Method,
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    zero_tol: f64,
) -> Result<Vec<GroupScatter>> {
    let (n, p, q, d) = (data.len(), data.p, data.q, model.dim());
    if model.p() != p || model.q() != q {
        return Err(Error::Shape(format!(
            "the model maps states of dimension {} to actions of dimension {}, but the data have P = {p}, Q = {q}",
            model.p(),
            model.q()
        )));
    }
    if n == 0 {
        return Err(Error::InsufficientData("no samples to learn a policy from".into()));
    }
    let projections = check_projections(method, n, q, projections)?;
    let groups = data.groups();
    let blocks = model.kron_blocks();
    if !blocks.is_empty() && blocks.iter().map(|b| b.rows * b.features).sum::<usize>() == d {
        let g: Vec<(i64, &[usize])> = groups.iter().map(|(&l, idx)| (l, &idx[..])).collect();
        return Ok(super::kron::scatter(model, &blocks, method, data, projections, zero_tol, &g));
    }
    // (group index, block of sample indices), processed in parallel and summed in this order
    let units: Vec<(usize, &[usize])> =
        groups.values().enumerate().flat_map(|(gi, idx)| idx.chunks(BLOCK).map(move |b| (gi, b))).collect();
    // LWCP: ‖u − ÑGθ‖² = ‖t − R G θ‖² + (‖u‖² − ‖t‖²) with ÑᵀÑ = Σ_k λ_k v_k v_kᵀ (λ_k > 0),
    // rows R = (√λ_k v_kᵀ) and targets t_k = v_kᵀÑᵀu / √λ_k: Q − S rows for a projection of rank
    // Q − S instead of Q.
    let factors: Option<Vec<RowFactor>> = projections.map(|pr| {
        pr.par_iter()
            .zip(data.u.par_chunks(q))
            .map(|(nm, ui)| {
                let s = nm.transpose() * nm;
                let eig = nalgebra::SymmetricEigen::new(s);
                let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, &l| m.max(l));
                let keep: Vec<usize> = (0..q).filter(|&k| eig.eigenvalues[k] > 1e-12 * lmax.max(1e-300)).collect();
                let ntu = nm.transpose() * DVector::from_column_slice(ui);
                let mut r = DMatrix::zeros(keep.len(), q);
                let mut t = DVector::zeros(keep.len());
                for (row, &k) in keep.iter().enumerate() {
                    let v = eig.eigenvectors.column(k);
                    let sl = eig.eigenvalues[k].sqrt();
                    for c in 0..q {
                        r[(row, c)] = sl * v[c];
                    }
                    t[row] = v.dot(&ntu) / sl;
                }
                let extra = (ui.iter().map(|v| v * v).sum::<f64>() - t.norm_squared()).max(0.0);
                (r, t, extra)
            })
            .collect()
    });
    let rows_per = if method == Method::Lwcc { 1 } else { q };
    let parts: Vec<(usize, GroupScatter)> = units
        .par_iter()
        .map(|&(gi, block)| {
            let mut a = DMatrix::<f64>::zeros(block.len() * rows_per, d);
            let mut t = DVector::<f64>::zeros(block.len() * rows_per);
            let mut gx = vec![0.0; q * d];
            let mut row = 0;
            let mut extra = 0.0;
            for &i in block {
                let ui = &data.u[i * q..(i + 1) * q];
                model.design(&data.x[i * p..(i + 1) * p], &mut gx);
                match method {
                    Method::Lwcc => {
                        let norm = ui.iter().map(|v| v * v).sum::<f64>().sqrt();
                        if norm <= zero_tol {
                            continue;
                        }
                        for c in 0..d {
                            a[(row, c)] = (0..q).map(|k| ui[k] * gx[k * d + c]).sum::<f64>() / norm;
                        }
                        t[row] = norm;
                        row += 1;
                    }
                    Method::Dpl => {
                        for k in 0..q {
                            for c in 0..d {
                                a[(row, c)] = gx[k * d + c];
                            }
                            t[row] = ui[k];
                            row += 1;
                        }
                    }
                    Method::Lwcp => {
                        let (r, tn, e) = &factors.as_ref().expect("checked above")[i];
                        for k in 0..r.nrows() {
                            for c in 0..d {
                                a[(row, c)] = (0..q).map(|j| r[(k, j)] * gx[j * d + c]).sum();
                            }
                            t[row] = tn[k];
                            row += 1;
                        }
                        extra += e;
                    }
                }
            }
            let a = a.rows(0, row).into_owned();
            let t = t.rows(0, row).into_owned();
            let at = a.transpose();
            let h = &at * &a;
            let g = &at * &t;
            (gi, GroupScatter { label: 0, h, g, c: t.norm_squared() + extra })
        })
        .collect();
    let mut out: Vec<GroupScatter> = groups.keys().map(|&l| GroupScatter::zeros(l, d)).collect();
    for (gi, s) in parts {
        out[gi].add(&s);
    }
    Ok(out)
}

/// Sum of the scatters of `groups`, leaving out the one at index `skip` (if any).
pub fn total(groups: &[GroupScatter], skip: Option<usize>) -> GroupScatter {
    let d = groups.first().map(|g| g.g.len()).unwrap_or(0);
    let mut t = GroupScatter::zeros(-1, d);
    for (k, g) in groups.iter().enumerate() {
        if Some(k) != skip {
            t.add(g);
        }
    }
    t
}

/// Solves `(H + (λ + 1e-14) m I) θ = g`, `m = tr(H)/D` the mean eigenvalue: a ridge relative to
/// the data's scale that pulls every parameter the data barely determine to zero (a parameter
/// only a left-out group excites must not be set by rounding), `λ ≥ 0`.
pub fn ridge_solve(h: &DMatrix<f64>, g: &DVector<f64>, lambda: f64) -> DVector<f64> {
    ridge_solve_free(h, g, lambda, &[])
}

/// [`ridge_solve`] with the parameters `free` ([`LinearModel::unpenalised`]) out of the ridge:
/// their diagonal gets only the `1e-14 m` that keeps the solve defined.
pub fn ridge_solve_free(h: &DMatrix<f64>, g: &DVector<f64>, lambda: f64, free: &[usize]) -> DVector<f64> {
    let d = g.len();
    let mean = h.trace() / d.max(1) as f64;
    if !(mean > 0.0) {
        return DVector::zeros(d);
    }
    let mut hr = h.clone();
    for e in 0..d {
        hr[(e, e)] += (lambda + 1e-14) * mean;
    }
    for &e in free.iter().filter(|&&e| e < d) {
        hr[(e, e)] -= lambda * mean;
    }
    match crate::linalg::cholesky_solve(hr.clone(), g) {
        Some(theta) => theta,
        None => super::objective::pinv_solve(hr, g, 1e-14),
    }
}

/// LWCC's zero-action tolerance of a fit, relative to the largest `‖u_n‖` of its data.
pub const ZERO_ACTION: f64 = 1e-9;

/// Checks a ridge value: finite and non-negative.
pub fn check_ridge(lambda: f64) -> Result<()> {
    if !(lambda >= 0.0 && lambda.is_finite()) {
        return Err(Error::Invalid(format!("the ridge must be finite and non-negative, got {lambda}")));
    }
    Ok(())
}

/// `π̃ = G(x) θ` for every row of `x` (`N×P` row-major) into `out` (`N×Q`), checking shapes and
/// finiteness.
pub fn predict_into(model: &dyn LinearModel, theta: &[f64], x: &[f64], out: &mut [f64]) -> Result<()> {
    let (p, q, d) = (model.p(), model.q(), model.dim());
    if !x.len().is_multiple_of(p) {
        return Err(Error::Shape(format!("{} state values are not whole states of dimension {p}", x.len())));
    }
    if out.len() != x.len() / p * q {
        return Err(Error::Shape(format!("an output of {} values for {} states of Q = {q}", out.len(), x.len() / p)));
    }
    if theta.len() != d {
        return Err(Error::Shape(format!("{} parameters for a model of {d}", theta.len())));
    }
    if let Some(k) = x.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite(format!("state {} holds {}", k / p, x[k])));
    }
    out.par_chunks_mut(q).zip(x.par_chunks(p)).for_each_init(
        || vec![0.0; q * d],
        |gx, (o, xi)| {
            model.design(xi, gx);
            for (k, ok) in o.iter_mut().enumerate() {
                *ok = gx[k * d..(k + 1) * d].iter().zip(theta).map(|(a, b)| a * b).sum();
            }
        },
    );
    if let Some(k) = out.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite(format!("π̃ at state {} is {}: the state is too large", k / q, out[k])));
    }
    Ok(())
}

/// Group labels of `data` in label order (the order of [`scatter`]'s result).
pub fn group_labels(data: &Dataset) -> Vec<i64> {
    let g: BTreeMap<i64, Vec<usize>> = data.groups();
    g.keys().copied().collect()
}
