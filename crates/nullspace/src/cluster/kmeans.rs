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

/// The centres in groups of nearby centres (Yinyang k-means): about one group per ten centres, at
/// most [`MAX_GROUPS`], from five Lloyd iterations on the centres themselves started at the
/// first of them (k-means++ draws them spread out). Empty groups are dropped.
struct Groups {
    /// Group of each centre.
    of: Vec<usize>,
    /// Centre indices by group (ascending within a group).
    order: Vec<usize>,
    /// Group `g` is `order[start[g]..start[g + 1]]`.
    start: Vec<usize>,
}

/// Largest number of centre groups (each point keeps one bound per group).
const MAX_GROUPS: usize = 128;

impl Groups {
    fn new(centres: &[f64], p: usize, k: usize) -> Self {
        let t = k.div_ceil(10).clamp(1, MAX_GROUPS);
        let centre = |j: usize| &centres[j * p..(j + 1) * p];
        let mut means = centres[..t * p].to_vec();
        let mut of: Vec<usize> = vec![0; k];
        for round in 0..6 {
            for (j, o) in of.iter_mut().enumerate() {
                *o = nearest(&means, p, centre(j)).0;
            }
            if round == 5 {
                break;
            }
            let mut sum = vec![0.0; t * p];
            let mut count = vec![0usize; t];
            for (j, &g) in of.iter().enumerate() {
                count[g] += 1;
                sum[g * p..(g + 1) * p].iter_mut().zip(centre(j)).for_each(|(s, v)| *s += v);
            }
            for g in (0..t).filter(|&g| count[g] > 0) {
                for d in 0..p {
                    means[g * p + d] = sum[g * p + d] / count[g] as f64;
                }
            }
        }
        // groups renumbered in order of their first centre, the empty ones dropped
        let mut label = vec![usize::MAX; t];
        let mut used = 0;
        for o in of.iter_mut() {
            if label[*o] == usize::MAX {
                label[*o] = used;
                used += 1;
            }
            *o = label[*o];
        }
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by_key(|&j| of[j]);
        let mut start = vec![0; used + 1];
        for &g in &of {
            start[g + 1] += 1;
        }
        for g in 0..used {
            start[g + 1] += start[g];
        }
        Groups { of, order, start }
    }

    /// Number of groups.
    fn len(&self) -> usize {
        self.start.len() - 1
    }

    /// Group of centre `j`.
    fn of(&self, j: usize) -> usize {
        self.of[j]
    }

    /// Each group's centres.
    fn members(&self) -> impl Iterator<Item = &[usize]> {
        self.start.windows(2).map(|w| &self.order[w[0]..w[1]])
    }

    /// The centres stored by coordinate in group order.
    fn columns<'g>(&'g self, centres: &[f64], p: usize) -> GroupColumns<'g> {
        let k = self.order.len();
        let mut by_coordinate = vec![0.0; k * p];
        for (pos, &j) in self.order.iter().enumerate() {
            for (d, v) in centres[j * p..(j + 1) * p].iter().enumerate() {
                by_coordinate[d * k + pos] = *v;
            }
        }
        GroupColumns { groups: self, k, by_coordinate }
    }
}

/// Centres stored by coordinate (`P×K`, column `pos` is centre `order[pos]`, groups contiguous),
/// so that the distances from one point to a group's centres are computed coordinate by coordinate
/// across centres: the inner loop runs over centres and vectorises, and every distance is summed
/// in the same order as [`dist2`], so the results are bit for bit those of [`dist2`].
struct GroupColumns<'g> {
    groups: &'g Groups,
    k: usize,
    by_coordinate: Vec<f64>,
}

impl GroupColumns<'_> {
    /// The squared distances from `point` to group `g`'s centres, into `buf[pos]` for each of the
    /// group's positions (`buf` holds `K` values).
    fn fill(&self, g: usize, point: &[f64], buf: &mut [f64]) {
        let (s, e) = (self.groups.start[g], self.groups.start[g + 1]);
        let out = &mut buf[s..e];
        out.fill(0.0);
        for (d, &xd) in point.iter().enumerate() {
            let col = &self.by_coordinate[d * self.k + s..d * self.k + e];
            for (b, c) in out.iter_mut().zip(col) {
                let t = xd - c;
                *b += t * t;
            }
        }
    }

    /// Group `g`'s (position, centre index) pairs, centres ascending.
    fn group(&self, g: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        (self.groups.start[g]..self.groups.start[g + 1]).map(|pos| (pos, self.groups.order[pos]))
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
        // first assignment and every group's first lower bound for free.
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
        // Lloyd iterations with Yinyang's group bounds (Ding et al. 2015; the same assignments as
        // plain Lloyd without computing most distances): the centres fall into `t` groups of
        // nearby centres; u ≥ distance to the assigned centre, lb[g] ≤ distance to every other
        // centre of group g. A point is re-examined only when u > min_g lb[g], and then only the
        // groups with lb[g] below its best distance so far. The seeding's second-nearest distance
        // bounds every group at the start.
        let mut a: Vec<usize> = near.iter().map(|b| b.a).collect();
        let mut u: Vec<f64> = near.iter().map(|b| b.best.sqrt()).collect();
        let groups = Groups::new(&centres, p, k);
        let t = groups.len();
        let mut lb: Vec<f64> = near.iter().flat_map(|b| std::iter::repeat_n(b.second.sqrt(), t)).collect();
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
            // the largest move in a group bounds how much closer any of its centres got
            let drift: Vec<f64> = groups.members().map(|m| m.iter().map(|&j| moved[j]).fold(0.0, f64::max)).collect();
            let columns = groups.columns(&centres, p);
            let changed: usize = a
                .par_iter_mut()
                .zip(u.par_iter_mut())
                .zip(lb.par_chunks_mut(t))
                .enumerate()
                .map_init(
                    || (vec![0.0; k], vec![false; t]),
                    |(buf, seen), (i, ((ai, ui), lbi))| {
                        *ui += moved[*ai];
                        lbi.iter_mut().zip(&drift).for_each(|(l, d)| *l -= d);
                        let global = lbi.iter().copied().fold(f64::INFINITY, f64::min);
                        if *ui <= global {
                            return 0;
                        }
                        let mut best = (*ai, dist2(pt(i), &centres[*ai * p..(*ai + 1) * p]));
                        *ui = best.1.sqrt();
                        if *ui <= global {
                            return 0;
                        }
                        let old = (*ai, *ui);
                        // the groups that may hold a nearer centre, in order (ties keep the
                        // lower index)
                        let mut best_dist = *ui;
                        for g in 0..t {
                            seen[g] = lbi[g] < best_dist;
                            if seen[g] {
                                columns.fill(g, pt(i), buf);
                                for (pos, j) in columns.group(g) {
                                    let d = buf[pos];
                                    if d < best.1 || (d == best.1 && j < best.0) {
                                        best = (j, d);
                                    }
                                }
                                best_dist = best.1.sqrt();
                            }
                        }
                        // tight bounds of the groups examined (every centre but the assigned
                        // one); the old centre is now an other one of its group
                        for g in (0..t).filter(|&g| seen[g]) {
                            lbi[g] = columns
                                .group(g)
                                .filter(|&(_, j)| j != best.0)
                                .map(|(pos, _)| buf[pos])
                                .fold(f64::INFINITY, f64::min)
                                .sqrt();
                        }
                        if best.0 != old.0 {
                            let g = groups.of(old.0);
                            if !seen[g] {
                                lbi[g] = lbi[g].min(old.1);
                            }
                        }
                        (*ai, *ui) = (best.0, best_dist);
                        usize::from(best.0 != old.0)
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
    fn groups_partition_the_centres_and_columns_match_dist2_bit_for_bit() {
        let p = 9;
        for k in [1, 7, 37, 400] {
            let centres: Vec<f64> = (0..k * p).map(|i| ((i * 7919) % 1000) as f64 / 97.0 - 5.0).collect();
            let groups = Groups::new(&centres, p, k);
            assert!(groups.len() >= 1 && groups.len() <= k.div_ceil(10).min(MAX_GROUPS), "k = {k}");
            let mut all: Vec<usize> = groups.members().flatten().copied().collect();
            all.sort();
            assert_eq!(all, (0..k).collect::<Vec<_>>(), "k = {k}: every centre in one group");
            let cols = groups.columns(&centres, p);
            let mut buf = vec![f64::NAN; k];
            for t in 0..5 {
                let x: Vec<f64> = (0..p).map(|d| ((t * 31 + d * 17) % 100) as f64 / 13.0 - 3.0).collect();
                for g in 0..groups.len() {
                    cols.fill(g, &x, &mut buf);
                    for (pos, j) in cols.group(g) {
                        assert_eq!(groups.of(j), g);
                        assert_eq!(buf[pos].to_bits(), dist2(&x, &centres[j * p..(j + 1) * p]).to_bits());
                    }
                }
            }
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
    fn group_bounds_give_plain_lloyd_centres() {
        let mut rng = crate::rng::stream(5, &[1]);
        let x: Vec<f64> = (0..3000).map(|_| rng.random::<f64>()).collect();
        for (k, it) in [(7, 4), (40, 12), (100, 30), (300, 20)] {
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
