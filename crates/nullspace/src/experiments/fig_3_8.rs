//! Figure 3.8 of the thesis (§3.5.2, docs/methods.md §5): constrained policy learning on joint-limit
//! avoidance under 4 sets of end-effector coordinate constraints, at noise levels 0–20 %.
//!
//! Per trial and noise level: 4 sets × 10 poses × 10 trajectories × 60 steps (policy noise); the
//! test set is the last trajectory of the last pose under the last set (60 samples, the same
//! states' start pose at every noise level of a trial); training keeps every sample sharing
//! neither pose nor set with it (3 sets × 9 poses × 10 trajectories); `Λ̃` per training set by the
//! closed form, then LWCP; NCPE and NCCE on the test set.

use super::tables::{
    fit_and_evaluate, learnt_projections, ExperimentResult, MethodRow, Progress, Quiet, StageTimes, TrialErrors,
    CONSTRAINT_DIM,
};
use crate::data::split::hold_out;
use crate::error::{Error, Result};
use crate::policy::{FieldOptions, Method};
use crate::sim::recipe::{Recipe, RecipeOptions};
use crate::sim::{Noise, NoiseKind};
use rayon::prelude::*;
use std::time::Instant;

/// Noise levels of the figure, as fractions: 0, 2 %, …, 20 %.
pub const NOISE_LEVELS: [f64; 11] = [0.0, 0.02, 0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20];

/// Scale factor `s` of the receptive fields. The thesis gives none for this experiment; the
/// joint-limit-avoidance policy is smooth and the test start pose is unseen, so the fields are
/// wide (as Table 3.1's).
pub const SCALE: f64 = 1.0;

/// The thesis' statement of the result, printed beside ours.
pub const THESIS: &str = "both errors roughly follow the noise level and stay below 1e-2 at 20 % noise";

/// One (trial, noise level) run: its errors and stage times.
fn one_run(seed: u64, level: f64, poses: Option<usize>) -> Result<(TrialErrors, StageTimes, Vec<usize>, f64)> {
    let mut times = StageTimes::default();
    let q = &Quiet;
    let opts = RecipeOptions { seed, noise: Noise::new(level, NoiseKind::Policy), poses, ..Default::default() };
    let data = times.stage(q, "data", 0, || crate::sim::recipe::simulate(Recipe::Fig38, &opts))?;
    let last = |v: &[i64]| v.iter().copied().max().unwrap_or(0);
    let (c, p, t) = (last(&data.labels.constraint), last(&data.labels.pose), last(&data.labels.trajectory));
    let split = hold_out(&data.labels, &[c], Some(&[p]), Some(&[t]))?;
    let (train, test) = (data.subset(&split.train), data.subset(&split.test));
    let fields = times
        .stage(q, "centres", 0, || FieldOptions { scale: SCALE, seed, ..Default::default() }.fit(&train.x, train.p))?;
    let (proj, dims) = times.stage(q, "constraints", 0, || learnt_projections(&train, Some(CONSTRAINT_DIM)))?;
    let covered = fields.covered_fraction(&test.x, FieldOptions::default().coverage);
    let e = fit_and_evaluate(&train, &test, &fields, &proj, &[Method::Lwcp], &mut times, q)?;
    Ok((e[0], times, dims, covered))
}

/// Runs the figure's experiment: `trials` trials at every noise level of `levels`; `poses`
/// reduces the start poses per set (tests), `None` keeps the thesis' 10.
pub fn run_fig_3_8(
    trials: usize,
    seed: u64,
    levels: &[f64],
    poses: Option<usize>,
    progress: &dyn Progress,
) -> Result<ExperimentResult> {
    super::check_trials(trials, "the number of trials")?;
    if levels.is_empty() {
        return Err(Error::Invalid("at least one noise level is needed".into()));
    }
    let start = Instant::now();
    let runs: Vec<(usize, usize)> = (0..levels.len()).flat_map(|l| (0..trials).map(move |t| (l, t))).collect();
    progress.start("runs", runs.len() as u64);
    let out: Vec<(TrialErrors, StageTimes, Vec<usize>, f64)> = runs
        .par_iter()
        .map(|&(l, t)| {
            let r = one_run(super::trial_seed(seed, t), levels[l], poses);
            progress.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let mut stages = StageTimes::default();
    let mut dims = Vec::new();
    let mut coverage = Vec::new();
    for (_, s, d, c) in &out {
        stages.merge(s);
        dims.extend(d);
        coverage.push(*c);
    }
    let rows = (0..levels.len())
        .map(|l| {
            let e: Vec<TrialErrors> =
                runs.iter().zip(&out).filter(|((rl, _), _)| *rl == l).map(|(_, (e, _, _, _))| *e).collect();
            MethodRow::of(Method::Lwcp.name(), Some(levels[l]), &e)
        })
        .collect();
    Ok(ExperimentResult {
        experiment: "fig-3.8".into(),
        trials,
        seconds: start.elapsed().as_secs_f64(),
        rows,
        stages,
        constraint_dims: dims,
        test_coverage: Some(crate::experiments::MeanStd::of(&coverage)),
        selected: Vec::new(),
    })
}
