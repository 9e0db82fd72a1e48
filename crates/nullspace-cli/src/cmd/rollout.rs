//! `nullspace rollout`: a learnt policy in closed loop on the simulated arm under a wiping surface,
//! with the surface's true or a learnt null-space projection, beside the true wiping policy
//! (docs/policy.md, "Closed loop").

use crate::common::{check_output, fmt_num, timed, write_json};
use nullspace::constraint::ConstraintModel;
use nullspace::data::atomic::check_distinct;
use nullspace::data::npz::write_arrays;
use nullspace::experiments::MeanStd;
use nullspace::policy::Policy;
use nullspace::robot::Robot;
use nullspace::sim::closed_loop::{ClosedLoop, Comparison, PathMetrics, SurfaceFrame};
use nullspace::sim::recipe::{parse_surface_in, random_start_pose, ready_start_pose, StartPoses};
use nullspace::sim::{LearntConstraint, LearntPolicy, Projection, Scene, SurfaceConstraint, DT};
use nullspace::{Error, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Drive a learnt policy in closed loop under a wiping surface, beside the true policy.
///
/// The simulated arm (--robot, default the LWR-III) executes q̇ = A⁺b + N π̃(x) (thesis eq. 2.2) under the surface: A and b are
/// the surface's true constraint and task-space policy (contact, tool axes in the plane), π̃ the
/// learnt policy (any model class: local linear, rbf:K, task:…), with 10 Euler substeps per step
/// of dt = 0.05 s and no noise. With --constraint C.json the learnt projection Ñ(x) of one group of
/// a learn-constraint model replaces N: q̇ = A⁺b + Ñ(x) π̃(x) (the task part A⁺b stays the
/// surface's). The true wiping policy is driven from the same start pose under the same surface
/// with the true N, and each tool path is compared with it:
///   mean, RMS, max   distance to the true tool position at the same step (mm);
///   radius           mean distance to the wiping target over the second half, and its relative
///                    error against the true policy's (the true policy wipes at r = 100 mm);
///   end height       distance from the surface at the end;
///   contact          mean distance from the surface over the second half (mm);
///   orth.            orthogonality error: mean angle between the tool's z axis and the surface
///                    normal over the second half, asin ‖(nᵀx_T, nᵀy_T)‖ (degrees; the thesis'
///                    condition nᵀx_T = nᵀy_T = 0);
///   leak             √(Σ‖(I − N)u‖² / Σ‖u‖²) of the executed null-space actions u = Ñπ̃ under the
///                    true N: the share that pushes against the true constraint (0 with N itself);
///   wipes            on the surface (1 mm), radius within 25 % of r, at least half the true turns.
/// The policy's states must be (q, c_x, c_y), as in the wiping data of `simulate table-3.x`.
///
/// Writes --out (.npz): `q`, `tool`, `surface` (the learnt policy's joint angles, base-frame tool
/// positions and surface coordinates, starts × (steps+1) × 7 or 3; NaN after a diverged rollout)
/// and `true_q`, `true_tool`, `true_surface` (the true policy's); --plot (default: --out with the
/// extension .png) the tool paths on the surface, learnt solid and true dashed, one colour per
/// start (the first 8). Prints one line per start and the mean ± std; --json writes the same summary.
///
/// Examples:
///   nullspace simulate table-3.3 --seed 1 --out wipe.npz
///   nullspace learn-policy wipe.npz --method lwcp --constraint-model c.json --model auto --out p.json
///   nullspace rollout p.json --surface 10,-5,0.1,0.05 --start-poses ready:5 --seed 99 --out r.npz
///   nullspace rollout p.json --surface random:1:7 --out r.npz     (surface 7 of `--seed 1` data)
///   nullspace learn-constraint wipe.npz --phi axes --dim 3 --out c.json
///   nullspace rollout p.json --surface random:1:2 --constraint c.json --out r.npz   (Ñ of group 2)
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Policy file (from learn-policy, or policy.json of a model bundle).
    #[arg(value_name = "POLICY.json")]
    pub policy: PathBuf,
    /// The wiping surface: ALPHA,BETA,CX,CY (tilts about base x then y in degrees, wiping centre
    /// in the scene's nominal frame, for the LWR-III at (0.4, 0, 0.2), in metres) or
    /// random:SEED:LABEL (surface LABEL of the wiping data `simulate … --seed SEED` writes).
    #[arg(long, value_name = "ALPHA,BETA,CX,CY|random:SEED:LABEL")]
    pub surface: String,
    /// A start pose (joint angles in rad, comma-separated); repeat for several. Default: the
    /// scene's ready pose (the LWR-III's q0 = (0, 0, 0, π/2, 0, −π/2, 0)) unless --start-poses is given.
    #[arg(long, value_name = "q1,…,q7", allow_hyphen_values = true)]
    pub start: Vec<String>,
    /// N random start poses with --seed: `ready:N` (around q0, as the wiping recipes draw them) or
    /// `uniform:N` (U[−q_max/2, q_max/2]); pose k is the pose labelled k in `simulate --seed`.
    #[arg(long, value_name = "ready:N|uniform:N")]
    pub start_poses: Option<String>,
    /// Seed of --start-poses.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub seed: u64,
    /// Steps per rollout, of dt = 0.05 s (a wiping turn takes 60).
    #[arg(long, default_value_t = 150, value_name = "N")]
    pub steps: usize,
    /// Output .npz of the joint and tool paths; written atomically, an existing file replaced (with a note).
    #[arg(long, value_name = "R.npz")]
    pub out: PathBuf,
    /// Also write the summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Execute the learnt projection Ñ(x) of this constraint model (from learn-constraint) in
    /// place of the surface's true N.
    #[arg(long, value_name = "C.json")]
    pub constraint: Option<PathBuf>,
    /// The group (constraint label) of --constraint whose Ñ is executed. Default: the model's only
    /// group, or LABEL of --surface random:SEED:LABEL.
    #[arg(long, value_name = "LABEL", allow_hyphen_values = true)]
    pub group: Option<i64>,
    /// The PNG of the tool paths. Default: --out with the extension .png.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Do not draw the PNG.
    #[arg(long, conflicts_with = "plot")]
    pub no_plot: bool,
    /// The arm (the one the policy's data were simulated on) and its wiping scene.
    #[command(flatten)]
    pub arm: crate::common::ArmArgs,
}

/// The summary file (`--json`).
#[derive(Debug, Serialize)]
struct Summary {
    format: &'static str,
    version: u32,
    policy: String,
    model: String,
    /// The constraint model whose Ñ was executed, and its group; `null`: the true N.
    constraint: Option<String>,
    group: Option<i64>,
    surface: SurfaceConstraint,
    target: [f64; 3],
    steps: usize,
    dt: f64,
    runs: Vec<Run>,
    mean_to_true_mm: MeanStd,
    radius_error: MeanStd,
    contact_mm: MeanStd,
    orthogonality_deg: MeanStd,
    null_space_leak: MeanStd,
    finished: usize,
    wiping: usize,
}

/// One start pose's rollout.
#[derive(Debug, Serialize)]
struct Run {
    start: Vec<f64>,
    metrics: Option<PathMetrics>,
    error: Option<String>,
}

/// Most start poses one command drives.
const MAX_STARTS: usize = 10_000;

/// Most steps of one rollout (an hour and a half of motion at dt = 0.05 s).
const MAX_STEPS: usize = 100_000;

/// Most recorded steps of all rollouts together (starts × (steps + 1)): the paths are kept in
/// memory, about 200 bytes a step for the learnt and the true policy.
const MAX_TOTAL_STEPS: usize = 1_000_000;

/// Parses `ready:N` / `uniform:N`.
fn parse_draw(s: &str) -> Result<(StartPoses, usize)> {
    let bad =
        || Error::Invalid(format!("--start-poses '{s}': expected ready:N or uniform:N with 1 ≤ N ≤ {MAX_STARTS}"));
    let (draw, n) = s.split_once(':').ok_or_else(bad)?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || n > MAX_STARTS {
        return Err(bad());
    }
    Ok((draw.parse()?, n))
}

/// The start poses from the flags.
fn starts(args: &Args, robot: &Robot, scene: &Scene) -> Result<Vec<Vec<f64>>> {
    let mut out = Vec::new();
    for s in &args.start {
        let q: Vec<f64> = s
            .split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| Error::Invalid(format!("--start '{s}': '{}' is not a finite number", v.trim())))
            })
            .collect::<Result<_>>()?;
        robot.check_q(&q).map_err(|e| Error::Invalid(format!("--start '{s}': {e}")))?;
        out.push(q);
    }
    if let Some(d) = &args.start_poses {
        let (draw, n) = parse_draw(d)?;
        out.extend((0..n).map(|k| match draw {
            StartPoses::Ready => ready_start_pose(robot, &scene.start, args.seed, k),
            StartPoses::Uniform => random_start_pose(robot, args.seed, k),
        }));
    }
    if out.is_empty() {
        out.push(scene.start.clone());
    }
    Ok(out)
}

/// The PNG to draw, if any: --plot, or --out with the extension .png.
fn plot_path(args: &Args) -> Option<PathBuf> {
    if args.no_plot {
        return None;
    }
    Some(args.plot.clone().unwrap_or_else(|| args.out.with_extension("png")))
}

/// The group of `model` to execute: --group, the model's only group, or the label of
/// `--surface random:SEED:LABEL`.
fn group_of(args: &Args, model: &ConstraintModel, path: &Path) -> Result<i64> {
    if let Some(g) = args.group {
        return Ok(g);
    }
    if let [only] = model.groups.as_slice() {
        return Ok(only.constraint);
    }
    let label = args.surface.trim().strip_prefix("random:").and_then(|r| r.rsplit(':').next()?.trim().parse().ok());
    match label {
        Some(l) if model.groups.iter().any(|g| g.constraint == l) => Ok(l),
        _ => {
            let have: Vec<String> = model.groups.iter().map(|g| g.constraint.to_string()).collect();
            Err(Error::Invalid(format!(
                "{}: the model has groups {}; choose the one to execute with --group",
                path.display(),
                have.join(", ")
            )))
        }
    }
}

/// The inputs of a rollout.
struct Inputs {
    robot: Robot,
    scene: Scene,
    policy: Policy,
    surface: SurfaceConstraint,
    starts: Vec<Vec<f64>>,
    /// The constraint model of --constraint and the group to execute.
    constraint: Option<(ConstraintModel, i64)>,
}

/// Checks the flags and reads the inputs.
fn check(args: &Args) -> Result<Inputs> {
    if args.steps < 2 || args.steps > MAX_STEPS {
        return Err(Error::Invalid(format!("--steps must be from 2 to {MAX_STEPS}, got {}", args.steps)));
    }
    let plot = plot_path(args);
    let mut outs: Vec<&Path> = vec![&args.out];
    if let Some(j) = &args.json {
        outs.push(j);
    }
    if let Some(p) = &plot {
        if p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) != Some("png".into()) {
            return Err(Error::Invalid(format!("--plot '{}': the plot is a PNG, name it FILE.png", p.display())));
        }
        outs.push(p);
    }
    check_distinct(&outs)?;
    let mut inputs: Vec<&Path> = vec![&args.policy];
    if let Some(c) = &args.constraint {
        inputs.push(c);
    }
    for o in &outs {
        check_output(o, &inputs)?;
    }
    if args.group.is_some() && args.constraint.is_none() {
        return Err(Error::Invalid("--group needs --constraint C.json".into()));
    }
    let (robot, scene) = args.arm.load()?;
    let surface = parse_surface_in(&args.surface, &scene)?;
    let starts = starts(args, &robot, &scene)?;
    if starts.len().checked_mul(args.steps + 1).is_none_or(|n| n > MAX_TOTAL_STEPS) {
        return Err(Error::Invalid(format!(
            "{} start pose(s) × {} steps is more than {MAX_TOTAL_STEPS} steps in all; ask for fewer",
            starts.len(),
            args.steps
        )));
    }
    let policy = Policy::load(&args.policy)?;
    let context = nullspace::sim::Constraint::context(&surface).len();
    if policy.q() != robot.dof() || policy.p() != robot.dof() + context {
        return Err(Error::Shape(format!(
            "{}: the policy maps states of dimension {} to {} actions; a wiping rollout of the {}-joint {} needs \
             states (q, c_x, c_y) of dimension {} and {} actions (--robot names the arm)",
            args.policy.display(),
            policy.p(),
            policy.q(),
            robot.dof(),
            robot.name,
            robot.dof() + context,
            robot.dof()
        )));
    }
    let constraint = match &args.constraint {
        None => None,
        Some(path) => {
            let model = ConstraintModel::load(path)?;
            let group = group_of(args, &model, path)?;
            let lc = LearntConstraint::new(&model, group, policy.p(), policy.q())
                .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
            // one evaluation at the first start, so that a group the surface's Φ_A does not fit
            // is refused here rather than ending every rollout
            let q0 = &starts[0];
            let kin = nullspace::sim::Kinematics::at(&robot, q0);
            let state: Vec<f64> = q0.iter().copied().chain(nullspace::sim::Constraint::context(&surface)).collect();
            lc.projection(&state, &kin, &nullspace::sim::Constraint::phi_a(&surface, &kin))
                .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
            Some((model, group))
        }
    };
    Ok(Inputs { robot, scene, policy, surface, starts, constraint })
}

/// Writes the paths: per start `(steps+1) × width` rows, NaN where a rollout ended early.
fn write_paths(path: &Path, runs: &[Comparison], steps: usize, dof: usize) -> Result<()> {
    let n = steps + 1;
    let mut arrays: Vec<(String, usize, Vec<f64>)> = Vec::new();
    let fill = |rows: &[Vec<f64>], width: usize, out: &mut Vec<f64>| {
        for k in 0..n {
            match rows.get(k) {
                Some(r) => out.extend_from_slice(r),
                None => out.extend(std::iter::repeat_n(f64::NAN, width)),
            }
        }
    };
    for (prefix, truth) in [("", false), ("true_", true)] {
        let (mut q, mut tool, mut surf) = (Vec::new(), Vec::new(), Vec::new());
        for c in runs {
            let p = if truth { Some(&c.truth) } else { c.path.as_ref().ok() };
            let empty = Vec::new();
            let (qs, world, surface) = p.map_or((&empty, Vec::new(), Vec::new()), |p| {
                (&p.q, p.world.iter().map(|w| w.to_vec()).collect(), p.surface.iter().map(|w| w.to_vec()).collect())
            });
            fill(qs, dof, &mut q);
            fill(&world, 3, &mut tool);
            fill(&surface, 3, &mut surf);
        }
        arrays.push((format!("{prefix}q"), dof, q));
        arrays.push((format!("{prefix}tool"), 3, tool));
        arrays.push((format!("{prefix}surface"), 3, surf));
    }
    let refs: Vec<(&str, Vec<usize>, &[f64])> =
        arrays.iter().map(|(name, w, v)| (name.as_str(), vec![runs.len(), n, *w], v.as_slice())).collect();
    write_arrays(path, &refs)
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    let Inputs { robot, scene, policy, surface, starts, constraint } = check(&args)?;
    let wiping = scene.wiping();
    let cl = ClosedLoop {
        robot: &robot,
        surface: &surface,
        truth: &wiping,
        radius: wiping.radius,
        steps: args.steps,
        dt: DT,
    };
    let learnt = LearntPolicy::new(&policy)?;
    let projection = match &constraint {
        Some((m, g)) => Some(LearntConstraint::new(m, *g, policy.p(), policy.q())?),
        None => None,
    };
    let (runs, secs) =
        timed(|| cl.compare_projected(&learnt, projection.as_ref().map(|p| p as &dyn Projection), &starts));
    let runs = runs?;
    write_paths(&args.out, &runs, args.steps, robot.dof())?;
    let plot = plot_path(&args);
    if let Some(p) = &plot {
        draw_paths(p, &args, &policy, &constraint, &runs, wiping.radius)?;
    }
    let ok: Vec<&PathMetrics> = runs.iter().filter_map(|c| c.metrics.as_ref()).collect();
    let stat = |f: fn(&PathMetrics) -> f64| MeanStd::of(&ok.iter().map(|m| f(m)).collect::<Vec<_>>());
    let summary = Summary {
        format: "nullspace-rollout",
        version: 1,
        policy: args.policy.display().to_string(),
        model: policy.describe(),
        constraint: args.constraint.as_ref().map(|c| c.display().to_string()),
        group: constraint.as_ref().map(|(_, g)| *g),
        surface,
        target: surface.target().into(),
        steps: args.steps,
        dt: DT,
        runs: runs
            .iter()
            .zip(&starts)
            .map(|(c, s)| Run { start: s.clone(), metrics: c.metrics, error: c.path.as_ref().err().cloned() })
            .collect(),
        mean_to_true_mm: stat(|m| m.mean_to_true_mm),
        radius_error: stat(|m| m.radius_error),
        contact_mm: stat(|m| m.contact_mm),
        orthogonality_deg: stat(|m| m.orthogonality_deg),
        null_space_leak: stat(|m| m.null_space_leak.unwrap_or(f64::NAN)),
        finished: ok.len(),
        wiping: ok.iter().filter(|m| m.wipes).count(),
    };
    if let Some(j) = &args.json {
        write_json(j, &summary)?;
    }
    let frame = SurfaceFrame::of(&surface);
    let n = surface.n();
    println!(
        "policy {} ({}) with {} under surface n = ({:.3}, {:.3}, {:.3}), target ({:.3}, {:.3}, {:.3}) m; {} steps of {DT} s from {} start pose(s)",
        args.policy.display(),
        summary.model,
        projection_name(&args, &constraint),
        n.x,
        n.y,
        n.z,
        frame.target.x,
        frame.target.y,
        frame.target.z,
        args.steps,
        starts.len()
    );
    println!(
        "  {:>5}  {:>10}  {:>10}  {:>10}  {:>10}  {:>10}  {:>11}  {:>12}  {:>10}  {:>9}  wipes",
        "start",
        "mean (mm)",
        "RMS (mm)",
        "max (mm)",
        "radius",
        "true r",
        "end height",
        "contact (mm)",
        "orth (deg)",
        "leak"
    );
    for (k, c) in runs.iter().enumerate() {
        match (&c.metrics, &c.path) {
            (Some(m), _) => println!(
                "  {k:>5}  {:>10.2}  {:>10.2}  {:>10.2}  {:>7.1} mm  {:>7.1} mm  {:>8.3} mm  {:>12.3}  {:>10.3}  {:>9}  {}",
                m.mean_to_true_mm,
                m.rms_to_true_mm,
                m.max_to_true_mm,
                m.radius_mm,
                m.true_radius_mm,
                m.final_off_surface_mm,
                m.contact_mm,
                m.orthogonality_deg,
                m.null_space_leak.map_or("-".into(), fmt_num),
                if m.wipes { "yes" } else { "no" }
            ),
            (None, Err(e)) => println!("  {k:>5}  diverged: {e}"),
            (None, Ok(_)) => println!("  {k:>5}  ?"),
        }
    }
    println!(
        "  mean distance to the true path {} ± {} mm; radius error {} ± {} %; {} of {} finished, {} wipe ({secs:.2} s)",
        fmt_num(summary.mean_to_true_mm.mean),
        fmt_num(summary.mean_to_true_mm.std),
        fmt_num(100.0 * summary.radius_error.mean),
        fmt_num(100.0 * summary.radius_error.std),
        summary.finished,
        runs.len(),
        summary.wiping
    );
    println!(
        "  contact error {} ± {} mm; orthogonality error {} ± {}°; null-space leak {} ± {}",
        fmt_num(summary.contact_mm.mean),
        fmt_num(summary.contact_mm.std),
        fmt_num(summary.orthogonality_deg.mean),
        fmt_num(summary.orthogonality_deg.std),
        fmt_num(summary.null_space_leak.mean),
        fmt_num(summary.null_space_leak.std)
    );
    let written: Vec<String> =
        std::iter::once(&args.out).chain(&args.json).chain(&plot).map(|p| p.display().to_string()).collect();
    println!("  wrote {}", written.join(", "));
    Ok(())
}

/// "the true N" or "Ñ of group G of C.json".
fn projection_name(args: &Args, constraint: &Option<(ConstraintModel, i64)>) -> String {
    match (&args.constraint, constraint) {
        (Some(path), Some((_, g))) => format!("Ñ of group {g} of {}", path.display()),
        _ => "the true N".into(),
    }
}

/// Most starts drawn in the plot (one colour each).
const MAX_DRAWN: usize = 8;

/// Draws the tool paths on the surface: per start (the first [`MAX_DRAWN`]) the policy's solid
/// and the true policy's dashed, in the start's colour.
fn draw_paths(
    path: &Path,
    args: &Args,
    policy: &Policy,
    constraint: &Option<(ConstraintModel, i64)>,
    runs: &[Comparison],
    radius: f64,
) -> Result<()> {
    use crate::cmd::demo::plots::{tool_paths, PathSeries};
    let mut series = Vec::new();
    for (k, c) in runs.iter().enumerate().take(MAX_DRAWN) {
        if let Ok(p) = &c.path {
            series.push(PathSeries {
                name: format!("learnt, start {k}"),
                points: &p.surface,
                colour: k,
                dashed: false,
            });
        }
        series.push(PathSeries { name: format!("true, start {k}"), points: &c.truth.surface, colour: k, dashed: true });
    }
    let more =
        if runs.len() > MAX_DRAWN { format!(" (first {MAX_DRAWN} of {} starts)", runs.len()) } else { String::new() };
    let title = format!("{} with {}{more}", policy.describe(), projection_name(args, constraint));
    tool_paths(path, &title, &series, radius)
}
