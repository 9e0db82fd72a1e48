//! Choosing a policy model by held-out error (docs/methods.md §4.4, `--model auto`): every candidate of one
//! documented family ([`family`]) × ridge ([`RIDGES`]) is scored by leave-one-constraint-group-out
//! cross-validation on the objective's own residual — the constrained error `Σ ‖u − Ñ π̃‖²` of
//! the left-out group under its learnt `Ñ` (LWCP), the inconsistency `Σ (‖u‖ − ûᵀπ̃)²` (LWCC),
//! or `Σ ‖u − π̃‖²` (DPL); no true `π` or `N` is used. The score is the summed held-out residual
//! over the summed `Σ ‖t‖²` of the left-out groups (1 for `π̃ = 0`). The lowest score wins;
//! every candidate within [`TIE`] of it is as good, and the one with the fewest parameters (then
//! the largest ridge) is taken.
//!
//! One scatter per candidate serves every fold and ridge: the normal equations are summed per
//! group ([`super::linear::GroupScatter`]), a fold's are the total minus the group's, and the
//! left-out residual is `θᵀH_kθ − 2θᵀg_k + c_k`. The RBF centres of a candidate are placed on all
//! the training states (inputs only; no action enters them).

use super::linear::{ridge_solve, scatter, total, LinearModel};
use super::objective::Method;
use super::parametric::{ParametricPolicy, ParametricSpec};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::DMatrix;

/// Relative ridges every candidate is scored with.
pub const RIDGES: [f64; 5] = [1e-9, 1e-7, 1e-5, 1e-3, 1e-1];

/// Candidates scoring within this fraction of the best are ties, decided for the simplest.
pub const TIE: f64 = 0.02;

/// The candidate family, the same for every data set; members that need task points are left
/// out when the data have none, and task-space members when `robot` does not match the actions.
pub fn family(data: &Dataset, robot: &Robot) -> Vec<ParametricSpec> {
    let mut specs: Vec<&str> = vec!["rbf:20"];
    if robot.dof() == data.q && data.p >= data.q {
        specs.extend([
            "task:J=joint,y=q,v=linear",
            "task:J=joint,y=q,v=rbf:20",
            "task:J=tool.xyz,y=tool-pose,v=rbf:20",
        ]);
        if data.task_points.is_some() {
            specs.extend([
                "task:J=tool.xy,y=point.tool.xy,v=rbf:50",
                "task:J=tool.xy,y=point.tool.xy,v=rbf:200",
                "task:J=tool.xyz,y=point.tool,v=rbf:100",
                "task:J=base.xy,y=point.base.xy,v=rbf:100",
            ]);
        }
    }
    specs.iter().map(|s| s.parse().expect("the family's specs parse")).collect()
}

/// One scored candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// The model.
    pub spec: ParametricSpec,
    /// Its ridge.
    pub ridge: f64,
    /// Number of parameters.
    pub parameters: usize,
    /// Cross-validated relative residual (see the module docs).
    pub score: f64,
}

/// The outcome of a selection: every candidate's score, the choice, and the chosen model fitted
/// on all the data.
#[derive(Debug, Clone)]
pub struct Selection {
    /// Every (model, ridge) scored, in family order.
    pub table: Vec<Scored>,
    /// Index of the choice in `table`.
    pub chosen: usize,
    /// The chosen model fitted on every group.
    pub policy: ParametricPolicy,
}

/// Scores `family` on `data` (at least two constraint groups) and fits the choice on all of it.
/// `projections` are the learnt `Ñ_n` (LWCP); RBF centres use `seed`.
pub fn select(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    method: Method,
    robot: &Robot,
    family: &[ParametricSpec],
    seed: u64,
) -> Result<Selection> {
    data.validate()?;
    let groups = data.groups().len();
    if groups < 2 {
        return Err(Error::InsufficientData(format!(
            "model selection leaves out one constraint group at a time and needs at least two; the data have {groups}"
        )));
    }
    if family.is_empty() {
        return Err(Error::Invalid("no candidate models to select from".into()));
    }
    let mut table = Vec::new();
    let mut fitted = Vec::new();
    for spec in family {
        let model = spec.build(data, robot, seed)?;
        let sc = scatter(&model, method, data, projections, 1e-9)?;
        let all = total(&sc, None);
        for &ridge in &RIDGES {
            let (mut res, mut base) = (0.0, 0.0);
            for k in 0..sc.len() {
                let rest = total(&sc, Some(k));
                let theta = ridge_solve(&rest.h, &rest.g, ridge);
                res += sc[k].residual(&theta);
                base += sc[k].c;
            }
            let score = if base > 0.0 { res / base } else { f64::NAN };
            table.push(Scored { spec: spec.clone(), ridge, parameters: model.dim(), score });
            fitted.push((model.clone(), ridge_solve(&all.h, &all.g, ridge)));
        }
    }
    let best = table.iter().map(|s| s.score).filter(|s| s.is_finite()).fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return Err(Error::InsufficientData("no candidate model could be scored on these data".into()));
    }
    let chosen = (0..table.len())
        .filter(|&i| table[i].score <= best * (1.0 + TIE))
        .min_by(|&a, &b| {
            (table[a].parameters, -table[a].ridge).partial_cmp(&(table[b].parameters, -table[b].ridge)).expect("finite")
        })
        .expect("the best is among them");
    let (model, theta) = fitted.swap_remove(chosen);
    let policy = ParametricPolicy { method, ridge: table[chosen].ridge, model, theta: theta.as_slice().to_vec() };
    Ok(Selection { table, chosen, policy })
}
