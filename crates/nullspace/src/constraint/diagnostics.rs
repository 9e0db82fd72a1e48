//! What a user needs to know about a fitted constraint model beyond its errors: per group, the
//! rank of its actions, whether `S` was clear-cut in the spectrum it was read from, and, across
//! groups, the directions constrained in every group (where no policy can be learnt: every
//! demonstration's null space misses them).
//!
//! - **Rank** `r` of a group's actions, read from the spectrum of `Σ u uᵀ / N` by the same gap
//!   rule as `S` (`DimensionRule`): `r = Q − s` when the rule finds `s` small values behind a gap
//!   of at least [`CLEAR_GAP`] (noise-level directions do not count), else `r = Q`. Under a
//!   constraint of dimension `S` (on `Φ_A = I`), `r ≤ Q − S`;
//!   when `r < Q − r` the actions leave more directions unexcited than they excite, and every
//!   unexcited direction reads as constrained: `S` is then an upper bound, not a finding (a
//!   warning says so; straight-line demonstrations on a plane, `r = 1`, `Q = 3`, give `S = 2`).
//! - **S**: with `S` chosen from a spectrum, the gap `μ_{S+1}/μ_S` that decided it
//!   (`DimensionRule::gaps`) and the runner-up. `S` is *ambiguous* when the decisive gap is below
//!   [`CLEAR_GAP`] or the runner-up's gap is within a factor [`CLEAR_GAP`] of it; the warning names
//!   the runner-up `S`.
//! - **Common directions** (groups with a fixed `Λ̃` on the same kind of `Φ_A` with the same `T`,
//!   two or more of them): the unit vectors `v` (in the `T`-space of `Φ_A`) in the row space of
//!   every `Λ̃_g`, the eigenvectors of `Σ_g Λ̃_g⁺Λ̃_g` with eigenvalue `G` (to `10⁻⁶ G`).

use super::dimension::DimensionRule;
use super::features::PhiSpec;
use super::model::{ConstraintModel, GroupLambda};
use crate::data::Dataset;
use crate::error::Result;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A decisive gap must be at least this large, and this many times the runner-up's.
pub const CLEAR_GAP: f64 = 10.0;

/// Diagnostics of one group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupDiagnostics {
    /// The group's label.
    pub constraint: i64,
    /// Rank of its actions.
    pub rank: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// The fitted `S`.
    pub dim: usize,
    /// With `S` chosen: the gap `μ_{S+1}/μ_S` that decided it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<f64>,
    /// With `S` chosen: the runner-up `S` and its gap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alternative: Option<(usize, f64)>,
    /// `S` clear-cut (given, or chosen by a decisive gap).
    pub clear: bool,
    /// Warnings, one sentence each.
    pub warnings: Vec<String>,
}

/// Diagnostics of a model on the data it was fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Diagnostics {
    /// Per group, in label order.
    pub groups: Vec<GroupDiagnostics>,
    /// Unit directions (in the `T`-space of `Φ_A`, `phi`) constrained in every group; `None`
    /// when the groups cannot be compared (RBF or state-dependent angles, different `Φ_A`, one
    /// group).
    pub common: Option<CommonDirections>,
}

/// Directions constrained in every group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommonDirections {
    /// The `Φ_A` the directions live in (`identity`: directions of the actions themselves).
    pub phi: PhiSpec,
    /// The directions, each of length `T`.
    pub directions: Vec<Vec<f64>>,
}

/// Rank of the actions of the samples `idx` above their noise level (module docs).
pub fn action_rank(data: &Dataset, idx: &[usize], rule: &DimensionRule) -> usize {
    let q = data.q;
    let mut s = DMatrix::<f64>::zeros(q, q);
    for &i in idx {
        let u = data.u_view(i);
        s += u * u.transpose();
    }
    rank_of_scatter(&(s / idx.len().max(1) as f64), rule)
}

/// Rank of actions whose mean `u uᵀ` is `s` (`Q×Q`), above their noise level (module docs).
pub fn rank_of_scatter(s: &DMatrix<f64>, rule: &DimensionRule) -> usize {
    let q = s.nrows();
    let (values, _) = super::scatter::ascending_eigen(s);
    if q < 2 || !(values[q - 1] > 0.0) {
        return 0;
    }
    let c = rule.choose(&values);
    if c.gap >= CLEAR_GAP {
        q - c.dim
    } else {
        q
    }
}

/// The diagnostics of `model` on `data` (module docs); `rule` is the one `S` was chosen by.
pub fn diagnose(model: &ConstraintModel, data: &Dataset, rule: &DimensionRule) -> Result<Diagnostics> {
    let all = data.groups();
    diagnose_with(model, rule, |label| all.get(&label).map(|idx| action_rank(data, idx, rule)))
}

/// [`diagnose`] with the rank of each group's actions given by `rank` (`None`: a group the data
/// do not hold, left out), e.g. from summed statistics.
pub fn diagnose_with(
    model: &ConstraintModel,
    rule: &DimensionRule,
    rank: impl Fn(i64) -> Option<usize>,
) -> Result<Diagnostics> {
    let mut groups = Vec::new();
    for g in &model.groups {
        let Some(rank) = rank(g.constraint) else { continue };
        let q = model.q;
        let mut warnings = Vec::new();
        let (mut gap, mut alternative, mut clear) = (None, None, true);
        if g.dim_auto {
            let spectrum = g.dim_spectrum.as_ref().unwrap_or(&g.eigenvalues);
            let mut gaps = rule.gaps(spectrum);
            gap = gaps.iter().find(|c| c.0 == g.dim).map(|c| c.1);
            gaps.retain(|c| c.0 != g.dim);
            alternative = gaps.into_iter().max_by(|a, b| a.1.total_cmp(&b.1));
            if let Some(best) = gap {
                clear = best >= CLEAR_GAP && alternative.is_none_or(|a| a.1 * CLEAR_GAP <= best);
                if !clear {
                    let alt = alternative
                        .map_or(String::new(), |(s, a)| format!("; S = {s} (gap {a:.3}×) fits it nearly as well"));
                    warnings.push(format!(
                        "group {}: S = {} is not clear-cut in the spectrum it was read from (gap {best:.3}×){alt}; give --dim if you know it",
                        g.constraint, g.dim
                    ));
                }
            }
        }
        if 2 * rank < q {
            warnings.push(format!(
                "group {}: its actions span only {rank} of Q = {q} directions, so every unexcited direction reads as constrained: S = {} is an upper bound (demonstrations moving in more directions would tell)",
                g.constraint, g.dim
            ));
        }
        groups.push(GroupDiagnostics {
            constraint: g.constraint,
            rank,
            q,
            dim: g.dim,
            gap,
            alternative,
            clear,
            warnings,
        });
    }
    Ok(Diagnostics { groups, common: common_directions(model) })
}

/// The directions in the row space of every group's fixed `Λ̃` (module docs).
fn common_directions(model: &ConstraintModel) -> Option<CommonDirections> {
    let first = model.groups.first()?;
    if model.groups.len() < 2
        || matches!(first.phi, PhiSpec::Rbf(_))
        || model.groups.iter().any(|g| g.phi != first.phi || g.t != first.t || g.dim == 0)
    {
        return None;
    }
    let t = first.t;
    let mut sum = DMatrix::<f64>::zeros(t, t);
    for g in &model.groups {
        let GroupLambda::Fixed(l) = g.lambda_at() else { return None };
        let p = DMatrix::identity(t, t) - crate::linalg::null_space_projection(&l);
        sum += p;
    }
    let n = model.groups.len() as f64;
    let e = crate::linalg::symmetric_eigen(&sum)?;
    let directions = (0..t)
        .filter(|&k| e.eigenvalues[k] >= n * (1.0 - 1e-6))
        .map(|k| e.eigenvectors.column(k).iter().copied().collect())
        .collect();
    Some(CommonDirections { phi: first.phi, directions })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::{ClosedForm, ConstraintEstimator, ConstraintOptions, PhiSpec};

    /// Straight lines on the plane z = 0 (Q = 3), one direction per group: S = 2 with a warning;
    /// z is constrained in every group.
    #[test]
    fn straight_lines_on_a_plane_warn_and_share_the_normal() {
        let mut x = Vec::new();
        let mut u = Vec::new();
        let mut labels = Vec::new();
        for (g, dir) in [[1.0, 0.0, 0.0], [0.6, 0.8, 0.0]].iter().enumerate() {
            for i in 0..50 {
                let s = i as f64 * 0.02;
                x.extend([s * dir[0], s * dir[1], 0.0]);
                u.extend(dir.iter().map(|d| d * (1.0 + 0.1 * (i as f64).sin())));
                labels.push(g as i64);
            }
        }
        let mut data = Dataset::from_states_actions(3, 3, x, u).unwrap();
        data.labels.constraint = labels;
        let model = ClosedForm::new(ConstraintOptions::with_phi(PhiSpec::Identity)).fit(&data).unwrap();
        let d = diagnose(&model, &data, &DimensionRule::default()).unwrap();
        for g in &d.groups {
            assert_eq!((g.rank, g.dim), (1, 2));
            assert!(g.warnings.iter().any(|w| w.contains("upper bound")), "{:?}", g.warnings);
        }
        let common = d.common.unwrap();
        assert_eq!(common.directions.len(), 1);
        assert!((common.directions[0][2].abs() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn an_ambiguous_spectrum_names_the_alternative() {
        let rule = DimensionRule::default();
        // Gaps 3× at S = 1 and 4× at S = 2: S = 2 chosen, S = 1 nearly as good.
        let spectrum = [1e-3, 3e-3, 1.2e-2, 0.5, 1.0];
        assert_eq!(rule.choose(&spectrum).dim, 2);
        let gaps = rule.gaps(&spectrum);
        assert_eq!(gaps[0].0, 1);
        assert!((gaps[0].1 - 3.0).abs() < 1e-12 && (gaps[1].1 - 4.0).abs() < 1e-12);
    }
}
