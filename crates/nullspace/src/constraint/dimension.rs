//! Choosing the constraint dimension `S` from the spectrum of `D` (docs/methods.md §3.1).
//!
//! Under a constraint of dimension `S`, every `v_n = Φ_A(x_n) u_n` is orthogonal to the `S` rows of
//! `Λ`, so `D` has `S` eigenvalues that are zero (noise-free data) or small (noisy data), then a
//! jump. The rule picks the largest relative gap `μ_{s+1} / μ_s` among the small eigenvalues, with
//! every eigenvalue below a noise floor counted as the floor (so that two rounding-level
//! eigenvalues never look like a gap).
//!
//! Observation noise `ε` in the actions adds `σ² Φ_A Φ_Aᵀ` to each term of `D`, so along a
//! constrained direction `λ` the eigenvalue is `σ² λᵀ M λ`, `M = mean_n Φ_A(x_n) Φ_A(x_n)ᵀ`: the
//! constrained eigenvalues of `D` spread with the geometry of `Φ_A` (a Jacobian's angular rows are
//! larger than its linear ones), and a weakly excited free direction can sit among them. The rule
//! therefore reads the *noise-whitened* spectrum, the generalised eigenvalues of `D w = μ M w`
//! ([`whitened_spectrum`]): there isotropic noise lifts every constrained eigenvalue to the same
//! `σ²`, and the constrained part of the spectrum is a tight cluster, which the rule bounds to
//! `cluster` times its smallest value (values below `cluster_floor · μ_max` counted as that
//! floor). On noise-free or policy-noise data the constrained eigenvalues stay at rounding level
//! either way.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Hyper-parameters of the automatic choice of `S`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DimensionRule {
    /// Eigenvalues below `noise_floor · μ_max` count as `noise_floor · μ_max`.
    pub noise_floor: f64,
    /// Only eigenvalues up to `small · μ_max` may end the constrained part of the spectrum.
    pub small: f64,
    /// The constrained part of the spectrum spans at most `cluster` times its smallest value
    /// (both raised to the floor): noise lifts the constrained eigenvalues of the whitened
    /// spectrum alike, so a direction this far above them carries signal.
    #[serde(default = "default_cluster")]
    pub cluster: f64,
    /// The cluster bound counts values below `cluster_floor · μ_max` as that floor: so small a
    /// value is rounding or differentiation error (velocities of recorded positions), which
    /// spreads over orders of magnitude rather than filling a cluster, and the largest gap alone
    /// decides.
    #[serde(default = "default_cluster_floor")]
    pub cluster_floor: f64,
}

fn default_cluster() -> f64 {
    10.0
}

fn default_cluster_floor() -> f64 {
    1e-5
}

impl Default for DimensionRule {
    fn default() -> Self {
        DimensionRule {
            noise_floor: 1e-9,
            small: 0.1,
            cluster: default_cluster(),
            cluster_floor: default_cluster_floor(),
        }
    }
}

/// The choice made from one spectrum, kept for reporting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionChoice {
    /// The chosen `S` (at least 1, at most `T − 1`).
    pub dim: usize,
    /// The relative gap `μ_{S+1} / μ_S` (after the floor) at the chosen `S`.
    pub gap: f64,
}

impl DimensionRule {
    /// Chooses `S ∈ [1, T−1]` from eigenvalues in ascending order (`T ≥ 2` of them): the
    /// largest of [`DimensionRule::gaps`] (the smallest `S` on a tie).
    pub fn choose(&self, ascending: &[f64]) -> DimensionChoice {
        let gaps = self.gaps(ascending);
        let mut best = DimensionChoice { dim: 1, gap: gaps.first().map_or(f64::NAN, |g| g.1) };
        for &(dim, gap) in &gaps[1.min(gaps.len())..] {
            if gap > best.gap {
                best = DimensionChoice { dim, gap };
            }
        }
        best
    }

    /// The candidates `(S, μ_{S+1}/μ_S)` (values raised to the noise floor) the rule compares:
    /// `S = 1`, then every `S` whose `μ_S` is still small (`≤ small · μ_max`) and inside the
    /// cluster bound. Empty for fewer than two values.
    pub fn gaps(&self, ascending: &[f64]) -> Vec<(usize, f64)> {
        let t = ascending.len();
        if t < 2 {
            return Vec::new();
        }
        let max = ascending[t - 1].max(f64::MIN_POSITIVE);
        let floor = self.noise_floor * max;
        let at = |k: usize| ascending[k].max(floor);
        let in_cluster = |k: usize| ascending[k].max(self.cluster_floor * max);
        let mut out = vec![(1, at(1) / at(0))];
        for s in 2..t {
            if ascending[s - 1] > self.small * max || in_cluster(s - 1) > self.cluster * in_cluster(0) {
                break;
            }
            out.push((s, at(s) / at(s - 1)));
        }
        out
    }
}

/// The generalised eigenvalues of `D w = μ M w` in ascending order, `M` the noise metric
/// `mean_n Φ_A(x_n) Φ_A(x_n)ᵀ` (module docs), regularised by `1e-6 · tr(M)/T` so that directions
/// `Φ_A` never reaches (where `D` vanishes too) read as constrained. Falls back to the eigenvalues
/// of `D` when `M` is zero or not positive definite.
pub fn whitened_spectrum(d: &DMatrix<f64>, m: &DMatrix<f64>) -> Vec<f64> {
    let t = d.nrows();
    let plain = || super::scatter::ascending_eigen(d).0;
    let trace = m.trace();
    if t == 0 || m.shape() != d.shape() || !(trace > 0.0) || !trace.is_finite() {
        return plain();
    }
    let reg = m + DMatrix::<f64>::identity(t, t) * (1e-6 * trace / t as f64);
    let Some(chol) = reg.cholesky() else {
        return plain();
    };
    // C = L⁻¹ D L⁻ᵀ has the generalised eigenvalues.
    let l = chol.l();
    let Some(li) = l.clone().try_inverse() else {
        return plain();
    };
    let c = &li * d * li.transpose();
    let c = (&c + c.transpose()) * 0.5;
    super::scatter::ascending_eigen(&c).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_jump_after_the_zero_cluster() {
        let r = DimensionRule::default();
        assert_eq!(r.choose(&[1e-18, 3e-17, 2e-16, 0.5, 1.0, 2.0]).dim, 3);
        assert_eq!(r.choose(&[1e-17, 0.3, 0.5, 1.0]).dim, 1);
        // noisy: small eigenvalues of order 1e-3, then signal
        assert_eq!(r.choose(&[1e-3, 2e-3, 0.2, 0.6, 1.0]).dim, 2);
        // a large gap among the large eigenvalues is not a constraint
        assert_eq!(r.choose(&[1e-4, 0.05, 0.15, 50.0]).dim, 1);
        // all but one eigenvalue zero: S = T − 1
        assert_eq!(r.choose(&[0.0, 0.0, 1e-20, 4.0]).dim, 3);
        // a noise cluster, then a weakly excited direction 12× above it, then signal: the weak
        // direction is not constrained although its gap is the smaller one
        assert_eq!(r.choose(&[3.5e-4, 3.8e-4, 4.3e-3, 7.2e-2, 0.12, 0.2]).dim, 2);
        // differentiation error of recorded velocities: three tiny values spread over three
        // orders of magnitude, then a jump of 10⁴ — the gap decides, not the cluster bound
        assert_eq!(r.choose(&[2.6e-10, 1.1e-9, 2.9e-7, 2.7e-3, 7.1e-2, 1.3]).dim, 3);
    }

    #[test]
    fn whitened_spectrum_is_the_generalised_one() {
        // D = diag(2, 8, 1), M = diag(1, 4, 0.5): every generalised eigenvalue is 2.
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2.0, 8.0, 1.0]));
        let m = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 4.0, 0.5]));
        for mu in whitened_spectrum(&d, &m) {
            assert!((mu - 2.0).abs() < 1e-5, "{mu}");
        }
        // A full M: μ solves det(D − μ M) = 0; check D w = μ M w for each via the smallest singular value.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.2, -0.3, 0.4, 2.0, 0.1, 0.0, -0.5, 1.5]);
        let m = &a * a.transpose();
        let d = DMatrix::from_row_slice(3, 3, &[3.0, 1.0, 0.5, 1.0, 2.0, 0.0, 0.5, 0.0, 1.0]);
        for mu in whitened_spectrum(&d, &m) {
            let s = (&d - &m * mu).svd(false, false).singular_values.min();
            assert!(s < 1e-5 * d.norm(), "μ = {mu}: σ_min = {s}");
        }
        // M = 0: the plain spectrum of D.
        let z = DMatrix::<f64>::zeros(3, 3);
        assert_eq!(whitened_spectrum(&d, &z), super::super::scatter::ascending_eigen(&d).0);
    }
}
