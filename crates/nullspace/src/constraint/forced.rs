//! The closed form on forced actions (SPEC §3.1, "forced action"): when the observed action holds a
//! task-space part, `u_full = A⁺b + Nπ`, and the task is linear in known features,
//! `b(x) = W_b Φ_b(x)`, then `A u_full = b` gives `[Λ  W_b] h_n = 0` with
//! `h_n = [Φ_A(x_n) u_full,n ; −Φ_b(x_n)]`. The smallest left singular vectors of `[h_1 … h_N]`
//! (the smallest eigenvectors of `Σ h_n h_nᵀ`) give `[Λ̃ W̃_b]`; their first `T` columns give `Λ̃`.

use super::closed_form::smallest_rows;
use super::features::FeatureMap;
use super::model::{ConstraintGroup, ConstraintModel, Method, Normalisation};
use super::scatter::scatter;
use super::{check_group, select_groups, ConstraintOptions};
use crate::data::Dataset;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// The forced-action estimator; `ForcedAction::new(options).fit(&data, phi_b, r)`.
#[derive(Debug, Clone, Default)]
pub struct ForcedAction {
    /// Its options (`phi` must be `Data` or `Identity`).
    pub options: ConstraintOptions,
}

impl ForcedAction {
    /// An estimator with these options.
    pub fn new(options: ConstraintOptions) -> Self {
        ForcedAction { options }
    }

    /// Fits every selected group from `data.u_full` and the task features `phi_b` (`N×R`
    /// row-major, one row `Φ_b(x_n)` per sample).
    pub fn fit(&self, data: &Dataset, phi_b: &[f64], r: usize) -> Result<ConstraintModel> {
        if r == 0 || phi_b.len() != data.len() * r {
            return Err(Error::Shape(format!(
                "task features hold {} values but {} samples × R = {r} are needed",
                phi_b.len(),
                data.len()
            )));
        }
        if let Some(k) = phi_b.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("task features of sample {} hold {}", k / r, phi_b[k])));
        }
        let u_full = data.u_full.as_ref().ok_or_else(|| {
            Error::Invalid(
                "the forced-action estimator needs the full actions U_full, which the data do not hold".into(),
            )
        })?;
        let o = &self.options;
        let robot = o.robot_or_default();
        let map = o.feature_map(data, &robot).map_err(|_| {
            Error::Invalid(
                "the forced-action estimator takes Phi_A from the data, a robot Jacobian or the identity".into(),
            )
        })?;
        map.check_dims(data.p, data.q)?;
        let (q, t) = (data.q, map.rows(data.q));
        // The checks see U_full as the observed actions.
        let mut probe = data.clone();
        probe.u = u_full.clone();
        let groups = select_groups(data, o.groups.as_deref())?;
        // Only a data-Φ_A map reads the file's matrices (whose row count is that map's T).
        let given = data.phi_a.as_ref().filter(|_| matches!(map, FeatureMap::Data { .. })).map(|(_, v)| v.as_slice());
        let fitted: Vec<ConstraintGroup> = groups
            .par_iter()
            .map(|(label, idx)| {
                check_group(&probe, *label, idx, &o.phi, t, o.dim)?;
                if idx.len() < t + r {
                    return Err(Error::InsufficientData(format!(
                        "group {label} has {} samples but [Phi_A u_full; -Phi_b] has T + R = {} rows",
                        idx.len(),
                        t + r
                    )));
                }
                let d = scatter(idx.len(), t + r, |j, out| {
                    let i = idx[j];
                    let phi = given.map(|v| &v[i * t * q..(i + 1) * t * q]);
                    map.apply(data.x(i), phi, &u_full[i * q..(i + 1) * q], &mut out[..t]);
                    for (o, &b) in out[t..].iter_mut().zip(&phi_b[i * r..(i + 1) * r]) {
                        *o = -b;
                    }
                }) / idx.len() as f64;
                let (rows, eigenvalues, dim) = smallest_rows(&d, o.dim, &o.rule);
                // Keep the first T columns and re-orthonormalise them: Ñ depends only on their row space.
                let head = DMatrix::from_fn(dim, t, |a, c| rows[a][c]);
                let svd = head.svd(false, true);
                let smax = svd.singular_values.max();
                if svd.singular_values.iter().any(|&s| s <= 1e-8 * smax.max(f64::MIN_POSITIVE)) || smax == 0.0 {
                    return Err(Error::InsufficientData(format!(
                        "group {label}: the task features explain the forced actions without any constraint; \
                         the first T columns of the left singular vectors are rank deficient"
                    )));
                }
                let vt = svd.v_t.as_ref().ok_or_else(|| Error::Invalid("SVD without V".into()))?;
                let lambda = (0..dim).map(|a| vt.row(a).iter().copied().collect()).collect();
                Ok(ConstraintGroup {
                    constraint: *label,
                    dim,
                    lambda,
                    eigenvalues,
                    phi: map.kind(),
                    t,
                    samples: idx.len(),
                    method: Method::ForcedAction,
                    dim_auto: o.dim.is_none(),
                    normalisation: Normalisation::Orthonormal,
                    rbf: None,
                    ridge: None,
                    dim_spectrum: None,
                    baseline: None,
                    angle_rbf: None,
                })
            })
            .collect::<Result<_>>()?;
        let model_robot = o.model_robot();
        ConstraintModel::new(data.p, data.q, model_robot, fitted)
    }
}
