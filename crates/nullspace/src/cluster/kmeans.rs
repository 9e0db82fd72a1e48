//! k-means with k-means++ seeding and Lloyd iterations (used for receptive-field centres, docs/methods.md
//! §4.1, and RBF feature centres, docs/methods.md §3.1). Deterministic for a seed, whatever the thread count.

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

/// A point's nearest centre and the squared distances to it and to the second nearest.
#[derive(Clone, Copy)]
struct Near {
    a: usize,
    best: f64,
    second: f64,
}

impl Near {
    /// Takes centre `j` at squared distance `d` into account (ties keep the lower index).
    fn offer(&mut self, j: usize, d: f64) {
        if d < self.best {
            self.second = self.best;
            self.best = d;
            self.a = j;
        } else if d < self.second {
            self.second = d;
        }
    }
}

/// Centres stored by coordinate (`P×K`, column `j` is centre `j`), so that the distances from one
/// point to all centres are computed coordinate by coordinate across centres: the inner loop runs
/// over centres and vectorises, and every distance is summed in the same order as [`dist2`], so the
/// results are bit for bit those of [`dist2`].
struct CentreColumns {
    k: usize,
    by_coordinate: Vec<f64>,
}

impl CentreColumns {
    fn new(centres: &[f64], p: usize) -> Self {
        let k = centres.len() / p;
        let mut by_coordinate = vec![0.0; k * p];
        for (j, c) in centres.chunks_exact(p).enumerate() {
            for (d, v) in c.iter().enumerate() {
                by_coordinate[d * k + j] = *v;
            }
        }
        CentreColumns { k, by_coordinate }
    }

    /// The nearest and second-nearest centre of `point` (ties keep the lower index); `buf` holds
    /// `K` values of scratch.
    fn nearest_two(&self, point: &[f64], buf: &mut [f64]) -> Near {
        buf.fill(0.0);
        for (d, &xd) in point.iter().enumerate() {
            let col = &self.by_coordinate[d * self.k..(d + 1) * self.k];
            for (b, c) in buf.iter_mut().zip(col) {
                let t = xd - c;
                *b += t * t;
            }
        }
        let mut near = Near { a: 0, best: f64::INFINITY, second: f64::INFINITY };
        for (j, &v) in buf.iter().enumerate() {
            near.offer(j, v);
        }
        near
    }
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
        if p == 0 || !x.len().is_multiple_of(p) {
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
        // k-means++ seeding: each new centre drawn with probability ∝ squared distance. Every
        // point's nearest and second-nearest centre are tracked on the way, which gives the
        // first assignment and the bounds of Hamerly's algorithm for free.
        let mut centres: Vec<f64> = pt(rng.random_range(0..n)).to_vec();
        let mut near: Vec<Near> = (0..n)
            .into_par_iter()
            .map(|i| Near { a: 0, best: dist2(pt(i), &centres[..p]), second: f64::INFINITY })
            .collect();
        while centres.len() / p < self.k {
            let total: f64 = near.iter().map(|b| b.best).sum();
            if total <= 0.0 {
                break; // every point coincides with a centre
            }
            let mut r = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, b) in near.iter().enumerate() {
                if r < b.best {
                    pick = i;
                    break;
                }
                r -= b.best;
            }
            let c = pt(pick).to_vec();
            let idx = centres.len() / p;
            near.par_iter_mut().enumerate().for_each(|(i, b)| b.offer(idx, dist2(pt(i), &c)));
            centres.extend_from_slice(&c);
        }
        let k = centres.len() / p;
        // Lloyd iterations with Hamerly's bounds (the same assignments as plain Lloyd, without
        // computing most distances): u ≥ distance to the assigned centre, l ≤ distance to any
        // other; a point is re-examined only when u > max(l, half the distance from its centre
        // to the nearest other centre).
        let mut a: Vec<usize> = near.iter().map(|b| b.a).collect();
        let mut u: Vec<f64> = near.iter().map(|b| b.best.sqrt()).collect();
        let mut l: Vec<f64> = near.iter().map(|b| b.second.sqrt()).collect();
        drop(near);
        for it in 0..self.max_iterations.max(1) {
            let mut sum = vec![0.0; k * p];
            let mut count = vec![0usize; k];
            for i in 0..n {
                count[a[i]] += 1;
                for (s, v) in sum[a[i] * p..(a[i] + 1) * p].iter_mut().zip(pt(i)) {
                    *s += v;
                }
            }
            let mut moved = vec![0.0; k];
            for j in 0..k {
                if count[j] > 0 {
                    let c: Vec<f64> = (0..p).map(|d| sum[j * p + d] / count[j] as f64).collect();
                    moved[j] = dist2(&c, &centres[j * p..(j + 1) * p]).sqrt();
                    centres[j * p..(j + 1) * p].copy_from_slice(&c);
                }
            }
            if it + 1 == self.max_iterations || moved.iter().all(|&m| m == 0.0) {
                break;
            }
            // the largest and second-largest moves bound how much closer another centre got
            let (mut m1, mut m1j, mut m2) = (0.0, usize::MAX, 0.0);
            for (j, &m) in moved.iter().enumerate() {
                if m > m1 {
                    m2 = m1;
                    (m1, m1j) = (m, j);
                } else if m > m2 {
                    m2 = m;
                }
            }
            let half: Vec<f64> = (0..k)
                .into_par_iter()
                .map(|j| {
                    let cj = &centres[j * p..(j + 1) * p];
                    let m = (0..k)
                        .filter(|&o| o != j)
                        .map(|o| dist2(cj, &centres[o * p..(o + 1) * p]))
                        .fold(f64::INFINITY, f64::min);
                    0.5 * m.sqrt()
                })
                .collect();
            let columns = CentreColumns::new(&centres, p);
            let changed: usize = a
                .par_iter_mut()
                .zip(u.par_iter_mut())
                .zip(l.par_iter_mut())
                .enumerate()
                .map_init(
                    || vec![0.0; k],
                    |buf, (i, ((ai, ui), li))| {
                        *ui += moved[*ai];
                        *li -= if *ai == m1j { m2 } else { m1 };
                        let bound = li.max(half[*ai]);
                        if *ui <= bound {
                            return 0;
                        }
                        *ui = dist2(pt(i), &centres[*ai * p..(*ai + 1) * p]).sqrt();
                        if *ui <= bound {
                            return 0;
                        }
                        let b = columns.nearest_two(pt(i), buf);
                        let old = *ai;
                        (*ai, *ui, *li) = (b.a, b.best.sqrt(), b.second.sqrt());
                        usize::from(b.a != old)
                    },
                )
                .sum();
            if changed == 0 {
                break;
            }
        }
        Ok(centres)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_columns_match_dist2_bit_for_bit() {
        let p = 9;
        let centres: Vec<f64> = (0..37 * p).map(|i| ((i * 7919) % 1000) as f64 / 97.0 - 5.0).collect();
        let cols = CentreColumns::new(&centres, p);
        let mut buf = vec![0.0; 37];
        for t in 0..20 {
            let x: Vec<f64> = (0..p).map(|d| ((t * 31 + d * 17) % 100) as f64 / 13.0 - 3.0).collect();
            let near = cols.nearest_two(&x, &mut buf);
            let mut want = Near { a: 0, best: f64::INFINITY, second: f64::INFINITY };
            for (j, c) in centres.chunks_exact(p).enumerate() {
                assert_eq!(buf[j].to_bits(), dist2(&x, c).to_bits());
                want.offer(j, dist2(&x, c));
            }
            assert_eq!(
                (near.a, near.best.to_bits(), near.second.to_bits()),
                (want.a, want.best.to_bits(), want.second.to_bits())
            );
        }
    }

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

    /// Plain Lloyd (full assignment each iteration) from the same k-means++ seeds.
    fn lloyd(x: &[f64], p: usize, k: usize, seed: u64, iterations: usize) -> Vec<f64> {
        let mut c = KMeans::new(k).seed(seed).max_iterations(1).fit(x, p).unwrap();
        // max_iterations(1) is seeding + one centre update; continue with plain Lloyd
        let n = x.len() / p;
        for _ in 1..iterations {
            let assign: Vec<usize> = (0..n).map(|i| nearest(&c, p, &x[i * p..(i + 1) * p]).0).collect();
            let mut sum = vec![0.0; c.len()];
            let mut count = vec![0usize; k];
            for i in 0..n {
                count[assign[i]] += 1;
                for d in 0..p {
                    sum[assign[i] * p + d] += x[i * p + d];
                }
            }
            for j in 0..k {
                if count[j] > 0 {
                    for d in 0..p {
                        c[j * p + d] = sum[j * p + d] / count[j] as f64;
                    }
                }
            }
        }
        c
    }

    #[test]
    fn hamerly_bounds_give_plain_lloyd_centres() {
        let mut rng = crate::rng::stream(5, &[1]);
        let x: Vec<f64> = (0..3000).map(|_| rng.random::<f64>()).collect();
        for (k, it) in [(7, 4), (40, 12), (100, 30)] {
            let fast = KMeans::new(k).seed(9).max_iterations(it).fit(&x, 3).unwrap();
            let slow = lloyd(&x, 3, k, 9, it);
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).abs() < 1e-12, "k = {k}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(KMeans::new(2).fit(&[], 2).is_err());
        assert!(KMeans::new(2).fit(&[1.0, f64::NAN], 2).is_err());
        assert_eq!(KMeans::new(5).fit(&[1.0, 1.0, 1.0, 1.0], 2).unwrap().len(), 2);
    }
}
