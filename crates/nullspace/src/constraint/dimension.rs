//! Choosing the constraint dimension `S` from the spectrum of `D` (SPEC §3.1).
//!
//! Under a constraint of dimension `S`, every `v_n = Φ_A(x_n) u_n` is orthogonal to the `S` rows of
//! `Λ`, so `D` has `S` eigenvalues that are zero (noise-free data) or small (noisy data), then a
//! jump. The rule picks the largest relative gap `μ_{s+1} / μ_s` among the small eigenvalues, with
//! every eigenvalue below a noise floor counted as the floor (so that two rounding-level
//! eigenvalues never look like a gap).

use serde::{Deserialize, Serialize};

/// Hyper-parameters of the automatic choice of `S`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DimensionRule {
    /// Eigenvalues below `noise_floor · μ_max` count as `noise_floor · μ_max`.
    pub noise_floor: f64,
    /// Only eigenvalues up to `small · μ_max` may end the constrained part of the spectrum.
    pub small: f64,
}

impl Default for DimensionRule {
    fn default() -> Self {
        DimensionRule { noise_floor: 1e-9, small: 0.1 }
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
    /// Chooses `S ∈ [1, T−1]` from eigenvalues in ascending order (`T ≥ 2` of them).
    pub fn choose(&self, ascending: &[f64]) -> DimensionChoice {
        let t = ascending.len();
        if t < 2 {
            return DimensionChoice { dim: 1, gap: f64::NAN };
        }
        let max = ascending[t - 1].max(f64::MIN_POSITIVE);
        let floor = self.noise_floor * max;
        let at = |k: usize| ascending[k].max(floor);
        let mut best = DimensionChoice { dim: 1, gap: at(1) / at(0) };
        for s in 2..t {
            if ascending[s - 1] > self.small * max {
                break;
            }
            let gap = at(s) / at(s - 1);
            if gap > best.gap {
                best = DimensionChoice { dim: s, gap };
            }
        }
        best
    }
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
    }
}
