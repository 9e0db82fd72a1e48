//! `nullspace demo`: the whole story on built-in data (thesis Table 3.2 setting). Simulate wiping
//! from `q0` under random surfaces, hold one surface out, learn each training surface's constraint
//! (closed form), learn the policy with the thesis' local LWCP, LWCC and DPL and with the model
//! `--model auto` selects, evaluate them on the held-out surface, and drive the arm with the learnt
//! policies under that new surface next to the true policy (the library's closed loop,
//! `sim::closed_loop`).

pub(crate) mod plots;
mod report;

use crate::common::{progress, spinner, timed, write_json};
use nalgebra::DMatrix;
use nullspace::constraint::{ClosedForm, ConstraintEstimator, ConstraintModel, ConstraintOptions};
use nullspace::data::npz::{write_arrays, write_npz};
use nullspace::data::split::hold_out;
use nullspace::experiments::tables::{random_split, StageTimes, Table};
use nullspace::metrics::policy::PolicyErrors;
use nullspace::metrics::projection::projection_errors;
use nullspace::policy::select::{family, select};
use nullspace::policy::{FieldOptions, Method, Policy, PolicyLearner, ReceptiveFields};
use nullspace::sim::closed_loop::{path_metrics, ClosedLoop, PathMetrics, ToolPath};
use nullspace::sim::recipe::Plan;
use nullspace::sim::{LearntPolicy, Noise, NoiseKind, Recipe, RecipeOptions, Scene, SurfaceConstraint, DT};
use nullspace::{Dataset, Error, Result};
use report::{
    CandidateRow, ConstraintRow, ControlRow, CoveredRow, FieldsRow, PolicyRow, Report, Reproduction, RolloutRow,
    SelectionRow, Setting, SurfaceRow,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A full demo on built-in data: simulate, learn constraints and policies, reproduce on a new surface.
///
/// The thesis' Table 3.2 setting end to end in a few seconds:
///   1. simulate the arm (--robot, default the LWR-III) wiping from its scene's ready pose q0
///      under N random surfaces (150 steps each);
///   2. hold one surface out; learn each training surface's constraint Λ̃ with the closed form
///      (Φ_A = J_axes from the data, S = 3 or from the spectrum) and score it (NPPE, NPOE);
///   3. learn the unconstrained policy with the thesis' local linear LWCP (using the learnt Ñ),
///      LWCC and DPL on shared receptive fields (s = 25), and with the model `--model auto`
///      selects (LWCP objective, leave-one-surface-out cross-validation, docs/policy.md); score
///      them on the held-out surface (NUPE, NCPE, NCCE), the local ones also on the held-out states
///      their fields cover;
///   4. drive the arm from q0 under the held-out surface with each learnt policy and with the true
///      one, compare the tool paths (distance, radius and turns about the wiping target), and do
///      the same under the demonstrated surfaces as a control.
///
/// The first lines printed tell the story, each with its number; the details follow.
/// Writes into DIR: data.npz (the demonstrations), constraint.json,
/// policy-{lwcp,lwcc,dpl,auto}.json, rollouts.npz (joint and tool paths of the reproductions),
/// report.json (every number), tool-path.png, control.png, errors.png and spectrum.png. The
/// directory is built aside and swapped into place; an existing DIR is replaced only when it is a
/// demo directory holding no other files.
/// One seed gives the same numbers every time (timings aside). See docs/demo.md.
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Output directory (created; an existing demo directory there is replaced, with a note).
    #[arg(long, default_value = "nullspace-demo", value_name = "DIR")]
    pub out: PathBuf,
    /// Master seed of the surfaces, the noise, the held-out choice and the k-means draws.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub seed: u64,
    #[command(flatten)]
    pub noise: crate::common::NoiseArgs,
    /// Do not draw the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Steps per demonstration and per reproduction, of dt = 0.05 s (thesis: 150; at least 20).
    #[arg(long, default_value_t = 150, value_name = "N")]
    pub steps: usize,
    /// Number of random surfaces, one of them held out (thesis: 8; at least 2).
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub surfaces: usize,
    /// The surface to hold out (a label 0..N-1); default drawn from the seed.
    #[arg(long, value_name = "LABEL")]
    pub held_out: Option<i64>,
    /// Constraint dimension S given to the closed-form estimator, or `auto` to choose it from the
    /// spectrum of D. Default 3, what a surface contact constrains (docs/methods.md §2.3), as in the thesis'
    /// experiments: one trajectory per surface need not excite every direction, so D can have more
    /// than S (near) zero eigenvalues and the automatic choice can overshoot; the report shows both.
    #[arg(long, default_value = "3", value_name = "S|auto")]
    pub dim: crate::common::Dim,
    /// Scale factor s of the receptive fields, var = σ(X)/s (thesis eq. 3.28; Table 3.2: 25).
    #[arg(long, default_value_t = 25.0, value_name = "S")]
    pub scale: f64,
    #[command(flatten)]
    pub arm: crate::common::ArmArgs,
}

/// The local linear methods, in the order they are learnt and reported (the selected model follows).
const METHODS: [Method; 3] = [Method::Lwcp, Method::Lwcc, Method::Dpl];

/// The report's name of the selected model (`--model auto`).
const AUTO: &str = "auto";

/// A learnt policy with its name in the report: `lwcp`, `lwcc`, `dpl` or [`AUTO`].
struct Learnt {
    name: &'static str,
    policy: Policy,
}

/// Stages timed one after another, each with a spinner while it runs.
struct Stages {
    times: StageTimes,
}

impl Stages {
    fn run<T>(&mut self, name: &str, f: impl FnOnce() -> T) -> T {
        let sp = spinner(name);
        let (v, s) = timed(f);
        sp.finish_and_clear();
        self.times.add(name, s);
        v
    }
}

/// Checks the options before any work; returns the noise kind and the given `S` (`None`: auto).
fn check(args: &Args) -> Result<(NoiseKind, Option<usize>)> {
    let noise = args.noise.noise()?;
    let kind: NoiseKind = noise.kind;
    if args.steps < 20 {
        return Err(Error::Invalid(format!(
            "--steps must be at least 20 (a wiping turn takes 60), got {}",
            args.steps
        )));
    }
    if args.surfaces < 2 {
        return Err(Error::Invalid(format!("--surfaces must be at least 2 (one is held out), got {}", args.surfaces)));
    }
    if let Some(h) = args.held_out {
        if h < 0 || h as usize >= args.surfaces {
            return Err(Error::Invalid(format!(
                "--held-out {h}: the surfaces are labelled 0 to {}",
                args.surfaces - 1
            )));
        }
    }
    if !(args.scale.is_finite() && args.scale > 0.0) {
        return Err(Error::Invalid(format!("--scale must be positive, got {}", args.scale)));
    }
    nullspace::data::atomic::check_output_dir(&args.out, &report::DIR_FORMAT, &[])?;
    let dim = args.dim.given();
    if let Some(s) = dim.filter(|&s| s > 8) {
        return Err(Error::Invalid(format!(
            "--dim must be 'auto' or a constraint dimension from 1 to 8 (Φ_A has 9 rows), got '{s}'"
        )));
    }
    Ok((kind, dim))
}

/// `‖P̃ − P‖₂` of the orthogonal projectors onto the row spaces of `a` and `b`: the sine of the
/// largest principal angle between them (1 when their dimensions differ).
fn subspace_error(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let proj = |m: &DMatrix<f64>| {
        let p = nullspace::linalg::pinv(m, 1e-12);
        &p * m
    };
    let d = proj(a) - proj(b);
    nullspace::linalg::singular_values(&d).map_or(f64::NAN, |s| s.max())
}

/// One training group's learnt constraint, scored on its own samples.
fn constraint_row(
    train: &Dataset,
    model: &ConstraintModel,
    proj: &[DMatrix<f64>],
    label: i64,
    idx: &[usize],
    truth: &DMatrix<f64>,
) -> Result<ConstraintRow> {
    let g = model.group(label)?;
    let sub = train.subset(idx);
    let own: Vec<DMatrix<f64>> = idx.iter().map(|&i| proj[i].clone()).collect();
    let e = projection_errors(&sub, &own)?;
    let rule = ConstraintOptions::default().rule;
    let mu = &g.eigenvalues;
    let floor = rule.noise_floor * mu.last().copied().unwrap_or(0.0).max(f64::MIN_POSITIVE);
    let at = |k: usize| mu.get(k).copied().unwrap_or(f64::NAN).max(floor);
    Ok(ConstraintRow {
        surface: label,
        samples: g.samples,
        dim: g.dim,
        auto_dim: ClosedForm::new(ConstraintOptions::default()).auto_dimension(train, label, idx)?.0,
        eigenvalues: mu.clone(),
        gap: at(g.dim) / at(g.dim - 1),
        nppe: e.nppe.unwrap_or(f64::NAN),
        npoe: e.npoe,
        subspace_error: subspace_error(&g.lambda_matrix(), truth),
    })
}

/// The closed loop under `surface`, beside the plan's true policy, without noise.
fn closed_loop<'a>(plan: &'a Plan, scene: &Scene, surface: &'a SurfaceConstraint, steps: usize) -> ClosedLoop<'a> {
    ClosedLoop { robot: &plan.robot, surface, truth: plan.policy(), radius: scene.radius, steps, dt: DT }
}

/// Errors of `policy` on `test` (NaN where a metric needs what the data lack).
fn policy_row(name: &str, policy: &Policy, test: &Dataset) -> Result<PolicyRow> {
    let e = PolicyErrors::evaluate(test, &policy.predict_all(&test.x)?)?;
    Ok(PolicyRow {
        method: name.to_string(),
        model: policy.describe(),
        nupe: e.nupe.unwrap_or(f64::NAN),
        ncpe: e.ncpe.unwrap_or(f64::NAN),
        ncce: e.ncce.unwrap_or(f64::NAN),
        test_samples: test.len(),
    })
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    let start = Instant::now();
    let (kind, dim) = check(&args)?;
    let mut st = Stages { times: StageTimes::default() };
    nullspace::data::atomic::check_output_dir(&args.out, &report::DIR_FORMAT, &[])?;

    // 1. Demonstrations.
    let (robot, scene) = args.arm.load()?;
    let q0 = scene.start.clone();
    let opts = RecipeOptions {
        robot: Some(robot),
        scene: Some(scene.clone()),
        seed: args.seed,
        noise: Noise::new(args.noise.noise / 100.0, kind),
        steps: Some(args.steps),
        constraints: Some(args.surfaces),
        ..Default::default()
    };
    let plan = Recipe::Table32.plan(&opts)?;
    let bar = progress(plan.rollouts() as u64, "simulate");
    let (data, t) = timed(|| plan.run(&|k| bar.inc(k)));
    bar.finish_and_clear();
    st.times.add("simulate", t);
    let data = data?;
    let split = match args.held_out {
        Some(h) => hold_out(&data.labels, &[h], None, None)?,
        None => random_split(&data, None, args.seed)?,
    };
    let held = data.labels.constraint[split.test[0]];
    let (train, test) = (data.subset(&split.train), data.subset(&split.test));

    // 2. Constraints.
    let model = st.run("constraints", || ClosedForm::new(ConstraintOptions::default().dim(dim)).fit(&train))?;
    let proj = st.run("projections", || model.projections(&train))?;
    let mut constraints = Vec::new();
    for (label, idx) in train.groups() {
        let truth = plan.lambda(label).ok_or_else(|| Error::Invalid(format!("the plan has no surface {label}")))?;
        constraints.push(st.run("constraint errors", || constraint_row(&train, &model, &proj, label, &idx, &truth))?);
    }

    // 3. Policies: the thesis' local linear models on shared receptive fields, and the selected model.
    let fields: ReceptiveFields = st.run("centres", || {
        FieldOptions { scale: args.scale, seed: args.seed, ..Default::default() }.fit(&train.x, train.p)
    })?;
    let mut policies: Vec<Learnt> = Vec::new();
    for m in METHODS {
        let learner = PolicyLearner::new(m).fields(fields.clone());
        let bar = progress(fields.len() as u64, &format!("fit {}", m.name()));
        let (p, t) =
            timed(|| learner.fit_with_progress(&train, (m == Method::Lwcp).then_some(proj.as_slice()), &|| bar.inc(1)));
        bar.finish_and_clear();
        st.times.add(&format!("fit {}", m.name()), t);
        policies.push(Learnt { name: m.name(), policy: Policy::LocalLinear(p?) });
    }
    // Selection leaves one training surface out at a time: it needs two of them.
    let selection = if train.groups().len() >= 2 {
        let s = st.run("select", || {
            select(&train, Some(&proj), Method::Lwcp, &plan.robot, &family(&train, &plan.robot), args.seed)
        })?;
        let row = SelectionRow {
            model: s.table[s.chosen].spec.to_string(),
            ridge: s.policy.ridge,
            parameters: s.table[s.chosen].parameters,
            score: s.table[s.chosen].score,
            candidates: s
                .table
                .iter()
                .map(|c| CandidateRow {
                    model: c.spec.to_string(),
                    ridge: c.ridge,
                    parameters: c.parameters,
                    score: c.score,
                })
                .collect(),
        };
        policies.push(Learnt { name: AUTO, policy: Policy::Parametric(s.policy) });
        Some(row)
    } else {
        None
    };
    let (rows, covered) = st.run("evaluate", || -> Result<(Vec<PolicyRow>, CoveredRow)> {
        let rows = policies.iter().map(|p| policy_row(p.name, &p.policy, &test)).collect::<Result<Vec<_>>>()?;
        // the held-out states inside some receptive field: where local models interpolate
        let level = FieldOptions::default().coverage;
        let inside: Vec<usize> = (0..test.len()).filter(|&i| fields.max_weight(test.x(i)) >= level).collect();
        let sub = test.subset(&inside);
        let on_covered = |name: &str| -> Result<Option<f64>> {
            let p = policies.iter().find(|p| p.name == name).expect("learnt above");
            if inside.is_empty() {
                return Ok(None);
            }
            Ok(Some(policy_row(name, &p.policy, &sub)?.ncpe))
        };
        let covered = CoveredRow {
            level,
            samples: inside.len(),
            fraction: inside.len() as f64 / test.len().max(1) as f64,
            lwcp_ncpe: on_covered("lwcp")?,
            lwcc_ncpe: on_covered("lwcc")?,
        };
        Ok((rows, covered))
    })?;

    // 4. Reproduction on the held-out surface.
    let surface = scene.random_surface(plan.seed, held as usize);
    match plan.constraint(held) {
        Some(c) if c.name() == nullspace::sim::Constraint::name(&surface) => {}
        _ => return Err(Error::Invalid(format!("surface {held} of the plan could not be rebuilt"))),
    }
    let wiping = scene.wiping();
    let (truth, learnt) = st.run("rollouts", || -> Result<(ToolPath, Vec<Result<ToolPath>>)> {
        let cl = closed_loop(&plan, &scene, &surface, args.steps);
        let truth = cl.drive(plan.policy(), &q0)?;
        let learnt = policies.iter().map(|p| cl.drive(&LearntPolicy::new(&p.policy)?, &q0)).collect();
        Ok((truth, learnt))
    })?;
    // The control: the same rollouts under the demonstrated surfaces, where the learnt policies
    // only have to reproduce what they were shown. The paths under the first are drawn.
    let train_labels: Vec<i64> = train.groups().keys().copied().collect();
    let (control, control_true_wiping, control_paths) =
        st.run("control rollouts", || -> Result<(Vec<ControlRow>, usize, Vec<Option<ToolPath>>)> {
            let mut per: Vec<Vec<Option<PathMetrics>>> = vec![Vec::new(); policies.len()];
            let mut true_wiping = 0;
            let mut drawn: Vec<Option<ToolPath>> = Vec::new();
            for (k, &l) in train_labels.iter().enumerate() {
                let shown = scene.random_surface(plan.seed, l as usize);
                let cl = closed_loop(&plan, &scene, &shown, args.steps);
                let t = cl.drive(plan.policy(), &q0)?;
                true_wiping += usize::from(path_metrics(&t, &t, wiping.radius).wipes);
                for (j, p) in policies.iter().enumerate() {
                    let c = cl.compare_with(&LearntPolicy::new(&p.policy)?, &q0, t.clone());
                    per[j].push(c.metrics);
                    if k == 0 {
                        drawn.push(c.path.ok());
                    }
                }
                if k == 0 {
                    drawn.insert(0, Some(t));
                }
            }
            let rows = policies
                .iter()
                .zip(per)
                .map(|(p, ms)| {
                    let ok: Vec<PathMetrics> = ms.iter().flatten().copied().collect();
                    let rms: Vec<f64> = ok.iter().map(|m| m.rms_to_true_mm).collect();
                    ControlRow {
                        policy: p.name.into(),
                        surfaces: ms.len(),
                        finished: ok.len(),
                        mean_rms_to_true_mm: rms.iter().sum::<f64>() / rms.len().max(1) as f64,
                        max_rms_to_true_mm: rms.iter().copied().fold(0.0, f64::max),
                        wiping: ok.iter().filter(|m| m.wipes).count(),
                    }
                })
                .collect();
            Ok((rows, true_wiping, drawn))
        })?;
    let mut rollouts = vec![RolloutRow {
        policy: "true".into(),
        metrics: Some(path_metrics(&truth, &truth, wiping.radius)),
        error: None,
        tool_path: truth.surface.clone(),
    }];
    for (p, r) in policies.iter().zip(&learnt) {
        rollouts.push(match r {
            Ok(path) => RolloutRow {
                policy: p.name.into(),
                metrics: Some(path_metrics(path, &truth, wiping.radius)),
                error: None,
                tool_path: path.surface.clone(),
            },
            Err(e) => {
                RolloutRow { policy: p.name.into(), metrics: None, error: Some(e.to_string()), tool_path: Vec::new() }
            }
        });
    }

    // 5. Files.
    // Built aside and swapped into place at the end: an error leaves no partial directory.
    let build = nullspace::data::atomic::DirBuild::begin(&args.out, &report::DIR_FORMAT)?;
    let out = |name: &str| build.path().join(name);
    let mut files: Vec<String> = Vec::new();
    st.run("write", || -> Result<()> {
        write_npz(&data, &out("data.npz"))?;
        files.push("data.npz".into());
        model.save(&out("constraint.json"))?;
        files.push("constraint.json".into());
        for p in &policies {
            let name = format!("policy-{}.json", p.name);
            p.policy.save(&out(&name))?;
            files.push(name);
        }
        write_rollouts(&out("rollouts.npz"), &truth, &policies, &learnt)?;
        files.push("rollouts.npz".into());
        Ok(())
    })
    .map_err(|e| build.in_output(e))?;
    if !args.no_plots {
        st.run("plots", || -> Result<()> {
            let series = |truth, paths| path_series(&policies, truth, paths);
            plots::tool_paths(
                &out("tool-path.png"),
                &format!(
                    "Held-out surface {held}: tool paths of the true and learnt policies ({} steps from q0)",
                    args.steps
                ),
                &series(Some(&truth), learnt.iter().map(|r| r.as_ref().ok()).collect()),
                wiping.radius,
            )?;
            files.push("tool-path.png".into());
            if let Some(first) = train_labels.first() {
                plots::tool_paths(
                    &out("control.png"),
                    &format!("Control, demonstrated surface {first}: the same policies where they were shown"),
                    &series(control_paths[0].as_ref(), control_paths[1..].iter().map(|p| p.as_ref()).collect()),
                    wiping.radius,
                )?;
                files.push("control.png".into());
            }
            let mut bars: Vec<plots::ErrorBars> = rows
                .iter()
                .map(|r| plots::ErrorBars {
                    name: format!("{} (one trial)", report::method_title(&r.method)),
                    values: [r.nupe, r.ncpe, r.ncce],
                    spread: None,
                    thesis: false,
                })
                .collect();
            for t in Table::T32.thesis() {
                bars.push(plots::ErrorBars {
                    name: format!("thesis {} (mean ± std of 5)", t.method.to_uppercase()),
                    values: [t.values[0].0, t.values[1].0, t.values[2].0],
                    spread: Some([t.values[0].1, t.values[1].1, t.values[2].1]),
                    thesis: true,
                });
            }
            plots::error_bars(
                &out("errors.png"),
                &format!(
                    "Policy errors on held-out surface {held} ({} samples), beside the thesis' Table 3.2",
                    test.len()
                ),
                &bars,
            )?;
            files.push("errors.png".into());
            let spectra: Vec<plots::Spectrum<'_>> = model
                .groups
                .iter()
                .zip(&constraints)
                .map(|(g, c)| plots::Spectrum {
                    label: g.constraint,
                    eigenvalues: &g.eigenvalues,
                    dim: g.dim,
                    auto_dim: c.auto_dim,
                })
                .collect();
            plots::spectra(
                &out("spectrum.png"),
                "Constraint learning: spectrum of D per training surface (closed form)",
                &spectra,
                ConstraintOptions::default().rule.noise_floor,
            )?;
            files.push("spectrum.png".into());
            Ok(())
        })
        .map_err(|e| build.in_output(e))?;
    }
    files.push("report.json".into());

    let groups = data.groups();
    let surfaces = plan
        .constraints
        .iter()
        .map(|(label, _)| {
            let s = scene.random_surface(plan.seed, *label as usize);
            SurfaceRow {
                label: *label,
                normal: s.normal,
                centre: s.centre,
                samples: groups.get(label).map_or(0, |g| g.len()),
                role: if *label == held { "held-out" } else { "train" },
            }
        })
        .collect();
    let provenance = crate::common::Provenance::here();
    let mut report = Report {
        format: report::FORMAT,
        version: 1,
        software_version: provenance.version,
        command: provenance.command,
        setting: Setting {
            recipe: Recipe::Table32.name().into(),
            seed: args.seed,
            noise_percent: args.noise.noise,
            noise_kind: kind,
            steps: args.steps,
            dt: DT,
            robot: plan.robot.name.clone(),
            start_pose: q0.clone(),
            dim_given: dim.is_some(),
            held_out: held,
            scale: args.scale,
        },
        surfaces,
        constraints,
        fields: FieldsRow { models: fields.len(), var: fields.var, training_samples: train.len() },
        policies: rows,
        covered,
        selection,
        thesis_table_3_2: Table::T32.thesis().to_vec(),
        thesis: nullspace::experiments::tables::thesis_values(Table::T32),
        reproduction: Reproduction {
            surface: held,
            steps: args.steps,
            wiping_radius_mm: wiping.radius * 1e3,
            target: surface.target().into(),
            rollouts,
            control,
            control_true_wiping,
        },
        timings: StageTimes::default(),
        total_seconds: 0.0,
        files,
    };
    let (written, t) = timed(|| {
        report.timings = st.times.clone();
        report.timings.add("report", 0.0);
        report.total_seconds = start.elapsed().as_secs_f64();
        write_json(&out("report.json"), &report)
    });
    written.map_err(|e| build.in_output(e))?;
    build.commit()?;
    report.timings = st.times;
    report.timings.add("report", t);
    report.total_seconds = start.elapsed().as_secs_f64();
    report::print(&report, &display_dir(&args.out));
    Ok(())
}

/// The paths to draw: the true policy's (black), then each learnt policy's that finished.
fn path_series<'p>(
    policies: &[Learnt],
    truth: Option<&'p ToolPath>,
    paths: Vec<Option<&'p ToolPath>>,
) -> Vec<plots::PathSeries<'p>> {
    let mut v: Vec<plots::PathSeries<'p>> = Vec::new();
    if let Some(t) = truth {
        v.push(plots::PathSeries { name: "true policy".into(), points: &t.surface, colour: 0, dashed: false });
    }
    for (k, (p, path)) in policies.iter().zip(paths).enumerate() {
        if let Some(path) = path {
            v.push(plots::PathSeries {
                name: report::method_title(p.name).into(),
                points: &path.surface,
                colour: k + 1,
                dashed: p.name == "dpl",
            });
        }
    }
    v
}

/// The output directory as the user would type it, with a trailing slash.
fn display_dir(p: &Path) -> String {
    let s = p.display().to_string();
    if s.ends_with('/') {
        s
    } else {
        s + "/"
    }
}

/// Writes the reproductions: `<policy>_q` (joint angles, (steps+1)×Q), `<policy>_tool` (base-frame
/// tool position, (steps+1)×3) and `<policy>_surface` (surface coordinates, (steps+1)×3).
fn write_rollouts(path: &Path, truth: &ToolPath, policies: &[Learnt], learnt: &[Result<ToolPath>]) -> Result<()> {
    let mut named: Vec<(String, &ToolPath)> = vec![("true".into(), truth)];
    for (p, r) in policies.iter().zip(learnt) {
        if let Ok(t) = r {
            named.push((p.name.into(), t));
        }
    }
    let mut arrays: Vec<(String, Vec<usize>, Vec<f64>)> = Vec::new();
    for (name, t) in &named {
        let n = t.world.len();
        let qn = t.q.first().map_or(0, |q| q.len());
        arrays.push((format!("{name}_q"), vec![n, qn], t.q.concat()));
        arrays.push((format!("{name}_tool"), vec![n, 3], t.world.concat()));
        arrays.push((format!("{name}_surface"), vec![n, 3], t.surface.concat()));
    }
    let refs: Vec<(&str, Vec<usize>, &[f64])> =
        arrays.iter().map(|(n, s, v)| (n.as_str(), s.clone(), v.as_slice())).collect();
    write_arrays(path, &refs)
}
