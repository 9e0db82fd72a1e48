//! Normalised Gaussian radial-basis features `φ(x)`, `φ_k = g_k / Σ_j g_j`,
//! `g_k = exp(−‖x − c_k‖² / (2 var))` (docs/methods.md §3.1, RBF features for state-dependent constraints).

use super::kmeans::KMeans;
use crate::error::{Error, Result};
use crate::linalg::dist2;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// RBF feature map on fixed centres with one shared width.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rbf {
    /// State dimension `P`.
    pub p: usize,
    /// Centres, `K×P` row-major.
    pub centres: Vec<f64>,
    /// Gaussian variance `var` (width²).
    pub var: f64,
}

impl Rbf {
    /// Features on given centres and variance.
    pub fn new(p: usize, centres: Vec<f64>, var: f64) -> Result<Self> {
        if p == 0 || centres.is_empty() || !centres.len().is_multiple_of(p) {
            return Err(Error::Shape(format!(
                "{} centre values are not whole centres of dimension {p}",
                centres.len()
            )));
        }
        if centres.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("RBF centres hold NaN or infinite values".into()));
        }
        if !(var > 0.0 && var.is_finite()) {
            return Err(Error::Invalid(format!("RBF variance must be positive and finite, got {var}")));
        }
        Ok(Rbf { p, centres, var })
    }

    /// `k` centres by k-means on the `N×P` points `x`; the variance is the mean squared distance
    /// from a centre to its nearest other centre (so neighbouring features overlap).
    pub fn fit(x: &[f64], p: usize, k: usize, seed: u64) -> Result<Self> {
        let centres = KMeans::new(k).seed(seed).fit(x, p)?;
        let m = centres.len() / p;
        let var = if m < 2 {
            // one centre: the spread of the data
            let n = x.len() / p;
            let s: f64 = (0..n).map(|i| dist2(&x[i * p..(i + 1) * p], &centres[..p])).sum::<f64>() / n as f64;
            s.max(1e-12)
        } else {
            let mut total = 0.0;
            for a in 0..m {
                let ca = &centres[a * p..(a + 1) * p];
                let dmin = (0..m)
                    .filter(|&b| b != a)
                    .map(|b| dist2(ca, &centres[b * p..(b + 1) * p]))
                    .fold(f64::INFINITY, f64::min);
                total += dmin;
            }
            (total / m as f64).max(1e-12)
        };
        if var.is_infinite() {
            return Err(Error::NonFinite(
                "the states are too large: the squared distances between RBF centres overflow; rescale X".into(),
            ));
        }
        Rbf::new(p, centres, var)
    }

    /// Number of features `K`.
    pub fn len(&self) -> usize {
        self.centres.len() / self.p
    }

    /// True when there are no features (never, for a constructed `Rbf`).
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Normalised features `φ(x)` (they sum to one). Computed relative to the nearest centre so
    /// that far-away states do not underflow to 0/0.
    pub fn features(&self, x: &[f64]) -> DVector<f64> {
        let d: Vec<f64> = self.centres.chunks_exact(self.p).map(|c| dist2(c, x)).collect();
        let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
        let g = DVector::from_iterator(d.len(), d.iter().map(|&di| (-(di - dmin) / (2.0 * self.var)).exp()));
        let s = g.sum();
        g / s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_sum_to_one_and_peak_at_their_centre() {
        let r = Rbf::new(1, vec![0.0, 1.0, 2.0], 0.1).unwrap();
        let f = r.features(&[1.0]);
        assert!((f.sum() - 1.0).abs() < 1e-15);
        assert!(f[1] > f[0] && f[1] > f[2]);
        assert!((f[0] - f[2]).abs() < 1e-15);
        // far away: still finite and normalised
        let far = r.features(&[1e6]);
        assert!((far.sum() - 1.0).abs() < 1e-12 && far[2] > 0.99);
        assert!(Rbf::new(1, vec![0.0], 0.0).is_err());
    }
}
