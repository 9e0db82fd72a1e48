//! k-means with k-means++ seeding and Lloyd iterations (used for receptive-field centres, SPEC
//! §4.1, and RBF feature centres, SPEC §3.1). Deterministic for a seed, whatever the thread count.

use crate::error::{Error, Result};
use crate::linalg::dist2;
use rand::Rng;
use rayon::prelude::*;

/// k-means hyper-parameters; `KMeans::new(k).fit(x, p)` returns the centres.
#[derive(Debug, Clone)]
pub struct KMeans {
    /// Number of centres.
    pub k: usize,
    /// Maximum Lloyd iterations after seeding.
    pub max_iterations: usize,
    /// Seed of the k-means++ draws.
    pub seed: u64,
}

/// Index and squared distance of the centre (row of `centres`, `K×P` row-major) nearest to `point`.
pub fn nearest(centres: &[f64], p: usize, point: &[f64]) -> (usize, f64) {
    let mut best = (0, f64::INFINITY);
    for (k, c) in centres.chunks_exact(p).enumerate() {
        let d = dist2(c, point);
        if d < best.1 {
            best = (k, d);
        }
    }
    best
}

/// Index of the nearest centre for every point of `x` (`N×P`), computed block by block as one
/// matrix product per block (tens of thousands of points against thousands of centres are
/// routine for receptive fields); ties go to the lower index, whatever the thread count.
pub fn assign_nearest(centres: &[f64], x: &[f64], p: usize) -> Vec<usize> {
    const BLOCK: usize = 512;
    x.par_chunks(BLOCK * p)
        .flat_map_iter(|block| {
            let d = crate::linalg::pairwise_dist2(block, centres, p);
            (0..d.nrows())
                .map(|i| {
                    let mut best = (0, f64::INFINITY);
                    for k in 0..d.ncols() {
                        let v = d[(i, k)];
                        if v < best.1 {
                            best = (k, v);
                        }
                    }
                    best.0
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

impl KMeans {
    /// `k` centres, 20 Lloyd iterations, seed 0.
    pub fn new(k: usize) -> Self {
        KMeans { k, max_iterations: 20, seed: 0 }
    }

    /// Sets the maximum number of Lloyd iterations.
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    /// Sets the seed.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Clusters the `N×P` row-major points `x`; returns the centres, `K×P` row-major.
    /// With fewer distinct points than `k`, fewer centres are returned.
    pub fn fit(&self, x: &[f64], p: usize) -> Result<Vec<f64>> {
        if p == 0 || x.len() % p != 0 {
            return Err(Error::Shape(format!("{} values cannot be points of dimension {p}", x.len())));
        }
        let n = x.len() / p;
        if self.k == 0 {
            return Err(Error::Invalid("k-means needs at least one centre".into()));
        }
        if n == 0 {
            return Err(Error::InsufficientData("k-means on an empty set of points".into()));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("k-means input holds NaN or infinite values".into()));
        }
        let pt = |i: usize| &x[i * p..(i + 1) * p];
        let mut rng = crate::rng::stream(self.seed, &[0x6b6d]);
        // k-means++ seeding: each new centre drawn with probability ∝ squared distance.
        let mut centres: Vec<f64> = pt(rng.random_range(0..n)).to_vec();
        let mut d2: Vec<f64> = (0..n).into_par_iter().map(|i| dist2(pt(i), &centres[..p])).collect();
        while centres.len() / p < self.k {
            let total: f64 = d2.iter().sum();
            if total <= 0.0 {
                break; // every point coincides with a centre
            }
            let mut r = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, &d) in d2.iter().enumerate() {
                if r < d {
                    pick = i;
                    break;
                }
                r -= d;
            }
            let c = pt(pick).to_vec();
            d2.par_iter_mut().enumerate().for_each(|(i, d)| *d = d.min(dist2(pt(i), &c)));
            centres.extend_from_slice(&c);
        }
        let k = centres.len() / p;
        // Lloyd iterations: parallel assignment, serial (ordered) centre update.
        let mut assign = vec![usize::MAX; n];
        for _ in 0..self.max_iterations {
            let new = assign_nearest(&centres, x, p);
            if new == assign {
                break;
            }
            assign = new;
            let mut sum = vec![0.0; k * p];
            let mut count = vec![0usize; k];
            for i in 0..n {
                let a = assign[i];
                count[a] += 1;
                for (s, v) in sum[a * p..(a + 1) * p].iter_mut().zip(pt(i)) {
                    *s += v;
                }
            }
            for a in 0..k {
                if count[a] > 0 {
                    for d in 0..p {
                        centres[a * p + d] = sum[a * p + d] / count[a] as f64;
                    }
                }
            }
        }
        Ok(centres)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_well_separated_clusters() {
        let mut x = Vec::new();
        for (cx, cy) in [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)] {
            for j in 0..30 {
                let t = j as f64 * 0.2;
                x.extend_from_slice(&[cx + 0.1 * t.cos(), cy + 0.1 * t.sin()]);
            }
        }
        let c = KMeans::new(3).seed(3).fit(&x, 2).unwrap();
        let mut found: Vec<(i64, i64)> = c.chunks(2).map(|c| (c[0].round() as i64, c[1].round() as i64)).collect();
        found.sort();
        assert_eq!(found, vec![(0, 0), (0, 10), (10, 0)]);
        // deterministic
        assert_eq!(c, KMeans::new(3).seed(3).fit(&x, 2).unwrap());
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(KMeans::new(2).fit(&[], 2).is_err());
        assert!(KMeans::new(2).fit(&[1.0, f64::NAN], 2).is_err());
        assert_eq!(KMeans::new(5).fit(&[1.0, 1.0, 1.0, 1.0], 2).unwrap().len(), 2);
    }
}
