//! Small dense linear-algebra helpers shared by every module: pseudo-inverses and projections,
//! and the guarded iterative decompositions ([`svd`], [`symmetric_eigen`]) every module calls
//! instead of nalgebra's own.

use nalgebra::linalg::{SymmetricEigen, SVD};
use nalgebra::{DMatrix, DVector, Dyn};

/// Relative singular-value cut-off used by [`pinv`] and [`null_space_projection`].
pub const PINV_RTOL: f64 = 1e-10;

/// QR sweeps per dimension after which [`svd`] and [`symmetric_eigen`] give up (both converge in
/// a few sweeps per value; nalgebra's own loop never gives up, and spins forever on NaN).
const MAX_SWEEPS_PER_DIM: usize = 1000;

/// The SVD `A = U Σ Vᵀ`, singular values descending, that never hangs and never panics: `None`
/// when `A` is empty or holds NaN or infinite entries (where nalgebra's iteration never ends or
/// its sort panics on "Singular value was NaN"), when the iteration does not converge, or when
/// `Σ` overflows. nalgebra scales `A` by its largest entry, so every finite `A` is safe inside.
pub fn svd(a: &DMatrix<f64>, u: bool, v: bool) -> Option<SVD<f64, Dyn, Dyn>> {
    if a.is_empty() || a.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let sweeps = MAX_SWEEPS_PER_DIM * a.nrows().max(a.ncols());
    let mut svd = SVD::try_new_unordered(a.clone(), u, v, 5.0 * f64::EPSILON, sweeps)?;
    if svd.singular_values.iter().any(|s| !s.is_finite()) {
        return None;
    }
    svd.sort_by_singular_values();
    Some(svd)
}

/// Singular values of `A`, descending; `None` as for [`svd`].
pub fn singular_values(a: &DMatrix<f64>) -> Option<DVector<f64>> {
    svd(a, false, false).map(|s| s.singular_values)
}

/// Eigen-decomposition of the symmetric `M` (its lower triangle read), in nalgebra's order, that
/// never hangs: `None` when `M` is empty, not square or not finite, when the iteration does not
/// converge, or when an eigenvalue overflows.
pub fn symmetric_eigen(m: &DMatrix<f64>) -> Option<SymmetricEigen<f64, Dyn>> {
    if m.is_empty() || !m.is_square() || m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let e = SymmetricEigen::try_new(m.clone(), f64::EPSILON, MAX_SWEEPS_PER_DIM * m.nrows())?;
    e.eigenvalues.iter().all(|v| v.is_finite()).then_some(e)
}

/// Moore–Penrose pseudo-inverse `A⁺` by SVD, singular values below `rtol·σ_max` treated as zero;
/// all NaN when `A` is not finite (or its SVD fails, [`svd`]), for the caller's finite check.
pub fn pinv(a: &DMatrix<f64>, rtol: f64) -> DMatrix<f64> {
    let (r, c) = a.shape();
    if r == 0 || c == 0 {
        return DMatrix::zeros(c, r);
    }
    let Some(SVD { u: Some(u), v_t: Some(vt), singular_values }) = svd(a, true, true) else {
        return DMatrix::from_element(c, r, f64::NAN);
    };
    let tol = (rtol * singular_values.max()).max(f64::MIN_POSITIVE);
    let mut out = DMatrix::zeros(c, r);
    for (k, &s) in singular_values.iter().enumerate() {
        if s > tol {
            // out += v_k u_kᵀ / s
            out += (vt.row(k).transpose() * u.column(k).transpose()) / s;
        }
    }
    out
}

/// Null-space projection `N = I − A⁺A` (thesis eq. 2.3), computed from an orthonormal basis of
/// the row space of `A` so that the result is exactly symmetric and idempotent to rounding; all
/// NaN when `A` is not finite ([`svd`]).
pub fn null_space_projection(a: &DMatrix<f64>) -> DMatrix<f64> {
    let q = a.ncols();
    let mut n = DMatrix::identity(q, q);
    if a.nrows() == 0 || q == 0 {
        return n;
    }
    let Some(SVD { v_t: Some(vt), singular_values, .. }) = svd(a, false, true) else {
        return DMatrix::from_element(q, q, f64::NAN);
    };
    let tol = (PINV_RTOL * singular_values.max()).max(f64::MIN_POSITIVE);
    for (k, &s) in singular_values.iter().enumerate() {
        if s > tol {
            let v = vt.row(k).transpose();
            n -= &v * v.transpose();
        }
    }
    // Symmetrise away rounding.
    let nt = n.transpose();
    (n + nt) * 0.5
}

/// Largest condition estimate `‖L‖_F ‖L⁻¹‖_F` [`RowBasis`] accepts. It bounds `cond₂(A)` from
/// above, so below it every singular value clears [`PINV_RTOL`] and the SVD's `A⁺` is the
/// full-row-rank one, `Aᵀ(AAᵀ)⁻¹`.
pub const ROW_BASIS_MAX_COND: f64 = 1e8;

/// A full-row-rank `A` (S×Q) factored as `A = L E` by Gram–Schmidt (reorthogonalised by DGKS): `E` has
/// orthonormal rows spanning `A`'s row space, `L` is lower triangular with a positive diagonal.
/// Then `A⁺ = Aᵀ(AAᵀ)⁻¹ = Eᵀ L⁻¹` and `N = I − A⁺A = I − EᵀE` (thesis eq. 2.3): the projections
/// of a step for `O(S²Q)` work and no SVD.
#[derive(Debug, Clone)]
pub struct RowBasis {
    /// `Eᵀ` (Q×S): column `k` is the `k`-th orthonormal basis vector.
    et: DMatrix<f64>,
    /// `L⁻¹` (S×S, lower triangular).
    l_inv: DMatrix<f64>,
    /// Scratch: `L` row-major, then one pass's inner products (S² + S).
    scratch: Vec<f64>,
}

/// Classical Gram–Schmidt with reorthogonalisation where it is needed, over the `s` columns of
/// length `q` in `cols` (in place, column `k` orthogonalised against the columns before it): `L`
/// (row-major, `s × s`) gets the coefficients, `inv_diag` the reciprocals of its diagonal, `c` is
/// scratch. A second pass runs only when the first shrank the column below `1/√2` of its norm
/// (the DGKS criterion, Daniel, Gragg, Kaufman & Stewart 1976): otherwise one pass is already
/// orthogonal to rounding. `false` when a column lies in the span of those before it (or is not
/// finite).
fn gram_schmidt(cols: &mut [f64], l: &mut [f64], c: &mut [f64], inv_diag: &mut [f64], s: usize, q: usize) -> bool {
    let norm2 = |w: &[f64]| w.iter().map(|v| v * v).sum::<f64>();
    for k in 0..s {
        let (done, rest) = cols.split_at_mut(k * q);
        let w = &mut rest[..q];
        let lk = &mut l[k * s..k * s + k];
        let c = &mut c[..k];
        let mut w2 = norm2(w);
        for _ in 0..2 {
            if k == 0 {
                break;
            }
            // a pass's k inner products are independent of each other
            for (cj, e) in c.iter_mut().zip(done.chunks_exact(q)) {
                *cj = e.iter().zip(w.iter()).map(|(x, y)| x * y).sum();
            }
            for ((cj, e), lkj) in c.iter().zip(done.chunks_exact(q)).zip(lk.iter_mut()) {
                w.iter_mut().zip(e).for_each(|(wi, ei)| *wi -= cj * ei);
                *lkj += cj;
            }
            let before = w2;
            w2 = norm2(w);
            if w2 > 0.5 * before {
                break;
            }
        }
        let r = w2.sqrt();
        if !(r.is_finite() && r > 0.0) {
            return false;
        }
        l[k * s + k] = r;
        // one division per column, not one per entry
        inv_diag[k] = 1.0 / r;
        w.iter_mut().for_each(|v| *v *= inv_diag[k]);
    }
    true
}

impl RowBasis {
    /// The factorisation of `a`, or `None` when `a` is empty in rows, holds a non-finite entry,
    /// or is nearly rank deficient (`‖L‖_F ‖L⁻¹‖_F >` [`ROW_BASIS_MAX_COND`]): the SVD decides
    /// the rank then.
    pub fn new(a: &DMatrix<f64>) -> Option<Self> {
        let mut r = RowBasis::empty();
        r.factor(a).then_some(r)
    }

    /// A basis of no rows, to [`RowBasis::factor`] into.
    pub fn empty() -> Self {
        RowBasis { et: DMatrix::zeros(0, 0), l_inv: DMatrix::zeros(0, 0), scratch: Vec::new() }
    }

    /// [`RowBasis::new`] in place, reusing this basis' storage (a rollout's substeps): `false`
    /// where `new` gives `None`, and the basis is then not to be used.
    pub fn factor(&mut self, a: &DMatrix<f64>) -> bool {
        let (s, q) = a.shape();
        if s == 0 || s > q {
            return false;
        }
        // Column k of Eᵀ starts as row k of A and is orthogonalised in place against the columns
        // before it, a second time where the first pass cancelled much of it ("twice is enough"
        // for orthogonality to rounding, Giraud et al. 2005).
        if self.et.shape() != (q, s) {
            self.et = DMatrix::zeros(q, s);
        }
        a.transpose_to(&mut self.et);
        let cols = self.et.as_mut_slice();
        self.scratch.clear();
        self.scratch.resize(s * s + 2 * s, 0.0);
        let (l, rest) = self.scratch.split_at_mut(s * s);
        let (c, inv_diag) = rest.split_at_mut(s);
        if !gram_schmidt(cols, l, c, inv_diag, s, q) {
            return false;
        }
        // Forward substitution for L⁻¹, column by column.
        if self.l_inv.shape() != (s, s) {
            self.l_inv = DMatrix::zeros(s, s);
        }
        let l_inv = self.l_inv.as_mut_slice();
        l_inv.fill(0.0);
        for c in 0..s {
            l_inv[c * s + c] = inv_diag[c];
            for i in c + 1..s {
                let mut v = 0.0;
                for j in c..i {
                    v -= l[i * s + j] * l_inv[c * s + j];
                }
                l_inv[c * s + i] = v * inv_diag[i];
            }
        }
        // ‖L‖_F² ‖L⁻¹‖_F² against the squared bound: no square roots
        let cond2 = l.iter().map(|v| v * v).sum::<f64>() * l_inv.iter().map(|v| v * v).sum::<f64>();
        cond2.is_finite() && cond2 <= ROW_BASIS_MAX_COND * ROW_BASIS_MAX_COND
    }

    /// The constrained action `A⁺b + N v = v + Eᵀ(L⁻¹b − E v)` (thesis eq. 2.3) without forming
    /// `A⁺` or `N`.
    pub fn constrained(&self, b: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let mut u = DVector::zeros(v.len());
        self.constrained_into(b, v, &mut u, &mut DVector::zeros(b.len()));
        u
    }

    /// [`RowBasis::constrained`] written over `u` (Q), with `c` (S) as scratch: the same numbers,
    /// no allocation.
    pub fn constrained_into(&self, b: &DVector<f64>, v: &DVector<f64>, u: &mut DVector<f64>, c: &mut DVector<f64>) {
        if c.len() != self.l_inv.nrows() {
            *c = DVector::zeros(self.l_inv.nrows());
        }
        if u.len() != v.len() {
            *u = DVector::zeros(v.len());
        }
        c.gemv(1.0, &self.l_inv, b, 0.0);
        c.gemv_tr(-1.0, &self.et, v, 1.0);
        u.copy_from(v);
        u.gemv(1.0, &self.et, c, 1.0);
    }

    /// `A⁺ = Eᵀ L⁻¹` (Q×S).
    pub fn pinv(&self) -> DMatrix<f64> {
        &self.et * &self.l_inv
    }

    /// `N = I − EᵀE` (Q×Q), symmetric by construction.
    pub fn projection(&self) -> DMatrix<f64> {
        let q = self.et.nrows();
        let mut n = DMatrix::zeros(q, q);
        self.projection_into(&mut n);
        n
    }

    /// [`RowBasis::projection`] written over `n` (Q×Q). Entries `(i, j)` and `(j, i)` sum the same
    /// products in the same order, so `N` is exactly symmetric.
    pub fn projection_into(&self, n: &mut DMatrix<f64>) {
        let (q, s) = self.et.shape();
        if n.shape() != (q, q) {
            *n = DMatrix::zeros(q, q);
        }
        let e = self.et.as_slice();
        for j in 0..q {
            for i in 0..q {
                let mut v = if i == j { 1.0 } else { 0.0 };
                for k in 0..s {
                    v -= e[k * q + i] * e[k * q + j];
                }
                n[(i, j)] = v;
            }
        }
    }

    /// `A⁺b = Eᵀ(L⁻¹b)` written over `out` (Q), with `c` (S) as scratch.
    pub fn pinv_times_into(&self, b: &DVector<f64>, out: &mut DVector<f64>, c: &mut DVector<f64>) {
        if c.len() != self.l_inv.nrows() {
            *c = DVector::zeros(self.l_inv.nrows());
        }
        if out.len() != self.et.nrows() {
            *out = DVector::zeros(self.et.nrows());
        }
        c.gemv(1.0, &self.l_inv, b, 0.0);
        out.gemv(1.0, &self.et, c, 0.0);
    }
}

/// Damped least-squares inverse `Jᵀ(JJᵀ + λ²I)⁻¹` (docs/methods.md §2.2, wiping step 3).
pub fn damped_pinv(j: &DMatrix<f64>, lambda: f64) -> DMatrix<f64> {
    let jjt = j * j.transpose() + DMatrix::identity(j.nrows(), j.nrows()) * (lambda * lambda);
    match jjt.cholesky() {
        Some(c) => j.transpose() * c.inverse(),
        None => j.transpose() * pinv(&(j * j.transpose()), PINV_RTOL),
    }
}

/// Cross-product matrix `[v]_×`, so that `[v]_× w = v × w`.
pub fn skew(v: &nalgebra::Vector3<f64>) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Squared Euclidean norm of `a − b` for equal-length slices.
pub fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Squared distances between every row of `a` (`Na×P` row-major) and every row of `b` (`Nb×P`),
/// as an `Na×Nb` matrix, via `‖a‖² + ‖b‖² − 2aᵀb` so the bulk is one matrix product (clamped at 0).
/// The product reads `a` and `b` in place (no copies into matrices first), with the kernel and
/// summation order of nalgebra's own product, so the numbers are the same bit for bit.
pub fn pairwise_dist2(a: &[f64], b: &[f64], p: usize) -> DMatrix<f64> {
    let (na, nb) = (a.len() / p, b.len() / p);
    let mut d = if na > GEMM_MIN_DIM && nb > GEMM_MIN_DIM && p > GEMM_MIN_DIM {
        let mut d = DMatrix::<f64>::zeros(na, nb);
        // SAFETY: `a` holds na × p row-major (strides p, 1), `b` read as its transpose p × nb
        // (strides 1, p), `d` is na × nb column-major (strides 1, na); all in bounds.
        unsafe {
            matrixmultiply::dgemm(
                na,
                p,
                nb,
                1.0,
                a.as_ptr(),
                p as isize,
                1,
                b.as_ptr(),
                1,
                p as isize,
                0.0,
                d.as_mut_ptr(),
                1,
                na as isize,
            );
        }
        d
    } else {
        DMatrix::from_row_slice(na, p, a) * DMatrix::from_row_slice(nb, p, b).transpose()
    };
    let an: Vec<f64> = a.chunks_exact(p).map(|r| r.iter().map(|v| v * v).sum()).collect();
    let bn: Vec<f64> = b.chunks_exact(p).map(|r| r.iter().map(|v| v * v).sum()).collect();
    for j in 0..nb {
        for i in 0..na {
            let v = &mut d[(i, j)];
            *v = (an[i] + bn[j] - 2.0 * *v).max(0.0);
        }
    }
    d
}

/// nalgebra multiplies dynamic matrices with matrixmultiply when every dimension exceeds this
/// (and with its own loops otherwise); [`pairwise_dist2`] follows the same rule.
const GEMM_MIN_DIM: usize = 5;

/// Columns per panel of [`cholesky_solve`]: a panel is factored column by column, the rest of the
/// matrix is updated by one matrix product per block column. (16 was the fastest of 8 to 96 for
/// sizes 56 to 472 here: 1.3× nalgebra's unblocked factorisation and solve at 56, 2.6× at 203,
/// 4.2× at 472.)
const CHOLESKY_PANEL: usize = 16;

/// The solution of `H θ = g` for a symmetric positive definite `H` (lower triangle read) by the
/// Cholesky factorisation `H = L Lᵀ`, blocked: each panel of `CHOLESKY_PANEL` columns is
/// factored column by column (`l_jj = √(h_jj − Σ_k l_jk²)`, `l_ij = (h_ij − Σ_k l_ik l_jk) / l_jj`),
/// and the trailing lower triangle is updated by `H₂₂ ← H₂₂ − L₂₁ L₂₁ᵀ` as matrix products
/// (matrixmultiply), then `L y = g`, `Lᵀ θ = y` by nalgebra's triangular solves. `None` where a pivot is not positive (not
/// positive definite to rounding, or not finite), like nalgebra's `cholesky`.
pub fn cholesky_solve(mut h: DMatrix<f64>, g: &DVector<f64>) -> Option<DVector<f64>> {
    let n = h.nrows();
    if h.ncols() != n || g.len() != n {
        return None;
    }
    let a = h.as_mut_slice();
    for k0 in (0..n).step_by(CHOLESKY_PANEL) {
        let k1 = (k0 + CHOLESKY_PANEL).min(n);
        // the panel's columns k0..k1, rows j..n, from the columns before it within the panel
        for j in k0..k1 {
            let (before, rest) = a.split_at_mut(j * n);
            let col = &mut rest[j..n];
            for k in k0..j {
                let ck = &before[k * n + j..(k + 1) * n];
                let f = ck[0];
                col.iter_mut().zip(ck).for_each(|(x, &y)| *x -= f * y);
            }
            let d = col[0];
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let r = d.sqrt();
            col[0] = r;
            let inv = 1.0 / r;
            col[1..].iter_mut().for_each(|x| *x *= inv);
        }
        // H[i, j] −= Σ_{k in panel} L[i, k] L[j, k] for j ≥ k1, i ≥ j, one product per block column
        for j0 in (k1..n).step_by(CHOLESKY_PANEL) {
            let j1 = (j0 + CHOLESKY_PANEL).min(n);
            let (rows, cols, depth) = (n - j0, j1 - j0, k1 - k0);
            let ptr = a.as_mut_ptr();
            // SAFETY: column-major n×n storage of `a`; the left operand is L[j0..n, k0..k1]
            // (strides 1, n), the right one L[j0..j1, k0..k1]ᵀ (strides n, 1), the destination
            // H[j0..n, j0..j1] (strides 1, n): all in bounds, and the destination's columns
            // j0..j1 ≥ k1 do not overlap the operands' columns k0..k1.
            unsafe {
                matrixmultiply::dgemm(
                    rows,
                    depth,
                    cols,
                    -1.0,
                    ptr.add(k0 * n + j0),
                    1,
                    n as isize,
                    ptr.add(k0 * n + j0),
                    n as isize,
                    1,
                    1.0,
                    ptr.add(j0 * n + j0),
                    1,
                    n as isize,
                );
            }
        }
    }
    // L y = g, then Lᵀ θ = y: nalgebra's triangular solves, which read the lower triangle only
    // (the diagonal is positive, checked above)
    let mut x = g.clone();
    h.solve_lower_triangular_unchecked_mut(&mut x);
    h.tr_solve_lower_triangular_unchecked_mut(&mut x);
    Some(x)
}

/// Copies a slice into a column vector.
pub fn to_vector(s: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guarded_decompositions_refuse_what_would_hang_or_panic() {
        let mut a = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 0.5, -1.0, 0.25, 3.0]);
        let plain = a.clone().svd(true, true);
        let guarded = svd(&a, true, true).unwrap();
        assert_eq!(guarded.singular_values, plain.singular_values, "the same numbers as nalgebra's");
        assert_eq!(guarded.u, plain.u);
        // entries near f64::MAX: nalgebra scales them, the values stay finite and exact to rounding
        let big = &a * 1e300;
        let s = singular_values(&big).unwrap();
        assert!((s[0] / 1e300 - plain.singular_values[0]).abs() < 1e-12 * plain.singular_values[0]);
        for bad in [f64::NAN, f64::INFINITY] {
            a[(1, 2)] = bad;
            assert!(svd(&a, true, true).is_none());
            assert!(pinv(&a, PINV_RTOL).iter().all(|v| v.is_nan()));
            assert!(null_space_projection(&a).iter().all(|v| v.is_nan()));
            let m = DMatrix::from_row_slice(2, 2, &[1.0, bad, bad, 2.0]);
            assert!(symmetric_eigen(&m).is_none());
        }
        assert!(svd(&DMatrix::zeros(0, 3), false, false).is_none());
        assert!(symmetric_eigen(&DMatrix::zeros(2, 3)).is_none());
        // overflowing values: the largest singular value of a matrix of 1.5e308 entries is inf
        assert!(singular_values(&DMatrix::from_element(3, 3, 1.5e308)).is_none());
    }

    /// A symmetric positive definite matrix `BᵀB + εI` of size `n` with entries from a fixed
    /// sequence, and its condition spread by scaling rows of `B`.
    fn spd(n: usize, eps: f64) -> DMatrix<f64> {
        let b = DMatrix::from_fn(n + 3, n, |i, j| (((i * 7 + j * 13) % 17) as f64 - 8.0) * (1.0 + (i % 5) as f64));
        b.transpose() * b + DMatrix::identity(n, n) * eps
    }

    /// The blocked factorisation solves what nalgebra's Cholesky solves, to rounding, across
    /// panel boundaries; the upper triangle is not read; non-definite input is `None`.
    #[test]
    fn blocked_cholesky_solves_like_nalgebras() {
        for n in [1, 2, 5, 15, 16, 17, 47, 48, 49, 130, 301] {
            let h = spd(n, 1e-3 * n as f64);
            let g = DVector::from_fn(n, |i, _| ((i * 31) % 11) as f64 - 5.0);
            let want = h.clone().cholesky().expect("definite").solve(&g);
            let mut upper_garbage = h.clone();
            for j in 0..n {
                for i in 0..j {
                    upper_garbage[(i, j)] = f64::NAN;
                }
            }
            let got = cholesky_solve(upper_garbage, &g).expect("definite");
            let err = (&got - &want).norm() / want.norm();
            assert!(err < 1e-9, "n = {n}: relative difference {err:e}");
            // and it solves the system: residual at rounding of ‖H‖‖θ‖
            let res = (&h * &got - &g).norm() / (h.norm() * got.norm());
            assert!(res < 1e-13, "n = {n}: relative residual {res:e}");
        }
        let mut h = spd(60, 1.0);
        h[(50, 50)] = -1e6;
        assert!(cholesky_solve(h, &DVector::zeros(60)).is_none());
        assert!(cholesky_solve(DMatrix::zeros(3, 3), &DVector::zeros(3)).is_none());
        let mut h = spd(4, 1.0);
        h[(2, 1)] = f64::NAN;
        assert!(cholesky_solve(h, &DVector::zeros(4)).is_none());
        assert!(cholesky_solve(spd(3, 1.0), &DVector::zeros(4)).is_none());
    }

    /// The in-place product gives nalgebra's matrix product bit for bit, above and below
    /// nalgebra's own small-size rule.
    #[test]
    fn pairwise_distances_are_nalgebras_product_bit_for_bit() {
        for (na, nb, p) in [(8, 4096, 9), (3, 50, 9), (40, 70, 4), (7, 9, 6)] {
            let a: Vec<f64> = (0..na * p).map(|i| (0.37 * i as f64).sin()).collect();
            let b: Vec<f64> = (0..nb * p).map(|i| (0.11 * i as f64).cos() * 1.3).collect();
            let prod = DMatrix::from_row_slice(na, p, &a) * DMatrix::from_row_slice(nb, p, &b).transpose();
            let d = pairwise_dist2(&a, &b, p);
            for j in 0..nb {
                for i in 0..na {
                    let an: f64 = a[i * p..(i + 1) * p].iter().map(|v| v * v).sum();
                    let bn: f64 = b[j * p..(j + 1) * p].iter().map(|v| v * v).sum();
                    let want = (an + bn - 2.0 * prod[(i, j)]).max(0.0);
                    assert_eq!(d[(i, j)].to_bits(), want.to_bits(), "({na}, {nb}, {p}) at ({i}, {j})");
                    assert!((d[(i, j)] - dist2(&a[i * p..(i + 1) * p], &b[j * p..(j + 1) * p])).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn projection_is_symmetric_idempotent_and_annihilates_rows() {
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 2.0, 0.0, -1.0, 0.5, 0.0, 3.0, 1.0]);
        let n = null_space_projection(&a);
        assert!((&n - n.transpose()).norm() < 1e-14);
        assert!((&n * &n - &n).norm() < 1e-12);
        assert!((&a * &n).norm() < 1e-12);
        assert!((n.trace() - 2.0).abs() < 1e-12);
        let p = pinv(&a, PINV_RTOL);
        assert!((&a * &p * &a - &a).norm() < 1e-12);
        let n2 = DMatrix::identity(4, 4) - &p * &a;
        assert!((n2 - n).norm() < 1e-12);
    }

    #[test]
    fn pairwise_distances_match_direct_ones() {
        let a = [0.0, 1.0, 2.0, -1.0, 0.5, 3.0];
        let b = [1.0, 1.0, 4.0, 0.0];
        let d = pairwise_dist2(&a, &b, 2);
        for i in 0..3 {
            for j in 0..2 {
                assert!((d[(i, j)] - dist2(&a[2 * i..2 * i + 2], &b[2 * j..2 * j + 2])).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn row_basis_matches_the_svd_pseudo_inverse_and_projection() {
        let a = DMatrix::from_row_slice(
            3,
            5,
            &[1.0, 2.0, 0.0, -1.0, 0.3, 0.5, 0.0, 3.0, 1.0, -2.0, 0.1, 0.1, 0.2, 0.0, 4.0],
        );
        let r = RowBasis::new(&a).expect("full row rank");
        let p = pinv(&a, PINV_RTOL);
        assert!((r.pinv() - &p).norm() < 1e-13 * p.norm());
        let n = r.projection();
        assert!((&n - null_space_projection(&a)).norm() < 1e-13);
        assert!((&n - n.transpose()).norm() == 0.0);
        let (b, v) = (DVector::from_vec(vec![0.5, -1.0, 2.0]), DVector::from_vec(vec![1.0, -2.0, 0.5, 3.0, 0.0]));
        let direct = &p * &b + &n * &v;
        assert!((r.constrained(&b, &v) - &direct).norm() < 1e-13 * direct.norm());
        // v = 0 leaves the task part A⁺b
        assert!((r.constrained(&b, &DVector::zeros(5)) - &p * &b).norm() < 1e-13 * b.norm());
        // The constrained action meets the constraint: A u = b.
        assert!((&a * r.constrained(&b, &v) - &b).norm() < 1e-12);
    }

    /// One basis refactored over matrices of several shapes equals a fresh factorisation each time,
    /// and the SVD's `A⁺` and `N`.
    #[test]
    fn a_reused_row_basis_equals_a_fresh_one_at_every_shape() {
        let mut reused = RowBasis::empty();
        let (mut u, mut c) = (DVector::zeros(0), DVector::zeros(0));
        for (s, q) in [(3, 7), (5, 7), (1, 6), (6, 6), (2, 9), (4, 7)] {
            let a =
                DMatrix::from_fn(s, q, |i, j| ((1 + i * q + j) as f64 * 0.77).sin() + if i == j { 2.0 } else { 0.0 });
            assert!(reused.factor(&a), "{s}×{q}");
            let fresh = RowBasis::new(&a).expect("full row rank");
            assert_eq!((reused.pinv(), reused.projection()), (fresh.pinv(), fresh.projection()), "{s}×{q}");
            let p = pinv(&a, PINV_RTOL);
            assert!((reused.pinv() - &p).norm() < 1e-12 * p.norm(), "{s}×{q}");
            assert!((reused.projection() - null_space_projection(&a)).norm() < 1e-12, "{s}×{q}");
            let b = DVector::from_fn(s, |i, _| 0.3 - i as f64);
            let v = DVector::from_fn(q, |i, _| (i as f64).cos());
            reused.constrained_into(&b, &v, &mut u, &mut c);
            assert_eq!(u, fresh.constrained(&b, &v));
            assert!((&a * &u - &b).norm() < 1e-12, "{s}×{q}: A u = b");
        }
        // a failed factorisation reports false, and the basis factors again afterwards
        assert!(!reused.factor(&DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0])));
        assert!(reused.factor(&DMatrix::identity(2, 3)));
        assert_eq!(reused.projection(), RowBasis::new(&DMatrix::identity(2, 3)).unwrap().projection());
    }

    #[test]
    fn row_basis_leaves_rank_deficient_and_ill_conditioned_matrices_to_the_svd() {
        let dup = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 0.0, 2.0, 4.0, 0.0]);
        assert!(RowBasis::new(&dup).is_none());
        let ill = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 1.0, 1e-9, 0.0]);
        assert!(RowBasis::new(&ill).is_none());
        let nan = DMatrix::from_row_slice(1, 2, &[f64::NAN, 1.0]);
        assert!(RowBasis::new(&nan).is_none());
        assert!(RowBasis::new(&DMatrix::zeros(0, 3)).is_none());
        // Rows of very different length but well separated directions stay on the fast path
        // only while the condition estimate allows.
        let scaled = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1e-3]);
        assert!(RowBasis::new(&scaled).is_some());
        let tiny = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1e-12]);
        assert!(RowBasis::new(&tiny).is_none());
    }

    #[test]
    fn damped_inverse_tends_to_pinv() {
        let j = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 1.0, 0.0, 2.0, 1.0]);
        let d = damped_pinv(&j, 1e-8);
        assert!((d - pinv(&j, PINV_RTOL)).norm() < 1e-10);
    }
}
