//! Small dense linear-algebra helpers shared by every module: pseudo-inverses and projections.

use nalgebra::{DMatrix, DVector};

/// Relative singular-value cut-off used by [`pinv`] and [`null_space_projection`].
pub const PINV_RTOL: f64 = 1e-10;

/// Moore–Penrose pseudo-inverse `A⁺` by SVD, singular values below `rtol·σ_max` treated as zero.
pub fn pinv(a: &DMatrix<f64>, rtol: f64) -> DMatrix<f64> {
    let (r, c) = a.shape();
    if r == 0 || c == 0 {
        return DMatrix::zeros(c, r);
    }
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let tol = (rtol * smax).max(f64::MIN_POSITIVE);
    let u = svd.u.as_ref().expect("svd u");
    let vt = svd.v_t.as_ref().expect("svd v_t");
    let mut out = DMatrix::zeros(c, r);
    for (k, &s) in svd.singular_values.iter().enumerate() {
        if s > tol {
            // out += v_k u_kᵀ / s
            out += (vt.row(k).transpose() * u.column(k).transpose()) / s;
        }
    }
    out
}

/// Null-space projection `N = I − A⁺A` (thesis eq. 2.3), computed from an orthonormal basis of
/// the row space of `A` so that the result is exactly symmetric and idempotent to rounding.
pub fn null_space_projection(a: &DMatrix<f64>) -> DMatrix<f64> {
    let q = a.ncols();
    let mut n = DMatrix::identity(q, q);
    if a.nrows() == 0 {
        return n;
    }
    let svd = a.clone().svd(false, true);
    let smax = svd.singular_values.max();
    let tol = (PINV_RTOL * smax).max(f64::MIN_POSITIVE);
    let vt = svd.v_t.as_ref().expect("svd v_t");
    for (k, &s) in svd.singular_values.iter().enumerate() {
        if s > tol {
            let v = vt.row(k).transpose();
            n -= &v * v.transpose();
        }
    }
    // Symmetrise away rounding.
    let nt = n.transpose();
    (n + nt) * 0.5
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
pub fn pairwise_dist2(a: &[f64], b: &[f64], p: usize) -> DMatrix<f64> {
    let (na, nb) = (a.len() / p, b.len() / p);
    let am = DMatrix::from_row_slice(na, p, a);
    let bm = DMatrix::from_row_slice(nb, p, b);
    let mut d = &am * bm.transpose();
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

/// Copies a slice into a column vector.
pub fn to_vector(s: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(s)
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn damped_inverse_tends_to_pinv() {
        let j = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 1.0, 0.0, 2.0, 1.0]);
        let d = damped_pinv(&j, 1e-8);
        assert!((d - pinv(&j, PINV_RTOL)).norm() < 1e-10);
    }
}
