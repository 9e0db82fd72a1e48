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

use super::fields::FieldOptions;
use super::file::Policy;
use super::learner::PolicyLearner;
use super::linear::{ridge_solve_free, scatter, total, LinearModel};
use super::objective::{Method, Solver};
use super::parametric::{ParametricModel, ParametricPolicy, ParametricSpec};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::borrow::Cow;
use std::fmt;

/// How the cross-validation's folds were formed: by constraint group where the data have two or
/// more, else by trajectory (the `pose`, `trajectory` labels), else by [`BLOCKS`] contiguous
/// blocks of samples ([`folds`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Folds {
    /// One fold per constraint group (this many).
    Constraints(usize),
    /// One constraint group: one fold per trajectory.
    Trajectories(usize),
    /// Neither group nor trajectory labels: contiguous blocks of samples in file order.
    Blocks(usize),
}

impl fmt::Display for Folds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Folds::Constraints(n) => write!(f, "leave one constraint group out ({n} folds)"),
            Folds::Trajectories(n) => {
                write!(f, "one constraint group in the data: leave one trajectory out ({n} folds)")
            }
            Folds::Blocks(n) => write!(
                f,
                "no constraint groups or trajectories in the data: leave out one of {n} contiguous blocks of samples"
            ),
        }
    }
}

/// Contiguous blocks of samples the selection leaves out one at a time when the data have
/// neither two constraint groups nor two trajectories.
pub const BLOCKS: usize = 5;

/// `data` with its `constraint` labels replaced by the cross-validation's folds, and how they
/// were formed: unchanged (borrowed) with two or more constraint groups; else one label per
/// (pose, trajectory); else [`BLOCKS`] contiguous blocks (fewer with fewer samples). An error
/// with fewer than two samples.
pub fn folds(data: &Dataset) -> Result<(Cow<'_, Dataset>, Folds)> {
    let groups = data.groups().len();
    if groups >= 2 {
        return Ok((Cow::Borrowed(data), Folds::Constraints(groups)));
    }
    let n = data.len();
    if n < 2 {
        return Err(Error::InsufficientData(format!(
            "model selection leaves out part of the data and needs at least two samples; the data have {n}"
        )));
    }
    let l = &data.labels;
    let mut seen: std::collections::BTreeMap<(i64, i64), i64> = std::collections::BTreeMap::new();
    let traj: Vec<i64> = (0..n)
        .map(|i| {
            let next = seen.len() as i64;
            *seen.entry((l.pose[i], l.trajectory[i])).or_insert(next)
        })
        .collect();
    let mut out = data.clone();
    if seen.len() >= 2 {
        out.labels.constraint = traj;
        return Ok((Cow::Owned(out), Folds::Trajectories(seen.len())));
    }
    let blocks = BLOCKS.min(n);
    out.labels.constraint = (0..n).map(|i| (i * blocks / n) as i64).collect();
    Ok((Cow::Owned(out), Folds::Blocks(blocks)))
}

/// Relative ridges every candidate is scored with.
pub const RIDGES: [f64; 5] = [1e-9, 1e-7, 1e-5, 1e-3, 1e-1];

/// Candidates scoring within this fraction of the best are ties, decided for the simplest. Small:
/// on noisy data the score has a floor (the noise's share of `Σ ‖t‖²`, 0.13–0.18 on fig-3.8 at
/// 20 % policy noise) and the candidates differ by 1–3 % above it, so a tie of 2 % (the value
/// before) spanned models whose held-out errors differed tenfold (docs/policy.md).
pub const TIE: f64 = 1e-3;

/// Relative eigenvalue cut-offs of the local linear candidates' solves (docs/methods.md §4.2),
/// scored by the same cross-validation: exact where the data determine the models (a policy of
/// that exact form is reproduced to rounding), the thesis' default where dropping poorly
/// determined directions generalises better.
pub const LOCAL_RTOLS: [f64; 2] = [1e-12, 1e-3];

/// The candidate family, the same for every data set: every registered class's members
/// ([`super::classes`], in registry order; docs/policy.md lists them). Members that need task
/// points are left out when the data have none, and task-space members when `robot` does not
/// match the actions.
pub fn family(data: &Dataset, robot: &Robot) -> Vec<ParametricSpec> {
    super::classes::classes()
        .iter()
        .flat_map(|c| (c.family)(data, robot))
        .map(|s| s.parse().expect("the family's specs parse"))
        .collect()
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
    /// How the folds were formed.
    pub folds: Folds,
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
    let models = build_family(data, robot, family, seed)?;
    select_built(data, projections, method, family, &models)
}

/// Every member of `family` set up on `data` ([`ParametricSpec::build`]: RBF centres placed on the
/// training states with `seed`). The models read the states alone, so one build serves every
/// objective's [`select_built`] on the same data.
pub fn build_family(
    data: &Dataset,
    robot: &Robot,
    family: &[ParametricSpec],
    seed: u64,
) -> Result<Vec<ParametricModel>> {
    family.iter().map(|spec| spec.build(data, robot, seed)).collect()
}

/// Checks that `data` are valid and that there are candidates; returns the folds ([`folds`]).
fn check_selectable(data: &Dataset, candidates: usize) -> Result<(Cow<'_, Dataset>, Folds)> {
    data.validate()?;
    if candidates == 0 {
        return Err(Error::Invalid("no candidate models to select from".into()));
    }
    folds(data)
}

/// [`select`] among `models`, the members of `family` already built on `data`
/// ([`build_family`]).
pub fn select_built(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    method: Method,
    family: &[ParametricSpec],
    models: &[ParametricModel],
) -> Result<Selection> {
    let (data, folds) = check_selectable(data, family.len())?;
    if models.len() != family.len() {
        return Err(Error::Shape(format!("{} built models for {} candidates", models.len(), family.len())));
    }
    score_built(&data, projections, method, family, models, folds)
}

/// [`select_built`] on checked inputs.
fn score_built(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    method: Method,
    family: &[ParametricSpec],
    models: &[ParametricModel],
    folds: Folds,
) -> Result<Selection> {
    let mut table = Vec::new();
    let mut fitted = Vec::new();
    for (spec, model) in family.iter().zip(models) {
        let sc = scatter(model, method, data, projections, super::linear::ZERO_ACTION)?;
        // every fold's normal equations (the total without its group) once, then every
        // (ridge, fold) solve in parallel; the residuals are summed in fold order
        let all = total(&sc, None);
        let rests: Vec<_> = (0..sc.len()).into_par_iter().map(|k| total(&sc, Some(k))).collect();
        let folds = sc.len();
        let free = model.unpenalised();
        let residuals: Vec<f64> = (0..RIDGES.len() * folds)
            .into_par_iter()
            .map(|i| {
                let (ridge, k) = (RIDGES[i / folds], i % folds);
                sc[k].residual(&ridge_solve_free(&rests[k].h, &rests[k].g, ridge, &free))
            })
            .collect();
        let thetas: Vec<DVector<f64>> =
            RIDGES.par_iter().map(|&r| ridge_solve_free(&all.h, &all.g, r, &free)).collect();
        let base: f64 = sc.iter().map(|g| g.c).sum();
        for ((&ridge, theta), res) in RIDGES.iter().zip(thetas).zip(residuals.chunks_exact(folds)) {
            let res: f64 = res.iter().sum();
            let score = if base > 0.0 { res / base } else { f64::NAN };
            table.push(Scored { spec: spec.clone(), ridge, parameters: model.dim(), score });
            fitted.push((model.clone(), theta));
        }
    }
    let best = table.iter().map(|s| s.score).filter(|s| s.is_finite()).fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return Err(Error::InsufficientData("no candidate model could be scored on these data".into()));
    }
    let chosen = (0..table.len())
        .filter(|&i| table[i].score <= best * (1.0 + TIE))
        .min_by(|&a, &b| table[a].parameters.cmp(&table[b].parameters).then(table[b].ridge.total_cmp(&table[a].ridge)))
        .ok_or_else(|| Error::InsufficientData("no candidate model could be scored on these data".into()))?;
    let (model, theta) = fitted.swap_remove(chosen);
    let policy = ParametricPolicy { method, ridge: table[chosen].ridge, model, theta: theta.as_slice().to_vec() };
    Ok(Selection { table, chosen, policy, folds })
}

/// The held-out residual of `method` on the samples `idx` of `data` at predictions `pi_hat`
/// (`idx.len() × Q`), and `Σ ‖u‖²` of those samples: `Σ ‖u − Ñπ̃‖²` (LWCP, `Ñ_n` from
/// `projections`), `Σ (‖u‖ − ûᵀπ̃)²` (LWCC, zero actions skipped) or `Σ ‖u − π̃‖²` (DPL).
fn residual(
    method: Method,
    data: &Dataset,
    idx: &[usize],
    projections: Option<&[DMatrix<f64>]>,
    pi_hat: &[f64],
) -> (f64, f64) {
    let q = data.q;
    let (mut res, mut base) = (0.0, 0.0);
    for (k, &i) in idx.iter().enumerate() {
        let u = DVector::from_column_slice(data.u(i));
        let ph = DVector::from_column_slice(&pi_hat[k * q..(k + 1) * q]);
        base += u.norm_squared();
        res += match (method, projections) {
            (Method::Lwcp, Some(pr)) => (&u - &pr[i] * &ph).norm_squared(),
            (Method::Lwcc, _) => {
                let n = u.norm();
                if n > 0.0 {
                    (n - u.dot(&ph) / n).powi(2)
                } else {
                    0.0
                }
            }
            _ => (&u - &ph).norm_squared(),
        };
    }
    (res, base)
}

/// One scored local linear candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalScored {
    /// The relative eigenvalue cut-off of each model's solve.
    pub rtol: f64,
    /// Number of parameters, `M · Q · (P + 1)`.
    pub parameters: usize,
    /// Cross-validated relative residual (the same score as the parametric candidates').
    pub score: f64,
}

/// Scores local linear models on `learner`'s given receptive fields with every cut-off in
/// `rtols` by leave-one-constraint-group-out cross-validation (the score of [`select`]); the
/// fields are placed on all the training states beforehand (inputs only). Returns the scores
/// in `rtols` order.
pub fn score_local(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    learner: &PolicyLearner,
    rtols: &[f64],
) -> Result<Vec<LocalScored>> {
    let solvers: Vec<Solver> = rtols.iter().map(|&rtol| Solver::Pinv { rtol }).collect();
    let (parameters, scores) = score_solvers(data, projections, learner, &solvers)?;
    Ok(rtols.iter().zip(scores).map(|(&rtol, score)| LocalScored { rtol, parameters, score }).collect())
}

/// [`score_local`] with any solvers: the parameter count and the score of each solver.
fn score_solvers(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    learner: &PolicyLearner,
    solvers: &[Solver],
) -> Result<(usize, Vec<f64>)> {
    let fields = learner
        .options
        .given_fields
        .as_ref()
        .ok_or_else(|| Error::Invalid("scoring local linear models needs their receptive fields".into()))?;
    let method = learner.options.method;
    let (data, _) = folds(data)?;
    let data = data.as_ref();
    let groups = data.groups();
    let parameters = fields.len() * data.q * (data.p + 1);
    let mut res = vec![0.0; solvers.len()];
    let mut base = 0.0;
    for idx in groups.values() {
        let rest: Vec<usize> = (0..data.len()).filter(|i| !idx.contains(i)).collect();
        let train = data.subset(&rest);
        let proj: Option<Vec<DMatrix<f64>>> = projections.map(|p| rest.iter().map(|&i| p[i].clone()).collect());
        let test_x: Vec<f64> = idx.iter().flat_map(|&i| data.x(i).iter().copied()).collect();
        for (k, &solver) in solvers.iter().enumerate() {
            let fold = learner.clone().solver(solver).fit(&train, proj.as_deref())?;
            let (r, b) = residual(method, data, idx, projections, &fold.predict_all(&test_x)?);
            res[k] += r;
            if k == 0 {
                base += b;
            }
        }
    }
    Ok((parameters, res.into_iter().map(|r| if base > 0.0 { r / base } else { f64::NAN }).collect()))
}

/// Multipliers of the given scale factor `s` (thesis eq. 3.28: `var = σ(X)/s`) of the local
/// linear candidates, widest first, so that the cross-validation chooses the fields' width as it
/// chooses the class. The widths are scored in this order and narrowing stops at the first width
/// that does not lower the best score by more than [`TIE`], or that would place more fields than
/// half the samples ([`select_local`]).
pub const LOCAL_SCALES: [f64; 5] = [1.0, 4.0, 16.0, 64.0, 256.0];

/// One candidate of [`select_auto`]: a local linear cut-off or a parametric (model, ridge).
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// `local s=<scale>`, `local (given fields)` or the parametric spec.
    pub model: String,
    /// `rtol 1e-12` (local) or `ridge 1e-5` (parametric, or local with a ridge).
    pub regulariser: String,
    /// Number of parameters.
    pub parameters: usize,
    /// Cross-validated relative residual.
    pub score: f64,
}

/// The local linear candidates scored: each with the learner of its fields and solver, and the
/// strength of its regulariser (the cut-off or ridge: larger is simpler).
#[derive(Debug, Clone)]
pub struct LocalCandidates {
    /// Every candidate scored, by width (widest first), then solver.
    pub candidates: Vec<Candidate>,
    /// The learner (fields placed, solver set) of each candidate.
    pub learners: Vec<PolicyLearner>,
    /// The regulariser's strength of each candidate.
    pub strength: Vec<f64>,
}

/// Local linear models scored by the cross-validation of [`select`] ([`folds`]): `learner`'s
/// options (minimum weight, weighting) with each solver of `solvers`, on the fields of `fields`
/// at each factor of `scales` of its scale (widest first; narrowing stops at the first width
/// that does not lower the best score by more than [`TIE`], or that would place more fields than
/// half the samples), or on `learner`'s given fields when it has them (`scales` unused).
pub fn select_local(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    learner: &PolicyLearner,
    fields: &FieldOptions,
    scales: &[f64],
    solvers: &[Solver],
) -> Result<LocalCandidates> {
    learner.check_options()?;
    let mut out = LocalCandidates { candidates: Vec::new(), learners: Vec::new(), strength: Vec::new() };
    let given = learner.options.given_fields.clone();
    let placements: Vec<Option<f64>> = match given {
        Some(_) => vec![None],
        None => scales.iter().map(|&m| Some(fields.scale * m)).collect(),
    };
    let mut best = f64::INFINITY;
    for (i, scale) in placements.into_iter().enumerate() {
        let (l, name) = match scale {
            None => (learner.clone(), "local (given fields)".to_string()),
            Some(scale) => {
                let placed = FieldOptions { scale, ..fields.clone() }.fit(&data.x, data.p)?;
                if i > 0 && 2 * placed.len() > data.len() {
                    break;
                }
                (learner.clone().fields(placed), format!("local s={}", crate::format::fmt_sig(scale, 3)))
            }
        };
        let (parameters, scores) = score_solvers(data, projections, &l, solvers)?;
        let width_best = scores.iter().copied().filter(|s| s.is_finite()).fold(f64::INFINITY, f64::min);
        for (&solver, score) in solvers.iter().zip(scores) {
            let (regulariser, strength) = match solver {
                Solver::Pinv { rtol } => (format!("rtol {rtol:e}"), rtol),
                Solver::Ridge { lambda } => (format!("ridge {lambda:e}"), lambda),
            };
            out.candidates.push(Candidate { model: name.clone(), regulariser, parameters, score });
            out.learners.push(l.clone().solver(solver));
            out.strength.push(strength);
        }
        if i > 0 && !(width_best < best * (1.0 - TIE)) {
            break;
        }
        best = best.min(width_best);
    }
    Ok(out)
}

/// The index of the choice among `candidates`: the lowest score wins; within [`TIE`] of it the
/// fewest parameters, then the strongest regulariser (`strength`, larger is simpler).
pub fn choose(candidates: &[Candidate], strength: impl Fn(usize) -> f64) -> Result<usize> {
    let best = candidates.iter().map(|c| c.score).filter(|s| s.is_finite()).fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return Err(Error::InsufficientData("no candidate model could be scored on these data".into()));
    }
    (0..candidates.len())
        .filter(|&i| candidates[i].score <= best * (1.0 + TIE))
        .min_by(|&a, &b| {
            candidates[a].parameters.cmp(&candidates[b].parameters).then(strength(b).total_cmp(&strength(a)))
        })
        .ok_or_else(|| Error::InsufficientData("no candidate model could be scored on these data".into()))
}

/// The outcome of [`select_auto`].
#[derive(Debug, Clone)]
pub struct AutoSelection {
    /// Every candidate: the local linear ones first (by width, then cut-off), then the
    /// parametric family's.
    pub candidates: Vec<Candidate>,
    /// Index of the choice.
    pub chosen: usize,
    /// The choice fitted on all the data.
    pub policy: Policy,
    /// How the folds were formed.
    pub folds: Folds,
}

/// `--model auto` (docs/methods.md §4.4): local linear models on receptive fields placed by
/// `fields` at the widths of [`LOCAL_SCALES`] with each cut-off of [`LOCAL_RTOLS`]
/// ([`select_local`]), and every member of [`family`] with each ridge, all scored by the same
/// cross-validation ([`folds`]: leave one constraint group out, else one trajectory, else one
/// block of samples); the lowest score wins, within [`TIE`] the fewest parameters (then the
/// stronger regulariser).
pub fn select_auto(
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    method: Method,
    robot: &Robot,
    fields: &FieldOptions,
    seed: u64,
) -> Result<AutoSelection> {
    let par = select(data, projections, method, robot, &family(data, robot), seed)?;
    let solvers: Vec<Solver> = LOCAL_RTOLS.iter().map(|&rtol| Solver::Pinv { rtol }).collect();
    let local = select_local(data, projections, &PolicyLearner::new(method), fields, &LOCAL_SCALES, &solvers)?;
    let n_local = local.candidates.len();
    let mut candidates = local.candidates;
    candidates.extend(par.table.iter().map(|c| Candidate {
        model: c.spec.to_string(),
        regulariser: format!("ridge {:e}", c.ridge),
        parameters: c.parameters,
        score: c.score,
    }));
    let chosen = choose(&candidates, |i| if i < n_local { local.strength[i] } else { par.table[i - n_local].ridge })?;
    let policy = if chosen < n_local {
        Policy::LocalLinear(local.learners[chosen].fit(data, projections)?)
    } else if chosen - n_local == par.chosen {
        Policy::Parametric(par.policy)
    } else {
        let c = &par.table[chosen - n_local];
        Policy::Parametric(ParametricPolicy::fit(c.spec.build(data, robot, seed)?, method, c.ridge, data, projections)?)
    };
    Ok(AutoSelection { candidates, chosen, policy, folds: par.folds })
}
