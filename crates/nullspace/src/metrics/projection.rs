//! Projection metrics NPPE and NPOE (thesis eqs. 3.24, 3.25; docs/methods.md §3.3).
//!
//! Both are normalised by `σ²_π` ([`super::policy_variance`]) of the evaluated samples. NPOE needs
//! only observations, but its normaliser needs the true policy: when the data hold no `Pi` (real
//! recordings), `σ²` is the same statistic computed on the observed actions `U` instead
//! (`Σ_d Var_d(u)`), reported as such ([`Normaliser::Actions`]).

use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVectorView};
use serde::{Deserialize, Serialize};

/// Which variance normalised an NPOE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normaliser {
    /// `σ²_π` of the true policy (the thesis' definition).
    Policy,
    /// `Σ_d Var_d(u)` of the observed actions, used when the data hold no `Pi`.
    Actions,
}

/// NPPE and NPOE of estimated projections on one set of samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProjectionErrors {
    /// NPPE (eq. 3.24), when the data hold `Pi` and `N`.
    pub nppe: Option<f64>,
    /// NPOE (eq. 3.25).
    pub npoe: f64,
    /// The variance NPOE was divided by.
    pub normaliser: Normaliser,
}

fn check_len(data: &Dataset, n_est: &[DMatrix<f64>]) -> Result<()> {
    if n_est.len() != data.len() {
        return Err(Error::Shape(format!("{} estimated projections for {} samples", n_est.len(), data.len())));
    }
    if let Some(k) = n_est.iter().position(|m| m.shape() != (data.q, data.q)) {
        return Err(Error::Shape(format!(
            "estimated projection {k} is {:?}, expected {q}×{q}",
            n_est[k].shape(),
            q = data.q
        )));
    }
    if data.is_empty() {
        return Err(Error::InsufficientData("no samples to evaluate".into()));
    }
    Ok(())
}

fn normalise(sum: f64, n: usize, var: f64, what: &str) -> Result<f64> {
    if !(var > 0.0) {
        return Err(Error::InsufficientData(format!(
            "the {what} has zero variance over the evaluated samples, so the error cannot be normalised"
        )));
    }
    Ok(sum / (n as f64 * var))
}

/// NPPE `= Σ_n ‖N_n π_n − Ñ_n π_n‖² / (N σ²_π)` (thesis eq. 3.24); needs `Pi` and `N` in `data`.
pub fn nppe(data: &Dataset, n_est: &[DMatrix<f64>]) -> Result<f64> {
    check_len(data, n_est)?;
    let pi = data
        .pi
        .as_ref()
        .ok_or_else(|| Error::Invalid("NPPE needs the true policy Pi, which the data do not hold".into()))?;
    if data.n.is_none() {
        return Err(Error::Invalid("NPPE needs the true projections N, which the data do not hold".into()));
    }
    let q = data.q;
    let mut sum = 0.0;
    for (i, ne) in n_est.iter().enumerate() {
        let p = DVectorView::from_slice(&pi[i * q..(i + 1) * q], q);
        let nt = data.projection(i).unwrap_or_else(|| DMatrix::identity(q, q));
        sum += (nt * p - ne * p).norm_squared();
    }
    normalise(sum, data.len(), super::policy_variance(pi, q), "true policy Pi")
}

/// NPOE `= Σ_n ‖u_n − Ñ_n u_n‖² / (N σ²)` (thesis eq. 3.25), `σ²` from `Pi` when present, else
/// from `U` (see the module doc); returns the value and the normaliser used.
pub fn npoe(data: &Dataset, n_est: &[DMatrix<f64>]) -> Result<(f64, Normaliser)> {
    check_len(data, n_est)?;
    let q = data.q;
    let sum = observation_residual(&data.u, q, n_est)?;
    match &data.pi {
        Some(pi) => {
            Ok((normalise(sum, data.len(), super::policy_variance(pi, q), "true policy Pi")?, Normaliser::Policy))
        }
        None => Ok((
            normalise(sum, data.len(), super::policy_variance(&data.u, q), "observed action U")?,
            Normaliser::Actions,
        )),
    }
}

/// The NPOE numerator `Σ_n ‖u_n − Ñ_n u_n‖²` (thesis eq. 3.25) of the actions `u` (`N×Q`
/// row-major) under the projections `n_est` (one `Q×Q` per action).
pub fn observation_residual(u: &[f64], q: usize, n_est: &[DMatrix<f64>]) -> Result<f64> {
    if q == 0 || u.len() != n_est.len() * q || n_est.iter().any(|m| m.shape() != (q, q)) {
        return Err(Error::Shape(format!("{} action values for {} projections of {q}×{q}", u.len(), n_est.len())));
    }
    Ok(u.chunks_exact(q)
        .zip(n_est)
        .map(|(u, ne)| {
            let u = DVectorView::from_slice(u, q);
            (u - ne * u).norm_squared()
        })
        .sum())
}

/// NPOE, and NPPE where the data hold `Pi` and `N`.
pub fn projection_errors(data: &Dataset, n_est: &[DMatrix<f64>]) -> Result<ProjectionErrors> {
    let (npoe, normaliser) = npoe(data, n_est)?;
    let nppe = if data.pi.is_some() && data.n.is_some() { Some(nppe(data, n_est)?) } else { None };
    Ok(ProjectionErrors { nppe, npoe, normaliser })
}

/// Whether `data` hold the truth NPPE needs (`Pi` and `N`), after checking their shapes; the
/// vectors to project for [`projected_errors`] are then `U` and `Pi`, else `U` alone.
pub fn check_truth(data: &Dataset) -> Result<bool> {
    if data.is_empty() {
        return Err(Error::InsufficientData("no samples to evaluate".into()));
    }
    let q = data.q;
    if let Some(nn) = &data.n {
        if nn.len() != data.len() * q * q {
            return Err(Error::Shape(format!("N holds {} values, not {} samples of {q}×{q}", nn.len(), data.len())));
        }
    }
    if let Some(pi) = &data.pi {
        if pi.len() != data.len() * q {
            return Err(Error::Shape(format!("Pi holds {} values, not {} samples of {q}", pi.len(), data.len())));
        }
    }
    Ok(data.pi.is_some() && data.n.is_some())
}

/// NPOE (eq. 3.25) from the projected actions `Ñ_n u_n` (`nu`, `N×Q` row-major), and NPPE
/// (eq. 3.24) from the projected true policy `Ñ_n π_n` (`npi`) where given and the data hold
/// `Pi` and `N` (see [`check_truth`]): the metrics of an estimate that projects vectors without
/// forming `Ñ_n` (e.g. `ConstraintModel::project`).
pub fn projected_errors(data: &Dataset, nu: &[f64], npi: Option<&[f64]>) -> Result<ProjectionErrors> {
    let with_truth = check_truth(data)?;
    let q = data.q;
    if nu.len() != data.u.len() || npi.is_some_and(|v| v.len() != data.u.len()) {
        return Err(Error::Shape(format!("projected vectors do not describe the {} samples of Q = {q}", data.len())));
    }
    let obs: f64 = data.u.iter().zip(nu).map(|(a, b)| (a - b) * (a - b)).sum();
    let nppe = match (&data.pi, &data.n, npi, with_truth) {
        (Some(pi), Some(nn), Some(npi), true) => {
            let mut sum = 0.0;
            for i in 0..data.len() {
                let p = &pi[i * q..(i + 1) * q];
                let est = &npi[i * q..(i + 1) * q];
                for r in 0..q {
                    let row = &nn[(i * q + r) * q..(i * q + r + 1) * q];
                    let np: f64 = row.iter().zip(p).map(|(a, b)| a * b).sum();
                    sum += (np - est[r]).powi(2);
                }
            }
            Some(normalise(sum, data.len(), super::policy_variance(pi, q), "true policy Pi")?)
        }
        _ => None,
    };
    let (npoe, normaliser) = match &data.pi {
        Some(pi) => (normalise(obs, data.len(), super::policy_variance(pi, q), "true policy Pi")?, Normaliser::Policy),
        None => {
            (normalise(obs, data.len(), super::policy_variance(&data.u, q), "observed action U")?, Normaliser::Actions)
        }
    };
    Ok(ProjectionErrors { nppe, npoe, normaliser })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two samples in 2-D under the constraint "x-coordinate held": N = diag(0, 1).
    fn toy() -> Dataset {
        let mut d = Dataset::from_states_actions(1, 2, vec![0.0, 1.0], vec![0.0, 2.0, 0.0, -1.0]).unwrap();
        d.pi = Some(vec![1.0, 2.0, 3.0, -1.0]);
        d.n = Some(vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        d
    }

    #[test]
    fn exact_projection_scores_zero_and_identity_scores_by_hand() {
        let d = toy();
        let truth: Vec<DMatrix<f64>> = (0..2).map(|i| d.projection(i).unwrap()).collect();
        let e = projection_errors(&d, &truth).unwrap();
        assert_eq!((e.nppe, e.npoe), (Some(0.0), 0.0));
        // Ñ = I: NPPE = (1² + 3²) / (2 σ²), σ² = Var(1,3) + Var(2,−1) = 1 + 2.25.
        let eye = vec![DMatrix::identity(2, 2); 2];
        let e = projection_errors(&d, &eye).unwrap();
        assert!((e.nppe.unwrap() - 10.0 / (2.0 * 3.25)).abs() < 1e-15);
        assert_eq!(e.npoe, 0.0);
        // Ñ = 0: NPOE = (4 + 1) / (2 σ²).
        let zero = vec![DMatrix::zeros(2, 2); 2];
        assert!((npoe(&d, &zero).unwrap().0 - 5.0 / 6.5).abs() < 1e-15);
        // without Pi the actions normalise: Var(0,0) + Var(2,−1) = 2.25
        let mut d2 = d.clone();
        d2.pi = None;
        let (v, who) = npoe(&d2, &zero).unwrap();
        assert_eq!(who, Normaliser::Actions);
        assert!((v - 5.0 / 4.5).abs() < 1e-15);
        assert!(nppe(&d2, &zero).is_err());
        assert!(npoe(&d, &zero[..1]).is_err());
    }
}
