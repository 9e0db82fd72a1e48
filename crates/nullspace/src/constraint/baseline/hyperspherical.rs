//! Hyperspherical angles for unit vectors in `R^d` (thesis §2.3.1–2.3.2, the baseline's row
//! representation), written as a chain of plane rotations so that the same angles also give a
//! smooth orthonormal basis of the vector's orthogonal complement.
//!
//! With `d − 1` angles `θ`, the unit vector is
//! `α = (cos θ₀, sin θ₀ cos θ₁, …, sin θ₀⋯sin θ_{d−3} cos θ_{d−2}, sin θ₀⋯sin θ_{d−2})`.
//! It is the first column of the rotation `R(θ) = G_{d−2}(θ_{d−2}) ⋯ G₀(θ₀)`, where `G_j` turns
//! `e_j` towards `e_{j+1}`; the other columns of `R(θ)` span the complement of `α`, which is where
//! the baseline looks for the next constraint row.

use nalgebra::DMatrix;

/// The unit vector `α(θ)` of the `d − 1 = angles.len()` hyperspherical angles (thesis §2.3.2).
pub fn unit_vector(angles: &[f64]) -> Vec<f64> {
    let d = angles.len() + 1;
    let mut a = vec![0.0; d];
    let mut prod = 1.0;
    for (j, &t) in angles.iter().enumerate() {
        a[j] = prod * t.cos();
        prod *= t.sin();
    }
    a[d - 1] = prod;
    a
}

/// The hyperspherical angles of a nonzero vector `u ∈ R^d` (`d ≥ 2`): `θ_j ∈ [0, π]` for
/// `j < d − 2` and the last angle in `(−π, π]`, so that `unit_vector(angles(u)) = u / ‖u‖`.
/// Every unit vector has such angles: the parametrisation covers the whole sphere.
pub fn angles(u: &[f64]) -> Vec<f64> {
    let d = u.len();
    if d < 2 {
        return Vec::new();
    }
    // tail[j] = ‖u_{j..}‖, accumulated from the end to keep small components accurate
    let mut tail = vec![0.0f64; d + 1];
    for j in (0..d).rev() {
        tail[j] = tail[j + 1].hypot(u[j]);
    }
    let mut th = Vec::with_capacity(d - 1);
    for j in 0..d - 2 {
        th.push(tail[j + 1].atan2(u[j]));
    }
    th.push(u[d - 1].atan2(u[d - 2]));
    th
}

/// Residual of one sample and its derivatives: given the coordinates `w` (length `d`) of a
/// sample in the current basis, returns `r = α(θ)ᵀ w` and writes into `grad[j] = ∂r/∂θ_j` and
/// into `rest` (length `d − 1`) the sample's coordinates in the basis of the complement of
/// `α(θ)` (the remaining columns of `R(θ)`): `(r, rest) = R(θ)ᵀ w`.
///
/// One pass of `d − 1` plane rotations: with `g_j` the running first component and `P_j =
/// ∏_{i<j} sin θ_i`, `∂r/∂θ_j = P_j (cos θ_j g_{j+1} − sin θ_j w_j) = P_j rest_j`, so the
/// analytic Jacobian costs no more than the residual.
pub fn rotate_into_complement(angles: &[f64], w: &[f64], grad: &mut [f64], rest: &mut [f64]) -> f64 {
    let d = w.len();
    debug_assert_eq!(angles.len() + 1, d);
    let mut g = w[d - 1];
    for j in (0..d - 1).rev() {
        let (s, c) = angles[j].sin_cos();
        rest[j] = c * g - s * w[j];
        g = c * w[j] + s * g;
    }
    let mut prod = 1.0;
    for j in 0..d - 1 {
        grad[j] = prod * rest[j];
        prod *= angles[j].sin();
    }
    g
}

/// Right-multiplies the `T×d` basis `b` by `R(θ)` in place: afterwards column 0 is the
/// constraint row `b α(θ)` and columns `1..d` an orthonormal basis of its complement within
/// the span of `b`.
pub fn rotate_basis(b: &mut DMatrix<f64>, angles: &[f64]) {
    let d = b.ncols();
    debug_assert_eq!(angles.len() + 1, d);
    // R = G_{d−2} ⋯ G_0, so B R applies G_{d−2} first
    for j in (0..d - 1).rev() {
        let (s, c) = angles[j].sin_cos();
        for i in 0..b.nrows() {
            let (x, y) = (b[(i, j)], b[(i, j + 1)]);
            b[(i, j)] = c * x + s * y;
            b[(i, j + 1)] = -s * x + c * y;
        }
    }
}
