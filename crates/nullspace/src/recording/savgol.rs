//! Savitzky–Golay differentiation on non-uniform time stamps: the velocity at each sample is the
//! slope at that sample of the least-squares polynomial through the `window` samples around it.
//!
//! Recorders stamp samples with jitter, so the classic fixed SG coefficients (which assume uniform
//! spacing) would turn timing jitter into velocity error; fitting in the real times removes it.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Where the velocity of a sample is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityAt {
    /// At the sample's own time stamp: the velocity of the smooth path through the samples.
    #[default]
    Sample,
    /// In the middle of the interval after the sample: the action taken in that state when a
    /// controller reads the state and then commands a velocity for one period, which is also
    /// what explicit Euler integration (the simulator, docs/methods.md §2.4) does. At the sample itself such
    /// a polyline path has two slopes, and their mean violates the constraint by `O(dt)`.
    Interval,
}

/// The widest Savitzky–Golay window accepted (samples): each sample costs a `window × (order+1)`
/// least-squares fit, so the window is a budget, not the recording's length.
pub const MAX_WINDOW: usize = 201;

/// The highest Savitzky–Golay polynomial order accepted.
pub const MAX_ORDER: usize = 8;

/// Window and polynomial order of the Savitzky–Golay derivative.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SavitzkyGolay {
    /// Samples per window (odd, greater than `order`).
    pub window: usize,
    /// Polynomial order (≥ 1).
    pub order: usize,
}

impl Default for SavitzkyGolay {
    fn default() -> Self {
        SavitzkyGolay { window: 9, order: 3 }
    }
}

impl SavitzkyGolay {
    /// A filter with `window` samples and polynomial `order`; checked by [`SavitzkyGolay::check`].
    pub fn new(window: usize, order: usize) -> Result<Self> {
        let s = SavitzkyGolay { window, order };
        s.check()?;
        Ok(s)
    }

    /// Checks the window is odd and larger than the order, and the order is at least 1.
    pub fn check(&self) -> Result<()> {
        if self.order == 0 {
            return Err(Error::Invalid("Savitzky–Golay order must be at least 1 to give a derivative".into()));
        }
        if self.order > MAX_ORDER || self.window > MAX_WINDOW {
            return Err(Error::Invalid(format!(
                "Savitzky–Golay window {} and order {} are beyond the budget of window {MAX_WINDOW} and order \
                 {MAX_ORDER}: a derivative needs a few samples around each, not the recording",
                self.window, self.order
            )));
        }
        if self.window.is_multiple_of(2) || self.window <= self.order {
            return Err(Error::Invalid(format!(
                "Savitzky–Golay window must be odd and larger than the order (window {}, order {})",
                self.window, self.order
            )));
        }
        Ok(())
    }

    /// Time derivative of every column of `values` (`n×p` row-major) sampled at strictly
    /// increasing times `t` (seconds), at the samples; needs at least `window` samples. Near the
    /// ends the window is shifted inwards (same polynomial, evaluated off-centre).
    pub fn derivative(&self, t: &[f64], values: &[f64], p: usize) -> Result<Vec<f64>> {
        self.derivative_at(t, values, p, VelocityAt::Sample)
    }

    /// [`SavitzkyGolay::derivative`] evaluated at the samples or in the middle of the interval
    /// after each (the last sample: half its previous interval after it). For intervals the
    /// window is the `window + 1` samples centred on the interval (`window + 1` are needed).
    pub fn derivative_at(&self, t: &[f64], values: &[f64], p: usize, at: VelocityAt) -> Result<Vec<f64>> {
        self.check()?;
        let n = t.len();
        if values.len() != n * p {
            return Err(Error::Shape(format!("{} values for {n} time stamps of {p} columns", values.len())));
        }
        let k = self.order;
        // At the interval after a sample, the window is the `window + 1` samples centred on that
        // interval, so the fit stays symmetric about the point it is evaluated at.
        let w = match at {
            VelocityAt::Sample => self.window,
            VelocityAt::Interval => self.window + 1,
        };
        if n < w {
            return Err(Error::InsufficientData(format!("{n} samples but the Savitzky–Golay window needs {w}")));
        }
        let mut out = vec![0.0; n * p];
        // Scaled times of the window and the slope weights of its samples, reused.
        let mut tau = vec![0.0; w];
        let mut weights = vec![0.0; w];
        for i in 0..n {
            let (s, te) = match at {
                VelocityAt::Sample => (i.saturating_sub(w / 2).min(n - w), t[i]),
                VelocityAt::Interval => {
                    let te = if i + 1 < n { 0.5 * (t[i] + t[i + 1]) } else { t[i] + 0.5 * (t[i] - t[i - 1]) };
                    ((i + 1).saturating_sub(w / 2).min(n - w), te)
                }
            };
            let h = 0.5 * (t[s + w - 1] - t[s]);
            if !(h > 0.0) {
                return Err(Error::Invalid(format!("time stamps {} to {} do not increase", s, s + w - 1)));
            }
            // Scaled times in [-2, 2] keep the Vandermonde matrix V well conditioned.
            for (j, x) in tau.iter_mut().enumerate() {
                *x = (t[s + j] - te) / h;
            }
            let c = slope_coefficients(&tau, k).ok_or_else(|| {
                // The scaled times cluster: some steps are tiny beside the window's span.
                let steps = t[s..s + w].windows(2).map(|p| p[1] - p[0]);
                let (lo, hi) = steps.fold((f64::INFINITY, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
                Error::Invalid(format!(
                    "the time stamps of samples {s} to {} are too unevenly spaced to fit a polynomial (steps from \
                     {lo:.3e} s to {hi:.3e} s): a gap in the recording? split the file at the gap",
                    s + w - 1
                ))
            })?;
            // The slope as a weighted sum of the samples: weights V c, divided by the time scale.
            for (wj, &x) in weights.iter_mut().zip(&tau) {
                *wj = c[..=k].iter().rev().fold(0.0, |acc, &cm| acc * x + cm) / h;
            }
            let o = &mut out[i * p..(i + 1) * p];
            for (j, &wj) in weights.iter().enumerate() {
                let row = &values[(s + j) * p..(s + j + 1) * p];
                for (o, y) in o.iter_mut().zip(row) {
                    *o += wj * y;
                }
            }
        }
        Ok(out)
    }
}

/// Row 1 of `(VᵀV)⁻¹` for the Vandermonde matrix `V[j][m] = tau[j]^m`, `m ≤ order`: the
/// coefficients `c` with `V c` the weights of the least-squares slope at `tau = 0`. `VᵀV` is the
/// Hankel matrix of the power sums `Σ_j tau_j^(a+b)`, solved by a Cholesky factorisation on the
/// stack (no allocation per sample); `None` when it is not positive definite.
fn slope_coefficients(tau: &[f64], order: usize) -> Option<[f64; MAX_ORDER + 1]> {
    let m = order + 1;
    let mut sums = [0.0; 2 * MAX_ORDER + 1];
    for &x in tau {
        let mut pw = 1.0;
        for s in sums[..2 * order + 1].iter_mut() {
            *s += pw;
            pw *= x;
        }
    }
    // Cholesky factor L (lower, row-major) of the Gram matrix G[a][b] = sums[a + b].
    let mut l = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
    for a in 0..m {
        for b in 0..=a {
            let dot: f64 = (0..b).map(|k| l[a][k] * l[b][k]).sum();
            let v = sums[a + b] - dot;
            if a == b {
                if !(v > 0.0) {
                    return None;
                }
                l[a][a] = v.sqrt();
            } else {
                l[a][b] = v / l[b][b];
            }
        }
    }
    // G c = e1: forward (L y = e1), then backward (Lᵀ c = y).
    let mut c = [0.0; MAX_ORDER + 1];
    for a in 0..m {
        let e = if a == 1 { 1.0 } else { 0.0 };
        let dot: f64 = (0..a).map(|k| l[a][k] * c[k]).sum();
        c[a] = (e - dot) / l[a][a];
    }
    for a in (0..m).rev() {
        let dot: f64 = (a + 1..m).map(|k| l[k][a] * c[k]).sum();
        c[a] = (c[a] - dot) / l[a][a];
    }
    c.iter().all(|v| v.is_finite()).then_some(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn polynomials_up_to_the_order_are_differentiated_exactly_on_jittered_times() {
        let mut rng = crate::rng::stream(3, &[1]);
        let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.02 + rng.random_range(-0.004..0.004)).collect();
        // Two columns: a cubic and a line; order 3 must reproduce both derivatives.
        let values: Vec<f64> =
            t.iter().flat_map(|&s| [1.0 - 2.0 * s + 0.5 * s * s - 3.0 * s * s * s, 4.0 * s]).collect();
        let d = SavitzkyGolay::new(7, 3).unwrap().derivative(&t, &values, 2).unwrap();
        for (i, &s) in t.iter().enumerate() {
            assert!((d[2 * i] - (-2.0 + s - 9.0 * s * s)).abs() < 1e-9, "row {i}: {}", d[2 * i]);
            assert!((d[2 * i + 1] - 4.0).abs() < 1e-9);
        }
    }

    #[test]
    fn slope_weights_are_row_1_of_the_pseudo_inverse_of_the_vandermonde_matrix() {
        // independent: nalgebra's SVD pseudo-inverse of V, against the power-sum Cholesky
        let mut rng = crate::rng::stream(5, &[2]);
        for order in 1..=MAX_ORDER {
            for w in [order + 1, order + 2, 2 * order + 3, 41] {
                let mut tau: Vec<f64> = (0..w).map(|j| -1.0 + 2.0 * j as f64 / (w - 1) as f64).collect();
                for x in tau.iter_mut() {
                    *x += rng.random_range(-0.2..0.2) / w as f64;
                }
                let v = nalgebra::DMatrix::from_fn(w, order + 1, |j, m| tau[j].powi(m as i32));
                let pinv = v.clone().pseudo_inverse(1e-14).unwrap();
                let c = slope_coefficients(&tau, order).unwrap();
                for (j, &x) in tau.iter().enumerate() {
                    let ours = c[..=order].iter().rev().fold(0.0, |acc, &cm| acc * x + cm);
                    let want = pinv[(1, j)];
                    let tol = if order <= 4 { 1e-9 } else { 1e-5 };
                    assert!(
                        (ours - want).abs() <= tol * (1.0 + want.abs()),
                        "order {order}, w {w}, j {j}: {ours} vs {want}"
                    );
                }
            }
        }
        // clustered times: not positive definite
        assert!(slope_coefficients(&[0.0, 0.0, 0.0, 1.0], 3).is_none());
    }

    #[test]
    fn interval_velocity_of_an_euler_polyline_is_its_segment_slope() {
        // q_{k+1} = q_k + dt·u_k with slowly changing u_k: the derivative at the interval
        // midpoints recovers u_k to second order, the one at the samples only to first.
        let dt = 0.05;
        let u: Vec<f64> = (0..60).map(|k| (0.3 * k as f64 * dt).cos()).collect();
        let mut q = vec![0.0];
        for k in 0..59 {
            q.push(q[k] + dt * u[k]);
        }
        let t: Vec<f64> = (0..60).map(|k| k as f64 * dt).collect();
        let sg = SavitzkyGolay::default();
        let mid = sg.derivative_at(&t, &q, 1, VelocityAt::Interval).unwrap();
        let at = sg.derivative(&t, &q, 1).unwrap();
        let err = |d: &[f64]| (5..54).map(|k| (d[k] - u[k]).abs()).fold(0.0, f64::max);
        assert!(err(&mid) < 1e-5, "interval: {}", err(&mid));
        assert!(err(&at) > 1e-3, "sample: {}", err(&at));
    }

    #[test]
    fn bad_options_and_short_series_are_errors() {
        assert!(SavitzkyGolay::new(8, 3).is_err());
        assert!(SavitzkyGolay::new(3, 3).is_err());
        assert!(SavitzkyGolay::new(5, 0).is_err());
        let e = SavitzkyGolay::default().derivative(&[0.0, 1.0], &[0.0, 1.0], 1).unwrap_err();
        assert!(matches!(e, Error::InsufficientData(_)));
    }
}
