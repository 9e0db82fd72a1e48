//! Refinement of a constraint estimate on the projection error (the NPOE numerator).
//!
//! The closed form minimises the data-normalised quadratic `Σ_n ‖Λ Φ_A(x_n) u_n‖²` (thesis eq.
//! 3.16). The error a user sees is the projection error
//!
//! `f(Λ) = Σ_n ‖A_n⁺ A_n u_n‖² = Σ_n u_nᵀ P_n u_n`,  `A_n = Λ Φ_A(x_n)`,  `P_n = A_n⁺A_n`,
//!
//! (for `S = 1` the residual is `a(x)ᵀu / ‖a(x)‖`). [`refine`] minimises `f` over `Λ` by
//! Levenberg–Marquardt, starting from the closed form, on the residuals `r_n = P_n u_n`. With
//! `C = (A Aᵀ)⁻¹`, `w = C A u` and `z = (I − P) u`, the residual's differential is
//!
//! `dr = (I − P) dAᵀ w + A⁺ dA z`
//!
//! (two terms in orthogonal subspaces), so `½ df = wᵀ dA z` (the gradient `w zᵀ`) and the
//! Gauss–Newton matrix is `wwᵀ ⊗ (I − P) + C ⊗ zzᵀ` in `dA`; `dA = dΛ Φ_A(x)` carries both to
//! `Λ` ([`residual_jacobian`], `gauss_newton`). `f` depends on `Λ` only through the row spaces of
//! the `A_n`, so `Λ → RΛ` (`R` invertible) changes nothing: after every step the rows are
//! normalised again (`ΛΛᵀ = I`, or `Λ M Λᵀ = I` for the data normalisation of RBF features),
//! which leaves `f` unchanged. A step is kept only when it lowers `f`, so the refined objective is
//! never above the closed form's, and data the closed form fits exactly (`f` at rounding level)
//! are returned unchanged.
//!
//! RBF features (`Φ_A = φ(x) ⊗ I_Q`) use the Kronecker structure: the Gauss–Newton matrix is
//! `Σ_n φ_n φ_nᵀ ⊗ G_n` (`G_n` the `SQ×SQ` matrix above), whose blocks are weighted Gram
//! matrices of the features (`gauss_newton`).
//!
//! **Cost.** Per sample: one Cholesky factor of the `S×S` matrix `AAᵀ` (closed form for `S = 1`),
//! in buffers reused from sample to sample; the `A_n` of a slab of samples and the Gauss–Newton
//! matrix are matrix products (`matrixmultiply`). The iteration stops when a step gains less than
//! `tolerance·f`, or when the decrease the Gauss–Newton model predicts is at the rounding level of
//! `f` (a start already at the minimum, such as the constant model's closed form, costs one
//! Gauss–Newton matrix). Measured in docs/constraint.md.

use super::features::FeatureMap;
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Samples per parallel chunk; fixed so that sums do not depend on the thread count.
const CHUNK: usize = 1024;

/// Samples per matrix product inside a chunk (the constraints `A_j`, the Gauss–Newton matrix).
const SLAB: usize = 256;

/// Cholesky pivots of `AAᵀ` below this fraction of its largest diagonal entry (singular values of
/// `A` below about `1e-5 σ_max`, where the rounding of `AAᵀ` starts to matter) send a sample to
/// the SVD of `A`.
const PIVOT: f64 = 1e-10;

/// A predicted decrease below this fraction of `f` is within the rounding of `f` (a sum of
/// thousands of terms): the refinement stops.
const ROUNDING: f64 = 1e-13;

/// Settings of the Levenberg–Marquardt refinement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefineOptions {
    /// Iterations at most (each one Gauss–Newton matrix and one or more trial steps).
    pub max_iterations: usize,
    /// Stop when a step lowers `f` by less than this fraction of `f`.
    pub tolerance: f64,
}

impl Default for RefineOptions {
    /// 30 iterations, relative tolerance `1e-6`.
    fn default() -> Self {
        RefineOptions { max_iterations: 30, tolerance: 1e-6 }
    }
}

/// Both objectives of a refinement, as reported with a fitted group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objectives {
    /// `f/N = mean_n ‖A_n⁺A_n u_n‖²` of the closed form.
    pub closed_form: f64,
    /// `f/N` after refinement (never above `closed_form`).
    pub refined: f64,
    /// Levenberg–Marquardt iterations that lowered `f` (0 when the refinement was not kept).
    pub iterations: usize,
    /// Held-out NPOE (blocked cross-validation) of the closed form and of the refinement, when
    /// they decided whether to keep it (`refine_by_cv`): the refinement is kept only when it
    /// lowers the held-out error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cv: Option<(f64, f64)>,
}

/// A refined `Λ̃` and its objectives.
#[derive(Debug, Clone)]
pub struct Refinement {
    /// `Λ̃`, `S×T`, rows normalised as the start's.
    pub lambda: DMatrix<f64>,
    /// Objectives before and after.
    pub objectives: Objectives,
}

/// The per-sample features the refinement reads, evaluated once.
pub(crate) enum Features {
    /// `Φ_A(x_n)` of every sample, `T×Q` column-major, one after another.
    Dense { t: usize, q: usize, phi: Vec<f64>, u: Vec<f64> },
    /// `φ(x_n)` of every sample (`K` values): `Φ_A = φ ⊗ I_Q`, `T = K·Q`.
    Rbf { k: usize, q: usize, phi: Vec<f64>, u: Vec<f64> },
}

impl Features {
    /// Evaluates `map` on the samples `idx` of `data`.
    pub(crate) fn new(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>) -> Self {
        let q = data.q;
        let u: Vec<f64> = idx.iter().flat_map(|&i| data.u(i).iter().copied()).collect();
        match map {
            FeatureMap::Rbf(rbf) => {
                let phi =
                    idx.iter().flat_map(|&i| rbf.features(data.x(i)).iter().copied().collect::<Vec<_>>()).collect();
                Features::Rbf { k: rbf.len(), q, phi, u }
            }
            _ => {
                let t = map.rows(q);
                let mut phi = vec![0.0; idx.len() * t * q];
                for (block, &i) in phi.chunks_mut(t * q).zip(idx) {
                    map.fill_matrix(data.x(i), map.given(data, i), q, block);
                }
                Features::Dense { t, q, phi, u }
            }
        }
    }

    /// The samples at positions `rows`, in order.
    pub(crate) fn rows(&self, rows: &[usize]) -> Self {
        let pick = |v: &[f64], w: usize| -> Vec<f64> {
            rows.iter().flat_map(|&j| v[j * w..(j + 1) * w].iter().copied()).collect()
        };
        match self {
            Features::Dense { t, q, phi, u } => Features::Dense { t: *t, q: *q, phi: pick(phi, t * q), u: pick(u, *q) },
            Features::Rbf { k, q, phi, u } => Features::Rbf { k: *k, q: *q, phi: pick(phi, *k), u: pick(u, *q) },
        }
    }

    /// The same samples with RBF features written out densely (`Φ_A = φ ⊗ I_Q`), to check the
    /// Kronecker path against the general one.
    #[cfg(test)]
    pub(crate) fn densified(&self) -> Self {
        match self {
            Features::Dense { t, q, phi, u } => Features::Dense { t: *t, q: *q, phi: phi.clone(), u: u.clone() },
            Features::Rbf { k, q, phi, u } => {
                let (k, q) = (*k, *q);
                let t = k * q;
                let n = u.len() / q;
                let mut dense = vec![0.0; n * t * q];
                for j in 0..n {
                    let block = &mut dense[j * t * q..(j + 1) * t * q];
                    for kk in 0..k {
                        for i in 0..q {
                            block[i * t + kk * q + i] = phi[j * k + kk];
                        }
                    }
                }
                Features::Dense { t, q, phi: dense, u: u.clone() }
            }
        }
    }

    pub(crate) fn len(&self) -> usize {
        match self {
            Features::Dense { q, u, .. } | Features::Rbf { q, u, .. } => u.len() / q,
        }
    }

    fn q(&self) -> usize {
        match self {
            Features::Dense { q, .. } | Features::Rbf { q, .. } => *q,
        }
    }

    fn t(&self) -> usize {
        match self {
            Features::Dense { t, .. } => *t,
            Features::Rbf { k, q, .. } => k * q,
        }
    }

    fn u(&self, j: usize) -> &[f64] {
        let q = self.q();
        match self {
            Features::Dense { u, .. } | Features::Rbf { u, .. } => &u[j * q..(j + 1) * q],
        }
    }

    /// Writes `A_j = Λ Φ_A(x_j)` (`S×Q`, column-major) of the samples `j ∈ range` one after
    /// another into `out`; `lambda` is `Λ` column-major (`S×T`). One matrix product for all of
    /// them: `[A_j …] = Λ [Φ_A(x_j) …]` (`S × (len·Q)`) for dense features, and
    /// `[vec A_j …] = [vec Λ_k]_k [φ(x_j) …]` (`SQ×K` times `K×len`) for RBF features.
    fn fill_constraints(&self, lambda: &[f64], s: usize, range: std::ops::Range<usize>, out: &mut [f64]) {
        let len = range.len();
        let q = self.q();
        let out = &mut out[..len * s * q];
        out.iter_mut().for_each(|v| *v = 0.0);
        match self {
            Features::Dense { t, phi, .. } => {
                let m = &phi[range.start * t * q..range.end * t * q];
                gemm_acc((s, *t, len * q), lambda, (1, s), m, (1, *t), out, (1, s));
            }
            Features::Rbf { k, phi, .. } => {
                let f = &phi[range.start * k..range.end * k];
                gemm_acc((s * q, *k, len), lambda, (1, s * q), f, (1, *k), out, (1, s * q));
            }
        }
    }

    /// `A_j = Λ Φ_A(x_j)` (`S×Q`).
    #[cfg(test)]
    fn constraint(&self, lambda: &DMatrix<f64>, j: usize) -> DMatrix<f64> {
        let s = lambda.nrows();
        let mut a = DMatrix::zeros(s, self.q());
        self.fill_constraints(lambda.as_slice(), s, j..j + 1, a.as_mut_slice());
        a
    }
}

/// One sample's local quantities (module docs) in buffers reused from sample to sample: with
/// `C = (AAᵀ)⁺ = F Fᵀ` and `B = Fᵀ A` (so `P = A⁺A = BᵀB`), `v = B u`, `f = ‖v‖² = uᵀPu`,
/// `w = C A u = F v` and `z = (I − P) u = u − Bᵀ v`. `F = L⁻ᵀ` from the Cholesky factor
/// `AAᵀ = L Lᵀ`; where `AAᵀ` is near singular (a pivot below [`PIVOT`] of its largest diagonal
/// entry, where rounding in `AAᵀ` would show) `F = U Σ⁻¹` from the SVD `A = U Σ Vᵀ`, singular
/// values below `linalg::PINV_RTOL · σ_max` treated as zero (as `linalg::null_space_projection`
/// does). For `S = 1`, `F = 1/‖a‖`, `B = aᵀ/‖a‖` and the residual is `a aᵀu/‖a‖²`.
struct Local {
    s: usize,
    q: usize,
    /// `AAᵀ`, then `L` (lower), `S×S` column-major.
    gram: Vec<f64>,
    /// `F`, `S×S` column-major.
    fac: Vec<f64>,
    /// `B = FᵀA`, `S×Q` column-major.
    b: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    z: Vec<f64>,
    f: f64,
}

impl Local {
    fn new(s: usize, q: usize) -> Self {
        Local {
            s,
            q,
            gram: vec![0.0; s * s],
            fac: vec![0.0; s * s],
            b: vec![0.0; s * q],
            v: vec![0.0; s],
            w: vec![0.0; s],
            z: vec![0.0; q],
            f: 0.0,
        }
    }

    /// Evaluates everything at `A` (`S×Q` column-major) and the action `u`.
    fn eval(&mut self, a: &[f64], u: &[f64]) {
        let (s, q) = (self.s, self.q);
        if s == 1 {
            return self.eval_row(a, u);
        }
        for r in 0..s {
            for c in 0..=r {
                let g: f64 = (0..q).map(|i| a[i * s + r] * a[i * s + c]).sum();
                self.gram[c * s + r] = g;
                self.gram[r * s + c] = g;
            }
        }
        if !self.cholesky_factor() {
            self.svd_factor(a);
        }
        let (fac, b) = (&self.fac, &mut self.b);
        for i in 0..q {
            for m in 0..s {
                b[i * s + m] = (0..s).map(|r| fac[m * s + r] * a[i * s + r]).sum();
            }
        }
        for m in 0..s {
            self.v[m] = (0..q).map(|i| b[i * s + m] * u[i]).sum();
        }
        self.f = self.v.iter().map(|v| v * v).sum();
        for r in 0..s {
            self.w[r] = (0..s).map(|m| fac[m * s + r] * self.v[m]).sum();
        }
        for i in 0..q {
            let pu: f64 = (0..s).map(|m| b[i * s + m] * self.v[m]).sum();
            self.z[i] = u[i] - pu;
        }
    }

    /// [`Local::eval`] for `S = 1`: `F = 1/‖a‖`, `B = aᵀ/‖a‖`, `f = (aᵀu)²/‖a‖²`.
    fn eval_row(&mut self, a: &[f64], u: &[f64]) {
        let g: f64 = a.iter().map(|v| v * v).sum();
        let inv = if g > f64::MIN_POSITIVE { 1.0 / g.sqrt() } else { 0.0 };
        self.fac[0] = inv;
        let mut v = 0.0;
        for ((b, &x), &ui) in self.b.iter_mut().zip(a).zip(u) {
            *b = x * inv;
            v += *b * ui;
        }
        self.v[0] = v;
        self.w[0] = inv * v;
        self.f = v * v;
        for ((z, &b), &ui) in self.z.iter_mut().zip(&self.b).zip(u) {
            *z = ui - b * v;
        }
    }

    /// `F = L⁻ᵀ` (upper triangular) from `AAᵀ = L Lᵀ`; false when a pivot is below [`PIVOT`] of
    /// the largest diagonal entry (or not positive).
    fn cholesky_factor(&mut self) -> bool {
        let s = self.s;
        let g = &mut self.gram;
        let max = (0..s).map(|r| g[r * s + r]).fold(0.0, f64::max);
        for c in 0..s {
            let d = g[c * s + c] - (0..c).map(|k| g[k * s + c] * g[k * s + c]).sum::<f64>();
            if !(d > PIVOT * max) || !(max > f64::MIN_POSITIVE) {
                return false;
            }
            let l = d.sqrt();
            g[c * s + c] = l;
            for r in c + 1..s {
                let v = g[c * s + r] - (0..c).map(|k| g[k * s + r] * g[k * s + c]).sum::<f64>();
                g[c * s + r] = v / l;
            }
        }
        // Columns of L⁻¹ by forward substitution; F = (L⁻¹)ᵀ, so F[r, m] = L⁻¹[m, r].
        self.fac.iter_mut().for_each(|v| *v = 0.0);
        for col in 0..s {
            for r in col..s {
                let mut v = if r == col { 1.0 } else { 0.0 };
                for k in col..r {
                    v -= g[k * s + r] * self.fac[k * s + col];
                }
                // fac[m·S + r] holds F[r, m] = L⁻¹[m, r]: here L⁻¹[r, col] → F[col, r].
                self.fac[r * s + col] = v / g[r * s + r];
            }
        }
        true
    }

    /// `F = U Σ⁻¹` from the SVD `A = U Σ Vᵀ` (`S×Q`, column-major `a`), singular values below
    /// `linalg::PINV_RTOL · σ_max` dropped.
    fn svd_factor(&mut self, a: &[f64]) {
        let s = self.s;
        let svd = crate::linalg::svd(&DMatrix::from_column_slice(s, self.q, a), true, false);
        let Some(nalgebra::linalg::SVD { u: Some(u), singular_values, .. }) = svd else {
            // `A` not finite: a NaN objective, which `refine` never accepts as a step
            self.fac.iter_mut().for_each(|v| *v = f64::NAN);
            return;
        };
        let tol = (crate::linalg::PINV_RTOL * singular_values.max()).max(f64::MIN_POSITIVE);
        self.fac.iter_mut().for_each(|v| *v = 0.0);
        for (m, &sv) in singular_values.iter().enumerate() {
            if sv > tol {
                for r in 0..s {
                    self.fac[m * s + r] = u[(r, m)] / sv;
                }
            }
        }
    }

    /// `(I − P)_{i,i2} = δ_{i,i2} − Σ_m B_{m,i} B_{m,i2}`.
    fn ip(&self, i: usize, i2: usize) -> f64 {
        let s = self.s;
        let d = if i == i2 { 1.0 } else { 0.0 };
        d - (0..s).map(|m| self.b[i * s + m] * self.b[i2 * s + m]).sum::<f64>()
    }

    /// `C_{r,r2} = Σ_m F_{r,m} F_{r2,m}`.
    fn c(&self, r: usize, r2: usize) -> f64 {
        let s = self.s;
        (0..s).map(|m| self.fac[m * s + r] * self.fac[m * s + r2]).sum()
    }
}

/// `C += A B` for column-major slices with explicit strides (`m×k` times `k×n`), by
/// `matrixmultiply`.
#[allow(clippy::too_many_arguments)]
fn gemm_acc(
    (m, k, n): (usize, usize, usize),
    a: &[f64],
    (rsa, csa): (usize, usize),
    b: &[f64],
    (rsb, csb): (usize, usize),
    c: &mut [f64],
    (rsc, csc): (usize, usize),
) {
    if m == 0 || k == 0 || n == 0 {
        return;
    }
    assert!((m - 1) * rsa + (k - 1) * csa < a.len());
    assert!((k - 1) * rsb + (n - 1) * csb < b.len());
    assert!((m - 1) * rsc + (n - 1) * csc < c.len());
    // SAFETY: the asserts keep every index the strides reach inside the slices; `c` is borrowed
    // mutably, so it cannot alias `a` or `b`.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            1.0,
            c.as_mut_ptr(),
            rsc as isize,
            csc as isize,
        );
    }
}

/// The residual `r = A⁺A u` of one sample and its Jacobian with respect to `A` (`Q×(S·Q)`,
/// column `s·Q + i` the derivative by `A_{si}`): `∂r/∂A_{si} = (I − P)_{:,i} w_s + (A⁺)_{:,s} z_i`
/// (module docs), `A⁺ = Aᵀ C`.
pub fn residual_jacobian(a: &DMatrix<f64>, u: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let (s, q) = a.shape();
    let mut l = Local::new(s, q);
    l.eval(a.as_slice(), u);
    let c = DMatrix::from_fn(s, s, |r, r2| l.c(r, r2));
    let apinv = a.transpose() * c;
    let r = DVector::from_fn(q, |i, _| u[i] - l.z[i]);
    let j = DMatrix::from_fn(q, s * q, |row, col| {
        let (ss, i) = (col / q, col % q);
        l.ip(row, i) * l.w[ss] + apinv[(row, ss)] * l.z[i]
    });
    (r, j)
}

/// `f(Λ) = Σ_n ‖A_n⁺A_n u_n‖²` over the samples `idx` of `data` (the NPOE numerator).
pub fn projection_objective(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>, lambda: &DMatrix<f64>) -> f64 {
    objective(&Features::new(data, idx, map), lambda)
}

/// `‖A_n⁺A_n u_n‖²` of every sample `idx` of `data`, in order (the terms of
/// [`projection_objective`]).
pub fn sample_errors(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>, lambda: &DMatrix<f64>) -> Vec<f64> {
    feature_errors(&Features::new(data, idx, map), lambda)
}

/// [`sample_errors`] on features already evaluated.
pub(crate) fn feature_errors(feat: &Features, lambda: &DMatrix<f64>) -> Vec<f64> {
    let mut out = vec![0.0; feat.len()];
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, part)| errors_into(feat, lambda, c * CHUNK, part));
    out
}

/// `uᵀPu = ‖B u‖²` ([`Local`]) of the samples `start…` into `out`, `A` formed [`SLAB`] samples
/// at a time.
fn errors_into(feat: &Features, lambda: &DMatrix<f64>, start: usize, out: &mut [f64]) {
    let (s, q) = (lambda.nrows(), feat.q());
    let mut l = Local::new(s, q);
    let mut a = vec![0.0; SLAB * s * q];
    for (c, part) in out.chunks_mut(SLAB).enumerate() {
        let from = start + c * SLAB;
        feat.fill_constraints(lambda.as_slice(), s, from..from + part.len(), &mut a);
        for ((o, j), aj) in part.iter_mut().zip(from..).zip(a.chunks(s * q)) {
            l.eval(aj, feat.u(j));
            *o = l.f;
        }
    }
}

pub(crate) fn objective(feat: &Features, lambda: &DMatrix<f64>) -> f64 {
    let n = feat.len();
    let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut e = vec![0.0; ((c + 1) * CHUNK).min(n) - c * CHUNK];
            errors_into(feat, lambda, c * CHUNK, &mut e);
            e.iter().sum()
        })
        .collect();
    parts.iter().sum()
}

/// `f`, the gradient `∇(½f)` (`S×T`) and the Gauss–Newton matrix (`ST×ST`, parameters ordered
/// `s·T + k` as `Λ_{sk}`) at `Λ`.
///
/// Every sample's local quantities are computed once into slabs of [`SLAB`] samples, whose
/// contributions to the matrix are one product each: for `Φ_A` given densely,
/// `H += V Vᵀ` with `V = [w ⊗ Φ(I−P) | F_{:,m} ⊗ Φz]` (`ST × (Q+S)` per sample); for RBF
/// features, the blocks `H[(s,k,i),(s',k',i')] = Σ_n φ_k φ_k' G_n[(s,i),(s',i')]` as the
/// weighted Gram products `Σ_n G_n[a,b] φ_n φ_nᵀ`, one for each `a ≤ b` of the `SQ×SQ` matrix
/// `G_n = wwᵀ⊗(I−P) + C⊗zzᵀ`, stacked into one product `Ψ Φᵀ`.
pub(crate) fn gauss_newton(feat: &Features, lambda: &DMatrix<f64>) -> (f64, DMatrix<f64>, DMatrix<f64>) {
    let n = feat.len();
    let (s, t, q) = (lambda.nrows(), feat.t(), feat.q());
    let np = s * t;
    let lam = lambda.as_slice();
    let parts: Vec<(f64, Vec<f64>, Vec<f64>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let range = c * CHUNK..((c + 1) * CHUNK).min(n);
            let mut l = Local::new(s, q);
            let mut abuf = vec![0.0; SLAB * s * q];
            let mut f = 0.0;
            // ∇(½f) column-major S×T.
            let mut g = vec![0.0; s * t];
            let h = match feat {
                Features::Dense { phi, .. } => {
                    let width = q + s;
                    let mut h = vec![0.0; np * np];
                    let mut v = vec![0.0; np * SLAB * width];
                    let (mut y, mut e, mut mb) = (vec![0.0; t], vec![0.0; t * q], vec![0.0; t * s]);
                    for slab in range.clone().step_by(SLAB) {
                        let end = (slab + SLAB).min(range.end);
                        feat.fill_constraints(lam, s, slab..end, &mut abuf);
                        for ((jj, j), aj) in (slab..end).enumerate().zip(abuf.chunks(s * q)) {
                            l.eval(aj, feat.u(j));
                            f += l.f;
                            let m = &phi[j * t * q..(j + 1) * t * q];
                            // y = Φ z, Φ B ᵀ (T×S), E = Φ(I−P) = Φ − (ΦBᵀ)B.
                            for k in 0..t {
                                y[k] = (0..q).map(|i| m[i * t + k] * l.z[i]).sum();
                                for mm in 0..s {
                                    mb[mm * t + k] = (0..q).map(|i| m[i * t + k] * l.b[i * s + mm]).sum();
                                }
                            }
                            for i in 0..q {
                                for k in 0..t {
                                    e[i * t + k] =
                                        m[i * t + k] - (0..s).map(|mm| mb[mm * t + k] * l.b[i * s + mm]).sum::<f64>();
                                }
                            }
                            for k in 0..t {
                                for r in 0..s {
                                    g[k * s + r] += l.w[r] * y[k];
                                }
                            }
                            let block = &mut v[jj * np * width..(jj + 1) * np * width];
                            for (col, dst) in block.chunks_mut(np).enumerate() {
                                for r in 0..s {
                                    let (sc, src) = if col < q {
                                        (l.w[r], &e[col * t..(col + 1) * t])
                                    } else {
                                        (l.fac[(col - q) * s + r], &y[..])
                                    };
                                    for (d, &x) in dst[r * t..(r + 1) * t].iter_mut().zip(src) {
                                        *d = sc * x;
                                    }
                                }
                            }
                        }
                        let cols = (end - slab) * width;
                        gemm_acc((np, cols, np), &v, (1, np), &v, (np, 1), &mut h, (1, np));
                    }
                    h
                }
                Features::Rbf { k, phi, .. } => {
                    let k = *k;
                    let sq = s * q;
                    let pairs: Vec<(usize, usize)> = (0..sq).flat_map(|a| (a..sq).map(move |b| (a, b))).collect();
                    let rows = pairs.len() * k;
                    // Ψ (pairs·K × slab): column j is φ_n scaled by each G_n[a,b].
                    let mut psi = vec![0.0; rows * SLAB];
                    let mut gn = vec![0.0; pairs.len()];
                    let mut m = vec![0.0; rows * k];
                    for slab in range.clone().step_by(SLAB) {
                        let end = (slab + SLAB).min(range.end);
                        feat.fill_constraints(lam, s, slab..end, &mut abuf);
                        for ((jj, j), aj) in (slab..end).enumerate().zip(abuf.chunks(s * q)) {
                            l.eval(aj, feat.u(j));
                            f += l.f;
                            let ph = &phi[j * k..(j + 1) * k];
                            for (kk, &fk) in ph.iter().enumerate() {
                                for i in 0..q {
                                    for r in 0..s {
                                        g[(kk * q + i) * s + r] += fk * l.w[r] * l.z[i];
                                    }
                                }
                            }
                            for (p, &(a, b)) in pairs.iter().enumerate() {
                                let (r, i, r2, i2) = (a / q, a % q, b / q, b % q);
                                gn[p] = l.w[r] * l.w[r2] * l.ip(i, i2) + l.c(r, r2) * l.z[i] * l.z[i2];
                            }
                            for (dst, &w) in psi[jj * rows..(jj + 1) * rows].chunks_mut(k).zip(&gn) {
                                for (d, &x) in dst.iter_mut().zip(ph) {
                                    *d = w * x;
                                }
                            }
                        }
                        let len = end - slab;
                        let ph = &phi[slab * k..end * k];
                        gemm_acc((rows, len, k), &psi, (1, rows), ph, (k, 1), &mut m, (1, rows));
                    }
                    // H[(r,k1,i),(r2,k2,i2)] = M_{(a,b)}[k1,k2], a = rQ+i ≤ b = r2Q+i2 (both
                    // orders: M is symmetric in k1, k2).
                    let mut h = vec![0.0; np * np];
                    for (p, &(a, b)) in pairs.iter().enumerate() {
                        let (r, i, r2, i2) = (a / q, a % q, b / q, b % q);
                        for k1 in 0..k {
                            for k2 in 0..k {
                                let val = m[k2 * rows + p * k + k1];
                                let row = r * t + k1 * q + i;
                                let col = r2 * t + k2 * q + i2;
                                h[col * np + row] = val;
                                h[row * np + col] = val;
                            }
                        }
                    }
                    h
                }
            };
            (f, g, h)
        })
        .collect();
    let mut f = 0.0;
    let mut g = DMatrix::zeros(s, t);
    let mut h = DMatrix::zeros(np, np);
    for (pf, pg, ph) in parts {
        f += pf;
        g += DMatrix::from_column_slice(s, t, &pg);
        h += DMatrix::from_column_slice(np, np, &ph);
    }
    (f, g, h)
}

/// `Λ ← (Λ M Λᵀ)^{-1/2} Λ`: rows orthonormal in the metric `M` (`None`: `ΛΛᵀ = I`). Leaves the
/// row space, hence every projection, unchanged; `None` when `Λ` has lost rank.
pub fn normalise_rows(lambda: &DMatrix<f64>, metric: Option<&DMatrix<f64>>) -> Option<DMatrix<f64>> {
    let g = match metric {
        Some(m) => lambda * m * lambda.transpose(),
        None => lambda * lambda.transpose(),
    };
    let e = crate::linalg::symmetric_eigen(&g)?;
    let max = e.eigenvalues.iter().copied().fold(0.0, f64::max);
    if !(max > 0.0) || e.eigenvalues.iter().any(|&v| !(v > 1e-14 * max)) {
        return None;
    }
    let isq = e.eigenvalues.map(|v| 1.0 / v.sqrt());
    Some(&e.eigenvectors * DMatrix::from_diagonal(&isq) * e.eigenvectors.transpose() * lambda)
}

/// Minimises `f(Λ)` (module docs) from `start` by Levenberg–Marquardt over the samples `idx` of
/// `data` with features `map`; rows are kept normalised in `metric` (`None`: orthonormal,
/// `ΛΛᵀ = I`; RBF features: `M = mean Φ_A Φ_Aᵀ`). The objective never rises; data fitted exactly
/// (`f ≤ 1e-24 · Σ‖u‖²`) are returned as given.
pub fn refine(
    data: &Dataset,
    idx: &[usize],
    map: &FeatureMap<'_>,
    start: &DMatrix<f64>,
    metric: Option<&DMatrix<f64>>,
    options: &RefineOptions,
) -> Result<Refinement> {
    let feat = Features::new(data, idx, map);
    if start.ncols() != feat.t() {
        return Err(Error::Shape(format!("Λ has {} columns but Φ_A has T = {} rows", start.ncols(), feat.t())));
    }
    refine_features(&feat, start, metric, options)
}

pub(crate) fn refine_features(
    feat: &Features,
    start: &DMatrix<f64>,
    metric: Option<&DMatrix<f64>>,
    options: &RefineOptions,
) -> Result<Refinement> {
    let n = feat.len().max(1) as f64;
    let scale: f64 = (0..feat.len()).map(|j| feat.u(j).iter().map(|v| v * v).sum::<f64>()).sum();
    let mut lambda = start.clone();
    let f0 = objective(feat, &lambda);
    let mut f = f0;
    let mut iterations = 0;
    let (s, t) = lambda.shape();
    let mut mu = 1e-3;
    if f0.is_finite() && f0 > 1e-24 * scale && s > 0 {
        'outer: for _ in 0..options.max_iterations {
            let (_, g, h) = gauss_newton(feat, &lambda);
            let gv = DVector::from_iterator(
                s * t,
                (0..s).flat_map(|ss| (0..t).map(move |k| (ss, k))).map(|(ss, k)| g[(ss, k)]),
            );
            let mean_diag = h.diagonal().mean().max(f64::MIN_POSITIVE);
            loop {
                let mut a = h.clone();
                for d in 0..s * t {
                    a[(d, d)] += mu * (h[(d, d)] + 1e-6 * mean_diag);
                }
                let Some(chol) = a.cholesky() else {
                    mu *= 10.0;
                    if mu > 1e12 {
                        break 'outer;
                    }
                    continue;
                };
                let step = chol.solve(&(-&gv));
                // The decrease of f the Gauss–Newton model predicts for the step; damping only
                // shrinks it, so once it is at the rounding level of f no step can be told to
                // lower f (the start is at the minimum, e.g. the constant model's closed form).
                let predicted = -2.0 * gv.dot(&step) - step.dot(&(&h * &step));
                if !(predicted > ROUNDING * f) {
                    break 'outer;
                }
                let trial = DMatrix::from_fn(s, t, |ss, k| lambda[(ss, k)] + step[ss * t + k]);
                let accepted = normalise_rows(&trial, metric).and_then(|cand| {
                    let fc = objective(feat, &cand);
                    (fc.is_finite() && fc < f).then_some((cand, fc))
                });
                match accepted {
                    Some((cand, fc)) => {
                        let gain = f - fc;
                        lambda = cand;
                        f = fc;
                        iterations += 1;
                        mu = (mu / 3.0).max(1e-12);
                        if gain <= options.tolerance * f {
                            break 'outer;
                        }
                        break;
                    }
                    None => {
                        mu *= 4.0;
                        if mu > 1e12 {
                            break 'outer;
                        }
                    }
                }
            }
        }
    }
    Ok(Refinement { lambda, objectives: Objectives { closed_form: f0 / n, refined: f / n, iterations, cv: None } })
}

/// The `folds` contiguous blocks of `n` positions (in sample order: recordings are time series,
/// so random folds would leak neighbouring samples).
pub fn blocks(n: usize, folds: usize) -> Vec<std::ops::Range<usize>> {
    (0..folds).map(|f| f * n / folds..(f + 1) * n / folds).collect()
}

/// The positions of `0..n` outside `block`.
pub(crate) fn outside(n: usize, block: &std::ops::Range<usize>) -> Vec<usize> {
    (0..block.start).chain(block.end..n).collect()
}

/// The limits of a refinement on a training block: the options', no looser than
/// [`CV_REFINE`].
pub(crate) fn cv_limits(r: &RefineOptions) -> RefineOptions {
    RefineOptions {
        max_iterations: r.max_iterations.min(CV_REFINE.max_iterations),
        tolerance: r.tolerance.max(CV_REFINE.tolerance),
    }
}

/// Limits of the refinement on a training block: at most 10 iterations, stopping when a step
/// gains less than `1e-4` of the objective.
pub const CV_REFINE: RefineOptions = RefineOptions { max_iterations: 10, tolerance: 1e-4 };

/// A start for one cross-validation fold: `Λ̃` of the closed form on the training block and the
/// metric its rows are normalised in (`None`: `ΛΛᵀ = I`).
pub(crate) type FoldStart<'a> = dyn Fn(usize) -> Result<(DMatrix<f64>, Option<DMatrix<f64>>)> + Sync + 'a;

/// Held-out errors `‖A_n⁺A_n u_n‖²` of every sample (blocks in order) of the closed form fitted
/// on the other blocks (`start(f)` for block `f`), and, with `refine`, of its refinement on them
/// (at the [`cv_limits`]).
pub(crate) fn cv_errors(
    feat: &Features,
    parts: &[std::ops::Range<usize>],
    start: &FoldStart<'_>,
    refine: Option<&RefineOptions>,
) -> Result<(Vec<f64>, Option<Vec<f64>>)> {
    let n = feat.len();
    let per: Vec<(Vec<f64>, Option<Vec<f64>>)> = parts
        .par_iter()
        .enumerate()
        .map(|(f, block)| -> Result<_> {
            let (lambda, metric) = start(f)?;
            let test = feat.rows(&block.clone().collect::<Vec<_>>());
            let closed = feature_errors(&test, &lambda);
            let refined = match refine {
                Some(r) => {
                    let train = feat.rows(&outside(n, block));
                    let l = refine_features(&train, &lambda, metric.as_ref(), &cv_limits(r))?.lambda;
                    Some(feature_errors(&test, &l))
                }
                None => None,
            };
            Ok((closed, refined))
        })
        .collect::<Result<_>>()?;
    let closed = per.iter().flat_map(|p| p.0.iter().copied()).collect();
    let refined = refine.map(|_| per.iter().flat_map(|p| p.1.iter().flatten().copied()).collect());
    Ok((closed, refined))
}

/// Refines `start` on all of `feat` only when the refinement lowers the held-out error of a
/// blocked cross-validation (`parts`, `fold_start` as in [`cv_errors`]); otherwise returns `start`
/// with zero iterations. The objectives record both held-out errors (normalised by `denom`).
pub(crate) fn refine_by_cv(
    feat: &Features,
    start: &DMatrix<f64>,
    metric: Option<&DMatrix<f64>>,
    parts: &[std::ops::Range<usize>],
    fold_start: &FoldStart<'_>,
    options: &RefineOptions,
    denom: f64,
) -> Result<Refinement> {
    let (closed, refined) = cv_errors(feat, parts, fold_start, Some(options))?;
    let cv = (closed.iter().sum::<f64>() / denom, refined.unwrap_or_default().iter().sum::<f64>() / denom);
    keep_if(feat, start, metric, options, cv)
}

/// Refines `start` on `feat` when `cv.1 < cv.0` (the held-out errors of the refinement and the
/// closed form); otherwise returns `start` unchanged, its objective twice and zero iterations.
pub(crate) fn keep_if(
    feat: &Features,
    start: &DMatrix<f64>,
    metric: Option<&DMatrix<f64>>,
    options: &RefineOptions,
    cv: (f64, f64),
) -> Result<Refinement> {
    let mut r = if cv.1 < cv.0 {
        refine_features(feat, start, metric, options)?
    } else {
        let f = objective(feat, start) / feat.len().max(1) as f64;
        Refinement {
            lambda: start.clone(),
            objectives: Objectives { closed_form: f, refined: f, iterations: 0, cv: None },
        }
    };
    r.objectives.cv = Some(cv);
    Ok(r)
}

/// Blocks of the cross-validation that decides whether a refinement is kept.
pub const CV_FOLDS: usize = 5;

/// The closed form on the training samples (data indices) of one fold: `Λ̃` and its metric.
pub(crate) type FoldFit<'a> = dyn Fn(&[usize]) -> Result<(DMatrix<f64>, Option<DMatrix<f64>>)> + Sync + 'a;

/// [`refine`], kept only when it lowers the held-out error: the samples `idx` (in data order)
/// are cut into [`CV_FOLDS`] contiguous blocks, each predicted by `fold_fit` on the others with
/// and without refinement ([`refine_by_cv`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn refine_checked(
    data: &Dataset,
    idx: &[usize],
    map: &FeatureMap<'_>,
    start: &DMatrix<f64>,
    metric: Option<&DMatrix<f64>>,
    options: &RefineOptions,
    fold_fit: &FoldFit<'_>,
) -> Result<Refinement> {
    let feat = Features::new(data, idx, map);
    let (n, q) = (idx.len(), data.q);
    let parts = blocks(n, CV_FOLDS.min(n / (2 * q).max(1)).max(2));
    let fold_start = |f: usize| {
        let train: Vec<usize> = outside(n, &parts[f]).into_iter().map(|j| idx[j]).collect();
        fold_fit(&train)
    };
    let u: Vec<f64> = idx.iter().flat_map(|&i| data.u(i).iter().copied()).collect();
    let denom = n as f64 * crate::metrics::policy_variance(&u, q).max(f64::MIN_POSITIVE);
    refine_by_cv(&feat, start, metric, &parts, &fold_start, options, denom)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::Rbf;

    fn random(r: usize, c: usize, seed: u64) -> DMatrix<f64> {
        use rand::Rng;
        let mut rng = crate::rng::stream(seed, &[]);
        DMatrix::from_fn(r, c, |_, _| rng.random::<f64>() * 2.0 - 1.0)
    }

    fn pu(a: &DMatrix<f64>, u: &[f64]) -> DVector<f64> {
        let p = DMatrix::identity(a.ncols(), a.ncols()) - crate::linalg::null_space_projection(a);
        p * DVector::from_column_slice(u)
    }

    #[test]
    fn residual_jacobian_matches_finite_differences() {
        for (s, q, seed) in [(1, 3, 1), (2, 5, 2), (3, 7, 3)] {
            let a = random(s, q, seed);
            let u: Vec<f64> = random(q, 1, seed + 10).iter().copied().collect();
            let (r, j) = residual_jacobian(&a, &u);
            assert!((&r - pu(&a, &u)).norm() < 1e-12);
            let h = 1e-6;
            for ss in 0..s {
                for i in 0..q {
                    let mut ap = a.clone();
                    ap[(ss, i)] += h;
                    let mut am = a.clone();
                    am[(ss, i)] -= h;
                    let fd = (pu(&ap, &u) - pu(&am, &u)) / (2.0 * h);
                    let err = (fd - j.column(ss * q + i)).norm();
                    assert!(err < 1e-7, "S={s} Q={q} ({ss},{i}): {err}");
                }
            }
            // S = 1: the residual norm is |aᵀu|/‖a‖.
            if s == 1 {
                let au: f64 = a.row(0).iter().zip(&u).map(|(x, y)| x * y).sum();
                assert!((r.norm() - au.abs() / a.norm()).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn local_quantities_match_the_projection_also_where_aat_is_singular() {
        // Full rank (Cholesky factor), S = 1 (closed form), and rank 2 of 3 rows (eigen factor).
        let full = random(3, 6, 80);
        let mut deficient = random(3, 6, 81);
        for c in 0..6 {
            deficient[(2, c)] = deficient[(0, c)] - 2.0 * deficient[(1, c)];
        }
        for a in [full.clone(), random(1, 6, 82), deficient] {
            let u: Vec<f64> = random(6, 1, 83).iter().copied().collect();
            let (s, q) = a.shape();
            let mut l = Local::new(s, q);
            l.eval(a.as_slice(), &u);
            let pu = pu(&a, &u);
            assert!((l.f - pu.norm_squared()).abs() < 1e-12, "f {} vs {}", l.f, pu.norm_squared());
            for i in 0..q {
                assert!((l.z[i] - (u[i] - pu[i])).abs() < 1e-12);
                for i2 in 0..q {
                    let p = DMatrix::identity(q, q) - crate::linalg::null_space_projection(&a);
                    let want = if i == i2 { 1.0 } else { 0.0 } - p[(i, i2)];
                    assert!((l.ip(i, i2) - want).abs() < 1e-12);
                }
            }
        }
        // C = F Fᵀ = (AAᵀ)⁻¹ where AAᵀ is invertible.
        let mut l = Local::new(3, 6);
        l.eval(full.as_slice(), &[1.0; 6]);
        let c = DMatrix::from_fn(3, 3, |r, r2| l.c(r, r2));
        let inv = (&full * full.transpose()).try_inverse().unwrap();
        assert!((c - &inv).norm() < 1e-12 * inv.norm());
    }

    /// Samples with random `Φ_A` (T×Q) or RBF features, and random actions.
    fn dense_and_rbf(n: usize) -> (Dataset, Rbf) {
        let (p, q, t) = (2, 4, 5);
        let x: Vec<f64> = random(n * p, 1, 20).iter().copied().collect();
        let u: Vec<f64> = random(n * q, 1, 21).iter().copied().collect();
        let mut d = Dataset::from_states_actions(p, q, x.clone(), u).unwrap();
        d.phi_a = Some((t, random(n * t * q, 1, 22).iter().copied().collect()));
        let rbf = Rbf::fit(&x, p, 3, 0).unwrap();
        (d, rbf)
    }

    #[test]
    fn gradient_and_gauss_newton_match_finite_differences() {
        let (data, rbf) = dense_and_rbf(60);
        let idx: Vec<usize> = (0..data.len()).collect();
        for map in [FeatureMap::Data { t: 5 }, FeatureMap::Rbf(&rbf)] {
            let feat = Features::new(&data, &idx, &map);
            let t = feat.t();
            let s = 2;
            let lambda = random(s, t, 30);
            let (f, g, h) = gauss_newton(&feat, &lambda);
            assert!((f - objective(&feat, &lambda)).abs() < 1e-10 * f);
            let eps = 1e-6;
            // ∇(½f) against central differences of f.
            for ss in 0..s {
                for k in 0..t {
                    let mut lp = lambda.clone();
                    lp[(ss, k)] += eps;
                    let mut lm = lambda.clone();
                    lm[(ss, k)] -= eps;
                    let fd = (objective(&feat, &lp) - objective(&feat, &lm)) / (4.0 * eps);
                    assert!((fd - g[(ss, k)]).abs() < 1e-6 * (1.0 + g.abs().max()), "{fd} vs {}", g[(ss, k)]);
                }
            }
            // Gauss–Newton matrix = Σ JᵀJ with J the finite-difference Jacobian of the stacked residuals.
            let n = feat.len();
            let q = feat.q();
            let stacked = |l: &DMatrix<f64>| {
                DVector::from_iterator(
                    n * q,
                    (0..n).flat_map(|j| pu(&feat.constraint(l, j), feat.u(j)).iter().copied().collect::<Vec<_>>()),
                )
            };
            let mut jac = DMatrix::zeros(n * q, s * t);
            for ss in 0..s {
                for k in 0..t {
                    let mut lp = lambda.clone();
                    lp[(ss, k)] += eps;
                    let mut lm = lambda.clone();
                    lm[(ss, k)] -= eps;
                    jac.set_column(ss * t + k, &((stacked(&lp) - stacked(&lm)) / (2.0 * eps)));
                }
            }
            let want = jac.transpose() * &jac;
            let err = (&h - &want).norm() / want.norm();
            assert!(err < 1e-6, "{}: Gauss–Newton matrix off by {err}", map.spec());
        }
    }

    #[test]
    fn kronecker_path_equals_the_dense_one() {
        let (data, rbf) = dense_and_rbf(40);
        let idx: Vec<usize> = (0..data.len()).collect();
        let feat = Features::new(&data, &idx, &FeatureMap::Rbf(&rbf));
        let dense = feat.densified();
        let lambda = random(2, feat.t(), 40);
        let (f1, g1, h1) = gauss_newton(&feat, &lambda);
        let (f2, g2, h2) = gauss_newton(&dense, &lambda);
        assert!((f1 - f2).abs() < 1e-12 * f1);
        assert!((&g1 - &g2).norm() < 1e-12 * (1.0 + f1));
        assert!((&h1 - &h2).norm() < 1e-12 * h2.norm());
    }

    #[test]
    fn refinement_lowers_the_objective_and_keeps_rows_orthonormal() {
        // Actions in the null space of a true Λ (2×5) under random Φ_A, plus 10 % noise.
        let (mut data, _) = dense_and_rbf(300);
        let (t, q) = (5, data.q);
        let truth = normalise_rows(&random(2, t, 51), None).unwrap();
        let noise = random(data.len() * q, 1, 52);
        for i in 0..data.len() {
            let phi = DMatrix::from_row_slice(t, q, &data.phi_a.as_ref().unwrap().1[i * t * q..(i + 1) * t * q]);
            let n = crate::linalg::null_space_projection(&(&truth * phi));
            let u = n * DVector::from_column_slice(data.u(i));
            for c in 0..q {
                data.u[i * q + c] = u[c] + 0.1 * noise[i * q + c];
            }
        }
        let idx: Vec<usize> = (0..data.len()).collect();
        let map = FeatureMap::Data { t };
        let start = normalise_rows(&(&truth + random(2, t, 53) * 0.3), None).unwrap();
        let r = refine(&data, &idx, &map, &start, None, &RefineOptions::default()).unwrap();
        assert!(r.objectives.refined < r.objectives.closed_form);
        assert!((&r.lambda * r.lambda.transpose() - DMatrix::identity(2, 2)).norm() < 1e-12);
        let f = projection_objective(&data, &idx, &map, &r.lambda) / data.len() as f64;
        assert!((f - r.objectives.refined).abs() < 1e-12 * f);
        // At the minimum the gradient vanishes (relative to its size at the start), and the
        // row space is near the truth's.
        let feat = Features::new(&data, &idx, &map);
        let g0 = gauss_newton(&feat, &start).1.norm();
        let g1 = gauss_newton(&feat, &r.lambda).1.norm();
        assert!(g1 < 1e-4 * g0, "gradient {g0} → {g1}, {:?}", r.objectives);
        let off = (&r.lambda.transpose() * &r.lambda - truth.transpose() * &truth).norm();
        assert!(off < 0.1, "row space off the truth's by {off}");
    }

    #[test]
    fn refinement_is_kept_only_when_it_lowers_the_held_out_error() {
        let (data, _) = dense_and_rbf(80);
        let idx: Vec<usize> = (0..data.len()).collect();
        let feat = Features::new(&data, &idx, &FeatureMap::Data { t: 5 });
        let start = normalise_rows(&random(2, 5, 70), None).unwrap();
        let o = RefineOptions::default();
        let kept = keep_if(&feat, &start, None, &o, (1.0, 0.5)).unwrap();
        assert!(kept.objectives.iterations > 0 && kept.objectives.refined < kept.objectives.closed_form);
        let not = keep_if(&feat, &start, None, &o, (0.5, 0.5)).unwrap();
        assert_eq!(not.lambda, start);
        assert_eq!((not.objectives.iterations, not.objectives.cv), (0, Some((0.5, 0.5))));
        assert!((not.objectives.refined - objective(&feat, &start) / 80.0).abs() < 1e-15);
        // Through the cross-validation: the decision follows the held-out errors it records.
        let fit = |train: &[usize]| {
            let d = crate::constraint::scatter::group_scatter(&data, train, &FeatureMap::Data { t: 5 });
            let (rows, _) = crate::constraint::scatter::smallest_rows(&d, 2);
            Ok((DMatrix::from_fn(2, 5, |s, k| rows[s][k]), None))
        };
        let r = refine_checked(&data, &idx, &FeatureMap::Data { t: 5 }, &start, None, &o, &fit).unwrap();
        let (cf, rf) = r.objectives.cv.unwrap();
        assert_eq!(r.objectives.iterations > 0, rf < cf, "{:?}", r.objectives);
    }

    #[test]
    fn exact_fits_are_returned_unchanged() {
        let (mut data, _) = dense_and_rbf(50);
        let (t, q) = (5, data.q);
        let truth = normalise_rows(&random(2, t, 61), None).unwrap();
        for i in 0..data.len() {
            let phi = DMatrix::from_row_slice(t, q, &data.phi_a.as_ref().unwrap().1[i * t * q..(i + 1) * t * q]);
            let u = crate::linalg::null_space_projection(&(&truth * phi)) * DVector::from_column_slice(data.u(i));
            data.u[i * q..(i + 1) * q].copy_from_slice(u.as_slice());
        }
        let idx: Vec<usize> = (0..data.len()).collect();
        let r = refine(&data, &idx, &FeatureMap::Data { t }, &truth, None, &RefineOptions::default()).unwrap();
        assert_eq!(r.lambda, truth);
        assert_eq!(r.objectives.iterations, 0);
        assert!(r.objectives.refined < 1e-28);
    }
}
