//! The three weighted least-squares objectives of a local model (docs/methods.md §4.2) and their normal
//! equations.
//!
//! All three are quadratic in `b = vec(B)` (row by row, `B ∈ R^{Q×(P+1)}`) with the same
//! structure: `E(b) = Σ_n w_n ‖r̃_n − M_n b‖²` where the Hessian and gradient are
//!
//! ```text
//! H = Σ_n w_n (S_n ⊗ x̄_n x̄_nᵀ),     g = Σ_n w_n (r_n ⊗ x̄_n)
//! ```
//!
//! with a per-sample `Q×Q` matrix `S_n` and vector `r_n`:
//!
//! | method | `S_n` | `r_n` | thesis |
//! |---|---|---|---|
//! | LWCC | `û ûᵀ` | `‖u‖ û = u` | (2.14)–(2.17) |
//! | LWCP | `ÑᵀÑ` (`= Ñ` for a projection) | `Ñᵀ u` | (3.11) |
//! | DPL  | `I` | `u` | (2.8) |
//!
//! (With column-major `vec` the LWCP Hessian reads `Σ w (x̄x̄ᵀ ⊗ Ñ)`, as docs/methods.md §4.2 writes it.) The
//! Kronecker form is accumulated as one matrix product of the `w S_n` entries (upper triangle,
//! `Q(Q+1)/2`) with the `x̄x̄ᵀ` entries (`(P+1)(P+2)/2`) over the model's samples: 1 540 multiply–adds
//! per sample for Q = 7, P = 9, against 9 940 for rank-`Q−S` updates `(Z ⊗ x̄)(Z ⊗ x̄)ᵀ`
//! with `Ñ = ZZᵀ`, and no factorisation of `Ñ`.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The policy-learning objective (default LWCP).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Constraint-consistent learning, minimising the inconsistency (thesis eq. 2.14).
    Lwcc,
    /// Constrained policy learning with the learnt (or true) projections (thesis eq. 3.11).
    #[default]
    Lwcp,
    /// Direct policy learning, regressing the observed actions (thesis eq. 2.8).
    Dpl,
}

impl std::str::FromStr for Method {
    type Err = Error;
    /// [`Method::parse`].
    fn from_str(s: &str) -> Result<Self> {
        Method::parse(s)
    }
}

impl Method {
    /// The names [`Method::parse`] accepts.
    pub const NAMES: [&'static str; 3] = ["lwcc", "lwcp", "dpl"];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Lwcc => "lwcc",
            Method::Lwcp => "lwcp",
            Method::Dpl => "dpl",
        }
    }

    /// Parses `lwcc`, `lwcp` or `dpl`.
    pub fn parse(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "lwcc" => Ok(Method::Lwcc),
            "lwcp" => Ok(Method::Lwcp),
            "dpl" => Ok(Method::Dpl),
            other => {
                Err(Error::Invalid(format!("unknown policy-learning method '{other}' (expected lwcc, lwcp or dpl)")))
            }
        }
    }
}

/// Per-sample terms `S_n` (upper triangle, row by row) and `r_n` of the normal equations.
#[derive(Debug, Clone)]
pub(crate) struct SampleTerms {
    /// Action dimension `Q`.
    pub q: usize,
    /// `N × Q(Q+1)/2`.
    pub s: Vec<f64>,
    /// `N × Q`.
    pub r: Vec<f64>,
    /// Samples that carry information (LWCC skips zero actions).
    pub active: Vec<bool>,
}

/// Number of entries of the upper triangle of a `k×k` matrix.
pub(crate) fn tri(k: usize) -> usize {
    k * (k + 1) / 2
}

/// The upper triangle of `x xᵀ`, row by row, into `out` (`tri(x.len())` entries).
pub(crate) fn upper_outer(x: &[f64], out: &mut [f64]) {
    let mut rest = out;
    for (a, &xa) in x.iter().enumerate() {
        let (row, tail) = rest.split_at_mut(x.len() - a);
        row.iter_mut().zip(&x[a..]).for_each(|(o, &xb)| *o = xa * xb);
        rest = tail;
    }
}

/// Index of `(i, j)`, `i ≤ j`, in the row-by-row upper triangle of a `k×k` matrix.
fn tri_index(k: usize, i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * k - i * (i + 1) / 2 + j
}

impl SampleTerms {
    /// Terms of every sample. `u` is `N×Q`; `projections` the `Ñ_n` (LWCP only); a sample with
    /// `‖u‖ ≤ zero_tol` carries no direction and is inactive for LWCC.
    pub fn new(
        method: Method,
        q: usize,
        u: &[f64],
        projections: Option<&[DMatrix<f64>]>,
        zero_tol: f64,
    ) -> Result<Self> {
        if method == Method::Lwcp && projections.is_none() {
            return Err(Error::Invalid(
                "LWCP needs the projection Ñ of every sample (a constraint model or the true N)".into(),
            ));
        }
        let n = u.len() / q;
        let t = tri(q);
        let mut s = vec![0.0; n * t];
        let mut r = vec![0.0; n * q];
        let mut active = vec![true; n];
        let mut full = vec![0.0; q * q];
        for i in 0..n {
            let ri = &mut r[i * q..(i + 1) * q];
            if !sample_terms(method, &u[i * q..(i + 1) * q], projections.map(|p| &p[i]), zero_tol, &mut full, ri) {
                active[i] = false;
                ri.fill(0.0);
                continue;
            }
            // the upper triangle, row by row
            let si = &mut s[i * t..(i + 1) * t];
            let mut k = 0;
            for a in 0..q {
                for b in a..q {
                    si[k] = full[a * q + b];
                    k += 1;
                }
            }
        }
        Ok(SampleTerms { q, s, r, active })
    }
}

/// One sample's `S_n` (`Q×Q`, row-major) and `r_n` of the table above, written into `s` and `r`;
/// `false` for a sample LWCC skips (`‖u‖ ≤ zero_tol`: no direction). Without a projection LWCP
/// gets DPL's terms; [`SampleTerms::new`] asks for the projections first.
pub(crate) fn sample_terms(
    method: Method,
    u: &[f64],
    projection: Option<&DMatrix<f64>>,
    zero_tol: f64,
    s: &mut [f64],
    r: &mut [f64],
) -> bool {
    let q = u.len();
    match (method, projection) {
        (Method::Lwcp, Some(nm)) => {
            // S = ÑᵀÑ, r = Ñᵀu as inner products of Ñ's columns (contiguous: column-major);
            // entry (b, a) sums the same products in the same order as (a, b), so it is mirrored
            let cols = nm.as_slice();
            for a in 0..q {
                let ca = &cols[a * q..(a + 1) * q];
                for b in a..q {
                    let v: f64 = ca.iter().zip(&cols[b * q..(b + 1) * q]).map(|(x, y)| x * y).sum();
                    s[a * q + b] = v;
                    s[b * q + a] = v;
                }
                r[a] = ca.iter().zip(u).map(|(x, y)| x * y).sum();
            }
            true
        }
        (Method::Lwcc, _) => {
            let n2: f64 = u.iter().map(|v| v * v).sum();
            if n2.sqrt() <= zero_tol {
                return false;
            }
            for a in 0..q {
                for b in 0..q {
                    s[a * q + b] = u[a] * u[b] / n2;
                }
            }
            r.copy_from_slice(u);
            true
        }
        _ => {
            s.fill(0.0);
            for a in 0..q {
                s[a * q + a] = 1.0;
            }
            r.copy_from_slice(u);
            true
        }
    }
}

/// How each model's normal equations `H b = g` are solved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Minimum-norm solution by eigen-decomposition, eigenvalues below `rtol · λ_max` dropped.
    Pinv {
        /// Relative eigenvalue cut-off.
        rtol: f64,
    },
    /// Cholesky solve of `(H + λ · tr(H)/dim · I) b = g`: a ridge relative to the mean
    /// eigenvalue, about 20 times faster than the eigen-decomposition for Q(P+1) = 70.
    Ridge {
        /// Relative ridge `λ`.
        lambda: f64,
    },
}

impl Solver {
    /// Checks the parameter.
    pub fn validate(&self) -> Result<()> {
        let (name, v) = match *self {
            Solver::Pinv { rtol } => ("pseudo-inverse cut-off", rtol),
            Solver::Ridge { lambda } => ("ridge", lambda),
        };
        if !(0.0..1.0).contains(&v) {
            return Err(Error::Invalid(format!("the {name} must lie in [0, 1), got {v}")));
        }
        Ok(())
    }

    /// Solves `H b = g` (`H` symmetric positive semi-definite).
    pub(crate) fn solve(&self, h: DMatrix<f64>, g: &DVector<f64>) -> DVector<f64> {
        match *self {
            Solver::Pinv { rtol } => pinv_solve(h, g, rtol),
            Solver::Ridge { lambda } => {
                let dim = g.len();
                let scale = h.trace() / dim as f64;
                if !(scale > 0.0) {
                    return DVector::zeros(dim);
                }
                let mut hr = h.clone();
                for e in 0..dim {
                    hr[(e, e)] += lambda * scale;
                }
                match crate::linalg::cholesky_solve(hr, g) {
                    Some(b) => b,
                    None => pinv_solve(h, g, lambda.max(1e-12)),
                }
            }
        }
    }
}

/// Samples per slab of one model's assembly: a slab's `w S_n` and `x̃x̃ᵀ` columns (83 × 256
/// doubles for Table 3.3) stay in cache, so the cost stays linear in the length of the list.
const SLAB: usize = 256;

/// Fits one local model centred at `c` from its `(sample, weight)` list: assembles the normal
/// equations in coordinates centred at `c`, `x̃ = (x − c, 1)` (better conditioned, and a
/// regularised or minimum-norm solution then means "smallest slopes and offset at the centre"),
/// solves them with `solver`, and returns `B` (`Q×(P+1)` row-major) in the uncentred convention
/// `π_m(x) = B x̄` of thesis eq. (2.18). The Kronecker blocks `Σ w S^{ab} x̃_i x̃_j` are one
/// matrix product per slab of [`SLAB`] samples.
pub(crate) fn fit_local_model(
    c: &[f64],
    list: &[(u32, f64)],
    x: &[f64],
    terms: &SampleTerms,
    solver: &Solver,
) -> Vec<f64> {
    let mut sums = LocalSums::zeros(c.len(), terms.q);
    sums.accumulate(c, list, x, terms);
    sums.solve(c, solver)
}

/// One local model's normal equations in coordinates centred at its centre `c`, as Kronecker
/// blocks (see `fit_local_model`): sums over its samples, so the sums of two chunks of the data
/// add up to those of both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalSums {
    /// `hs(e, f) = Σ w S^{ab} x̃_i x̃_j` (`Q(Q+1)/2 × (P+1)(P+2)/2`, row-major).
    pub hs: Vec<f64>,
    /// `gm(a, i) = Σ w r^a x̃_i` (`Q × (P+1)`, row-major).
    pub gm: Vec<f64>,
}

impl LocalSums {
    /// Zero sums for states of dimension `p` and actions of dimension `q`.
    pub fn zeros(p: usize, q: usize) -> Self {
        LocalSums { hs: vec![0.0; tri(q) * tri(p + 1)], gm: vec![0.0; q * (p + 1)] }
    }

    /// Adds `other`'s sums.
    pub fn add(&mut self, other: &LocalSums) {
        self.hs.iter_mut().zip(&other.hs).for_each(|(a, b)| *a += b);
        self.gm.iter_mut().zip(&other.gm).for_each(|(a, b)| *a += b);
    }

    /// Solves the normal equations with `solver`: `B` (`Q×(P+1)` row-major) in the uncentred
    /// convention `π_m(x) = B x̄` of thesis eq. (2.18).
    pub fn solve(&self, c: &[f64], solver: &Solver) -> Vec<f64> {
        let (q, d) = (self.gm.len() / (c.len() + 1), c.len() + 1);
        let nx = tri(d);
        solve_centred(c, q, |e, f| self.hs[e * nx + f], |i, a| self.gm[i * d + a], solver)
    }

    /// Adds the samples of the model centred at `c`, its `(sample, weight)` list.
    pub(crate) fn accumulate(&mut self, c: &[f64], list: &[(u32, f64)], x: &[f64], terms: &SampleTerms) {
        let p = c.len();
        let q = terms.q;
        let d = p + 1;
        let (nt, nx) = (tri(q), tri(d));
        let width = SLAB.min(list.len()).max(1);
        // one column per sample (column-major `nt × width` and `nx × width`)
        let mut cm = vec![0.0; nt * width];
        let mut am = vec![0.0; nx * width];
        // `hs` is `nt × nx` row-major, `gm` is `q × d` row-major
        let (hs, gm) = (&mut self.hs, &mut self.gm);
        let mut xt = vec![1.0; d];
        for slab in list.chunks(SLAB) {
            let columns = cm.chunks_exact_mut(nt).zip(am.chunks_exact_mut(nx));
            for ((cc, ac), &(n, w)) in columns.zip(slab) {
                let n = n as usize;
                for ((t, &xv), &cv) in xt.iter_mut().zip(&x[n * p..(n + 1) * p]).zip(c) {
                    *t = xv - cv;
                }
                upper_outer(&xt, ac);
                for (dst, &sv) in cc.iter_mut().zip(&terms.s[n * nt..(n + 1) * nt]) {
                    *dst = w * sv;
                }
                for (row, &rv) in gm.chunks_exact_mut(d).zip(&terms.r[n * q..(n + 1) * q]) {
                    let wr = w * rv;
                    row.iter_mut().zip(&xt).for_each(|(g, xi)| *g += wr * xi);
                }
            }
            // hs += cm · amᵀ over the slab's samples
            // SAFETY: cm holds nt × k (column stride nt), am holds nx × k read as its transpose
            // k × nx (row stride nx), hs holds nt × nx row-major; all in bounds for k ≤ width.
            unsafe {
                matrixmultiply::dgemm(
                    nt,
                    slab.len(),
                    nx,
                    1.0,
                    cm.as_ptr(),
                    1,
                    nt as isize,
                    am.as_ptr(),
                    nx as isize,
                    1,
                    1.0,
                    hs.as_mut_ptr(),
                    nx as isize,
                    1,
                );
            }
        }
    }
}

/// Solves one model's normal equations from their Kronecker blocks in coordinates centred at `c`:
/// `hs(e, f) = Σ w S^{ab} x̃_i x̃_j` for the `e`-th pair `a ≤ b` and the `f`-th pair `i ≤ j`, and
/// `gm(a, i) = Σ w r^a x̃_i`; returns `B` (`Q×(P+1)` row-major) in the uncentred convention
/// `π_m(x) = B x̄` of thesis eq. (2.18).
pub(crate) fn solve_centred(
    c: &[f64],
    q: usize,
    hs: impl Fn(usize, usize) -> f64,
    gm: impl Fn(usize, usize) -> f64,
    solver: &Solver,
) -> Vec<f64> {
    let p = c.len();
    let d = p + 1;
    let dim = q * d;
    let mut h = DMatrix::<f64>::zeros(dim, dim);
    for i in 0..q {
        for j in 0..q {
            let sij = tri_index(q, i, j);
            for a in 0..d {
                for b in 0..d {
                    h[(i * d + a, j * d + b)] = hs(sij, tri_index(d, a, b));
                }
            }
        }
    }
    let g = DVector::from_fn(dim, |e, _| gm(e / d, e % d));
    let bc = solver.solve(h, &g);
    // back to x̄ = (x, 1): B_x = B'_x, bias = b'_0 − B'_x c
    let mut out = vec![0.0; q * d];
    for i in 0..q {
        let row = &bc.as_slice()[i * d..(i + 1) * d];
        out[i * d..i * d + p].copy_from_slice(&row[..p]);
        out[i * d + p] = row[p] - (0..p).map(|a| row[a] * c[a]).sum::<f64>();
    }
    out
}

/// Minimum-norm solution of `H b = g` for symmetric positive semi-definite `H`, dropping
/// eigenvalues below `rtol · λ_max` (all of them when `H = 0`).
pub(crate) fn pinv_solve(h: DMatrix<f64>, g: &DVector<f64>, rtol: f64) -> DVector<f64> {
    let dim = g.len();
    let eig = SymmetricEigen::new(h);
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, &l| m.max(l));
    let mut b = DVector::zeros(dim);
    if lmax <= 0.0 {
        return b;
    }
    let tol = rtol * lmax;
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > tol {
            let v = eig.eigenvectors.column(k);
            b.axpy(v.dot(g) / l, &v, 1.0);
        }
    }
    b
}

/// Checks the per-sample projections LWCP needs (`Q×Q`, finite, one per sample).
pub(crate) fn check_projections(
    method: Method,
    n: usize,
    q: usize,
    projections: Option<&[DMatrix<f64>]>,
) -> Result<Option<&[DMatrix<f64>]>> {
    match (method, projections) {
        (Method::Lwcp, None) => {
            Err(Error::Invalid("LWCP needs the projection Ñ of every sample (a constraint model or the true N)".into()))
        }
        (Method::Lwcp, Some(pr)) => {
            if pr.len() != n {
                return Err(Error::Shape(format!("{} projections for {n} samples", pr.len())));
            }
            for (i, m) in pr.iter().enumerate() {
                if m.shape() != (q, q) {
                    return Err(Error::Shape(format!(
                        "projection {i} is {}×{} but actions have Q = {q}",
                        m.nrows(),
                        m.ncols()
                    )));
                }
                if m.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NonFinite(format!("projection {i} holds NaN or infinite values")));
                }
            }
            Ok(Some(pr))
        }
        _ => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hessian and gradient built directly from `M_n` (`r̃ − M b` residuals) for LWCP.
    #[test]
    fn lwcp_normal_equations_match_their_definition() {
        // random-ish data, one model, compare the fitted B with the solution of the directly
        // assembled normal equations Σ w M_nᵀ M_n b = Σ w M_nᵀ u_n, M_n = Ñ_n (I ⊗ x̄ᵀ)
        let (p, q) = (2usize, 3usize);
        let d = p + 1;
        let mut x = Vec::new();
        let mut u = Vec::new();
        let mut proj = Vec::new();
        let mut list = Vec::new();
        for n in 0..12 {
            let t = n as f64;
            x.extend_from_slice(&[(0.3 * t).sin(), (0.7 * t).cos()]);
            let a = DMatrix::from_row_slice(1, q, &[(0.5 * t).cos(), (1.1 * t).sin(), 0.4]);
            let nm = crate::linalg::null_space_projection(&a);
            let ui = &nm * DVector::from_vec(vec![t.sin(), 1.0 + t.cos(), -0.5 * t]);
            u.extend_from_slice(ui.as_slice());
            proj.push(nm);
            list.push((n as u32, 0.2 + 0.05 * t));
        }
        let terms = SampleTerms::new(Method::Lwcp, q, &u, Some(&proj), 0.0).unwrap();
        let c = [0.1, -0.2];
        let b = fit_local_model(&c, &list, &x, &terms, &Solver::Pinv { rtol: 1e-12 });
        let br = fit_local_model(&c, &list, &x, &terms, &Solver::Ridge { lambda: 1e-12 });
        let dim = q * d;
        let mut h = DMatrix::<f64>::zeros(dim, dim);
        let mut g = DVector::<f64>::zeros(dim);
        for &(n, w) in &list {
            let n = n as usize;
            let mut m = DMatrix::<f64>::zeros(q, dim);
            for i in 0..q {
                for j in 0..q {
                    for a in 0..d {
                        let xa = if a < p { x[n * p + a] } else { 1.0 };
                        m[(i, j * d + a)] = proj[n][(i, j)] * xa;
                    }
                }
            }
            h += w * m.transpose() * &m;
            g += w * m.transpose() * DVector::from_column_slice(&u[n * q..(n + 1) * q]);
        }
        let direct = pinv_solve(h.clone(), &g, 1e-12);
        // same objective value and same gradient condition (solutions may differ only in H's null space)
        let bv = DVector::from_vec(b);
        assert!((&h * &bv - &g).norm() < 1e-9 * g.norm().max(1.0), "normal equations not satisfied");
        assert!((&h * &direct - &g).norm() < 1e-9 * g.norm().max(1.0));
        let brv = DVector::from_vec(br);
        assert!((&h * &brv - &g).norm() < 1e-6 * g.norm().max(1.0), "ridge solution off");
    }

    #[test]
    fn lwcc_terms_skip_zero_actions() {
        let t = SampleTerms::new(Method::Lwcc, 2, &[3.0, 4.0, 0.0, 0.0], None, 1e-12).unwrap();
        assert_eq!(t.active, vec![true, false]);
        assert!((t.s[0] - 0.36).abs() < 1e-15 && (t.s[1] - 0.48).abs() < 1e-15 && (t.s[2] - 0.64).abs() < 1e-15);
        assert!(SampleTerms::new(Method::Lwcp, 2, &[1.0, 0.0], None, 0.0).is_err());
        assert!(Method::parse("LWCP").is_ok() && Method::parse("ccl").is_err());
    }
}
