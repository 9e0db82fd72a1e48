//! The scatter matrix `D = Σ_n v_n v_nᵀ` of the constraint objective (thesis eq. 3.16), accumulated
//! as rank-1 updates in fixed-size chunks: chunks run in parallel, their partial sums are added in
//! chunk order, so the result is the same bit for bit whatever the thread count. Beside the
//! accumulators, the helpers every estimator takes its scatter, noise metric and smallest
//! eigenvectors from.

use super::features::FeatureMap;
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Samples per chunk. Fixed (not derived from the thread count) so that the summation order,
/// hence every rounding, depends on the data alone.
const CHUNK: usize = 2048;

/// `Σ_n v_n v_nᵀ` (`t×t`) over `n` samples, where `fill(i, v)` writes `v_i` (length `t`) into `v`.
///
/// Each chunk gathers its vectors as the columns of a `t×chunk` matrix `V` and adds `V Vᵀ`
/// (one matrix product instead of `chunk` rank-1 updates); the chunk sums are reduced serially.
pub fn scatter(n: usize, t: usize, fill: impl Fn(usize, &mut [f64]) + Sync) -> DMatrix<f64> {
    scatter_blocks(n, t, 1, fill)
}

/// `Σ_n V_n V_nᵀ` (`t×t`) over `n` samples of `t×w` blocks, where `fill(i, b)` writes `V_i`
/// column-major (length `t·w`) into `b`; [`scatter`] is the case `w = 1`.
pub fn scatter_blocks(n: usize, t: usize, w: usize, fill: impl Fn(usize, &mut [f64]) + Sync) -> DMatrix<f64> {
    let chunks: Vec<DMatrix<f64>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let start = c * CHUNK;
            let end = (start + CHUNK).min(n);
            let mut v = DMatrix::<f64>::zeros(t, (end - start) * w);
            // Column-major storage: sample j's block is one contiguous run of t·w values.
            for (block, i) in v.as_mut_slice().chunks_mut(t * w).zip(start..end) {
                fill(i, block);
            }
            let mut d = DMatrix::<f64>::zeros(t, t);
            // d = V Vᵀ; gemm with β = 0 avoids a temporary.
            d.gemm(1.0, &v, &v.transpose(), 0.0);
            d
        })
        .collect();
    let mut d = DMatrix::<f64>::zeros(t, t);
    for c in &chunks {
        d += c;
    }
    // Exactly symmetric, whatever the product's rounding.
    let dt = d.transpose();
    (d + dt) * 0.5
}

/// Below this the entries of a scatter lose precision to gradual underflow (subnormals start at
/// 2.2e-308), and its spectrum, hence `S`, is no longer that of the data.
pub const UNDERFLOW: f64 = 1e-250;

/// An error when the scatter `d` of group `label` overflowed (finite data of magnitude ~1e154 or
/// more give an infinite `D`, whose eigenvectors would be NaN) or nearly underflows (data of
/// magnitude ~1e-125 or less: the largest `|D_ij|` below [`UNDERFLOW`]) or is exactly zero
/// (subnormal actions, an all-zero `Φ_A`: every eigenvalue 0 would make any `Λ` a fit).
pub fn check_finite(d: &DMatrix<f64>, label: i64) -> Result<()> {
    if d.iter().all(|v| v.is_finite()) {
        let big = d.amax();
        if big == 0.0 {
            return Err(Error::InsufficientData(format!(
                "group {label}: the scatter D of the constraint objective is zero: Φ_A u vanishes at every sample \
                 (all-zero actions or features, or values too small for floating point); nothing constrains Λ"
            )));
        }
        if big > 0.0 && big < UNDERFLOW {
            return Err(Error::NonFinite(format!(
                "group {label}: the scatter D of the constraint objective underflows (largest entry {big:.1e}): the \
                 actions (U, U_full) or the features (Φ_A, Φ_b) are too small for floating point; rescale them"
            )));
        }
        return Ok(());
    }
    Err(Error::NonFinite(format!(
        "group {label}: the scatter D of the constraint objective overflows: the actions (U, U_full) or the features (Φ_A, Φ_b) are too large; rescale them"
    )))
}

/// Eigen-decomposition of a symmetric matrix with eigenvalues in ascending order; the columns of
/// the returned matrix are the matching unit eigenvectors. All NaN where the decomposition fails
/// (`d` not finite, [`crate::linalg::symmetric_eigen`]), for the caller's finite checks.
pub fn ascending_eigen(d: &DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let n = d.nrows();
    let Some(e) = crate::linalg::symmetric_eigen(d) else {
        return (vec![f64::NAN; n], DMatrix::from_element(n, n, f64::NAN));
    };
    let mut order: Vec<usize> = (0..e.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let values = order.iter().map(|&k| e.eigenvalues[k]).collect();
    let mut vectors = DMatrix::zeros(d.nrows(), order.len());
    for (j, &k) in order.iter().enumerate() {
        vectors.set_column(j, &e.eigenvectors.column(k));
    }
    (values, vectors)
}

/// `Λ̃` from a scatter matrix (thesis eq. 3.16 minimised under eq. 3.17, Ky Fan): the eigenvectors
/// of the `s` smallest eigenvalues, as rows; returns `(Λ̃, ascending eigenvalues)`.
pub fn smallest_rows(d: &DMatrix<f64>, s: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let (values, vectors) = ascending_eigen(d);
    let rows = (0..s.min(values.len())).map(|k| vectors.column(k).iter().copied().collect()).collect();
    (rows, values)
}

/// `D = Σ_n Φ_A(x_n) u_n u_nᵀ Φ_A(x_n)ᵀ` over the samples `idx` (thesis eq. 3.16).
pub fn group_scatter(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>) -> DMatrix<f64> {
    scatter(idx.len(), map.rows(data.q), |j, out| {
        let i = idx[j];
        map.apply(data.x(i), map.given(data, i), data.u(i), out);
    })
}

/// `Σ_n Φ_A(x_n) Φ_A(x_n)ᵀ` over the samples `idx`: what unit isotropic noise in the actions adds
/// to [`group_scatter`]'s `D` (the noise metric of `dimension`).
pub fn noise_metric(data: &Dataset, idx: &[usize], map: &FeatureMap<'_>) -> DMatrix<f64> {
    let q = data.q;
    scatter_blocks(idx.len(), map.rows(q), q, |j, out| {
        let i = idx[j];
        map.fill_matrix(data.x(i), map.given(data, i), q, out);
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_naive_rank_one_sum_and_is_thread_independent() {
        let n = 5000; // spans several chunks, the last one partial
        let t = 4;
        let vec_of = |i: usize, v: &mut [f64]| {
            for (k, x) in v.iter_mut().enumerate() {
                *x = ((i * 7 + k * 13) % 17) as f64 - 8.0 + 0.1 * k as f64;
            }
        };
        let d = scatter(n, t, vec_of);
        let mut naive = DMatrix::<f64>::zeros(t, t);
        let mut v = vec![0.0; t];
        for i in 0..n {
            vec_of(i, &mut v);
            let vv = nalgebra::DVector::from_column_slice(&v);
            naive += &vv * vv.transpose();
        }
        assert!((&d - &naive).norm() <= 1e-12 * naive.norm());
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let serial = pool.install(|| scatter(n, t, vec_of));
        assert_eq!(d, serial);
        // Blocks of two columns: the same as the vectors taken one by one.
        let pairs = scatter_blocks(n / 2, t, 2, |i, b| {
            vec_of(2 * i, &mut b[..t]);
            vec_of(2 * i + 1, &mut b[t..]);
        });
        assert!((&pairs - &naive).norm() <= 1e-12 * naive.norm());
    }

    #[test]
    fn eigen_is_sorted_and_reconstructs() {
        let d = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 1.0]);
        let (vals, vecs) = ascending_eigen(&d);
        assert!(vals.windows(2).all(|w| w[0] <= w[1]));
        let recon = &vecs * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vals.clone())) * vecs.transpose();
        assert!((recon - d).norm() < 1e-12);
    }
}
