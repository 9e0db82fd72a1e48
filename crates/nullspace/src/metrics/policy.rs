//! Policy metrics NUPE, NCPE, NCCE (thesis eqs. 3.21–3.23, docs/methods.md §4.3), each normalised by the
//! variance `σ²_π` of the true policy over the evaluated samples ([`super::policy_variance`]).

use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVectorView};
use serde::{Deserialize, Serialize};

/// The three policy errors of a prediction on held-out samples; `None` where the data lack
/// what the metric needs (NUPE and the normalisation need `Pi`, NCPE needs `N` too).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PolicyErrors {
    /// Normalised unconstrained policy error `Σ‖π − π̃‖² / (N σ²_π)` (3.21).
    pub nupe: Option<f64>,
    /// Normalised constrained policy error `Σ‖Nπ − Nπ̃‖² / (N σ²_π)` (3.22), true `N`.
    pub ncpe: Option<f64>,
    /// Normalised constraint-consistency error `Σ‖u − ûûᵀπ̃‖² / (N σ²_π)` (3.23).
    pub ncce: Option<f64>,
    /// Mean (unnormalised) constraint-consistency error `Σ‖u − ûûᵀπ̃‖² / N`, available without `Pi`.
    pub cce: f64,
}

/// The constrained error `Σ_n ‖u_n − Ñ_n π̃_n‖²` of predictions `pi_hat` against the actions `u`
/// (both `N×Q` row-major) under the learnt projections `n_est`: the residual the LWCP objective
/// (thesis eq. 3.11) minimises, which needs no true policy.
pub fn constrained_residual(u: &[f64], pi_hat: &[f64], q: usize, n_est: &[DMatrix<f64>]) -> Result<f64> {
    if q == 0 || u.len() != pi_hat.len() || u.len() != n_est.len() * q || n_est.iter().any(|m| m.shape() != (q, q)) {
        return Err(Error::Shape(format!(
            "{} action values, {} predicted values and {} projections of {q}×{q} do not match",
            u.len(),
            pi_hat.len(),
            n_est.len()
        )));
    }
    Ok(u.chunks_exact(q)
        .zip(pi_hat.chunks_exact(q))
        .zip(n_est)
        .map(|((u, ph), ne)| (DVectorView::from_slice(u, q) - ne * DVectorView::from_slice(ph, q)).norm_squared())
        .sum())
}

/// `Σ_n ‖u_n − û_n û_nᵀ π̃_n‖²` (the NCCE numerator, thesis eq. 3.23) of `N×Q` row-major actions
/// and predictions; a zero action has no direction and contributes `‖u_n‖² = 0`.
pub fn consistency_sum(u: &[f64], pi_hat: &[f64], q: usize) -> f64 {
    u.chunks_exact(q)
        .zip(pi_hat.chunks_exact(q))
        .map(|(u, ph)| {
            let nu2: f64 = u.iter().map(|v| v * v).sum();
            if nu2 == 0.0 {
                return 0.0;
            }
            let c = u.iter().zip(ph).map(|(a, b)| a * b).sum::<f64>() / nu2;
            u.iter().map(|&ui| (ui - c * ui).powi(2)).sum::<f64>()
        })
        .sum()
}

impl PolicyErrors {
    /// An error when an error overflowed (finite predictions whose squares are infinite): the
    /// result would print as `inf` and be written as JSON `null`.
    fn check_finite(&self) -> Result<()> {
        let all = [Some(self.cce), self.nupe, self.ncpe, self.ncce];
        if all.iter().flatten().all(|v| v.is_finite()) {
            return Ok(());
        }
        Err(Error::NonFinite(
            "the policy errors overflow: the predictions π̃ are too large beside the data (their squares are \
             infinite); rescale the data and relearn the policy"
                .into(),
        ))
    }

    /// Errors of the predictions `pi_hat` (`N×Q` row-major) on `data`.
    pub fn evaluate(data: &Dataset, pi_hat: &[f64]) -> Result<Self> {
        let (n, q) = (data.len(), data.q);
        if pi_hat.len() != n * q {
            return Err(Error::Shape(format!("{} predicted values for {n} samples of {q} actions", pi_hat.len())));
        }
        if n == 0 {
            return Err(Error::InsufficientData("no samples to evaluate on".into()));
        }
        let cce_sum = consistency_sum(&data.u, pi_hat, q);
        let mut out = PolicyErrors { nupe: None, ncpe: None, ncce: None, cce: cce_sum / n as f64 };
        let Some(pi) = &data.pi else { return out.check_finite().map(|()| out) };
        let var = super::policy_variance(pi, q);
        if !(var > 0.0) {
            return Err(Error::InsufficientData(
                "the true policy does not vary over these samples (σ²_π = 0), so errors cannot be normalised".into(),
            ));
        }
        let norm = n as f64 * var;
        let nupe: f64 = pi.iter().zip(pi_hat).map(|(a, b)| (a - b).powi(2)).sum();
        out.nupe = Some(nupe / norm);
        out.ncce = Some(cce_sum / norm);
        if let Some(nm) = &data.n {
            let mut s = 0.0;
            for i in 0..n {
                let nn = &nm[i * q * q..(i + 1) * q * q];
                for r in 0..q {
                    let e: f64 = (0..q).map(|c| nn[r * q + c] * (pi[i * q + c] - pi_hat[i * q + c])).sum();
                    s += e * e;
                }
            }
            out.ncpe = Some(s / norm);
        }
        out.check_finite()?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_of_a_hand_computed_case() {
        // Q = 2, two samples; N = diag(1, 0) for both; π = (1, 0), (3, 2); σ²_π = 1 + 1 = 2
        let mut d = Dataset::from_states_actions(1, 2, vec![0.0, 1.0], vec![1.0, 0.0, 3.0, 0.0]).unwrap();
        d.pi = Some(vec![1.0, 0.0, 3.0, 2.0]);
        d.n = Some(vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let pi_hat = [1.0, 1.0, 2.0, 2.0];
        let e = PolicyErrors::evaluate(&d, &pi_hat).unwrap();
        // NUPE: (0 + 1) + (1 + 0) = 2 → 2/(2·2) = 0.5; NCPE: 0 + 1 = 1 → 0.25;
        // NCCE: û = e1, ûûᵀπ̃ = (1,0), (2,0) → ‖u − ·‖² = 0 + 1 → 0.25
        assert!((e.nupe.unwrap() - 0.5).abs() < 1e-15);
        assert!((e.ncpe.unwrap() - 0.25).abs() < 1e-15);
        assert!((e.ncce.unwrap() - 0.25).abs() < 1e-15);
        assert!((e.cce - 0.5).abs() < 1e-15);
        assert!(PolicyErrors::evaluate(&d, &pi_hat[..2]).is_err());
    }
}
