//! `nullspace rollout`: a learnt policy in closed loop on the simulated arm under a wiping surface,
//! beside the true wiping policy (docs/policy.md, "Closed loop").

use crate::common::{check_output, fmt_num, timed, write_json};
use nullspace::data::atomic::check_distinct;
use nullspace::data::npz::write_arrays;
use nullspace::experiments::MeanStd;
use nullspace::policy::Policy;
use nullspace::robot::Robot;
use nullspace::sim::closed_loop::{ClosedLoop, Comparison, PathMetrics, SurfaceFrame};
use nullspace::sim::recipe::{parse_surface, random_start_pose, ready_start_pose, StartPoses, Q0};
use nullspace::sim::{LearntPolicy, SurfaceConstraint, Wiping, DT};
use nullspace::{Error, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Drive a learnt policy in closed loop under a wiping surface, beside the true policy.
///
/// The simulated LWR-III executes q̇ = A⁺b + N π̃(x) (thesis eq. 2.2) under the surface: A and b are
/// the surface's true constraint and task-space policy (contact, tool axes in the plane), π̃ the
/// learnt policy (any model class: local linear, rbf:K, task:…), with 10 Euler substeps per step
/// of dt = 0.05 s and no noise. The true wiping policy is driven from the same start pose under the
/// same surface, and each tool path is compared with it:
///   mean, RMS, max   distance to the true tool position at the same step (mm);
///   radius           mean distance to the wiping target over the second half, and its relative
///                    error against the true policy's (the true policy wipes at r = 100 mm);
///   end height       distance from the surface at the end (contact);
///   wipes            on the surface (1 mm), radius within 25 % of r, at least half the true turns.
/// The policy's states must be (q, c_x, c_y), as in the wiping data of `simulate table-3.x`.
///
/// Writes --out (.npz): `q`, `tool`, `surface` (the learnt policy's joint angles, base-frame tool
/// positions and surface coordinates, starts × (steps+1) × 7 or 3; NaN after a diverged rollout)
/// and `true_q`, `true_tool`, `true_surface` (the true policy's). Prints one line per start and the
/// mean ± std; --json writes the same summary.
///
/// Examples:
///   nullspace simulate table-3.3 --seed 1 --out wipe.npz
///   nullspace learn-policy wipe.npz --method lwcp --constraint-model c.json --model auto --out p.json
///   nullspace rollout p.json --surface 10,-5,0.1,0.05 --start-poses ready:5 --seed 99 --out r.npz
///   nullspace rollout p.json --surface random:1:7 --out r.npz     (surface 7 of `--seed 1` data)
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Policy file (from learn-policy, or policy.json of a model bundle).
    #[arg(value_name = "POLICY.json")]
    pub policy: PathBuf,
    /// The wiping surface: ALPHA,BETA,CX,CY (tilts about base x then y in degrees, wiping centre
    /// in the nominal frame at (0.4, 0, 0.2) in metres) or random:SEED:LABEL (surface LABEL of
    /// the wiping data `simulate … --seed SEED` writes).
    #[arg(long, value_name = "ALPHA,BETA,CX,CY|random:SEED:LABEL")]
    pub surface: String,
    /// A start pose (joint angles in rad, comma-separated); repeat for several. Default: the ready
    /// pose q0 = (0, 0, 0, π/2, 0, −π/2, 0) unless --start-poses is given.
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
}

/// The summary file (`--json`).
#[derive(Debug, Serialize)]
struct Summary {
    format: &'static str,
    version: u32,
    policy: String,
    model: String,
    surface: SurfaceConstraint,
    target: [f64; 3],
    steps: usize,
    dt: f64,
    runs: Vec<Run>,
    mean_to_true_mm: MeanStd,
    radius_error: MeanStd,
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
fn starts(args: &Args, robot: &Robot) -> Result<Vec<Vec<f64>>> {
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
            StartPoses::Ready => ready_start_pose(robot, &Q0, args.seed, k),
            StartPoses::Uniform => random_start_pose(robot, args.seed, k),
        }));
    }
    if out.is_empty() {
        out.push(Q0.to_vec());
    }
    Ok(out)
}

/// Checks the flags and reads the inputs.
fn check(args: &Args) -> Result<(Policy, SurfaceConstraint, Vec<Vec<f64>>)> {
    if args.steps < 2 {
        return Err(Error::Invalid(format!("--steps must be at least 2, got {}", args.steps)));
    }
    let mut outs: Vec<&Path> = vec![&args.out];
    if let Some(j) = &args.json {
        outs.push(j);
    }
    check_distinct(&outs)?;
    for o in &outs {
        check_output(o, &[&args.policy])?;
    }
    let surface = parse_surface(&args.surface)?;
    let robot = Robot::lwr3();
    let starts = starts(args, &robot)?;
    let policy = Policy::load(&args.policy)?;
    let context = nullspace::sim::Constraint::context(&surface).len();
    if policy.q() != robot.dof() || policy.p() != robot.dof() + context {
        return Err(Error::Shape(format!(
            "{}: the policy maps states of dimension {} to {} actions; a wiping rollout of the {}-joint LWR-III needs \
             states (q, c_x, c_y) of dimension {} and {} actions",
            args.policy.display(),
            policy.p(),
            policy.q(),
            robot.dof(),
            robot.dof() + context,
            robot.dof()
        )));
    }
    Ok((policy, surface, starts))
}

/// Writes the paths: per start `(steps+1) × width` rows, NaN where a rollout ended early.
fn write_paths(path: &Path, runs: &[Comparison], steps: usize) -> Result<()> {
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
            fill(qs, 7, &mut q);
            fill(&world, 3, &mut tool);
            fill(&surface, 3, &mut surf);
        }
        arrays.push((format!("{prefix}q"), 7, q));
        arrays.push((format!("{prefix}tool"), 3, tool));
        arrays.push((format!("{prefix}surface"), 3, surf));
    }
    let refs: Vec<(&str, Vec<usize>, &[f64])> =
        arrays.iter().map(|(name, w, v)| (name.as_str(), vec![runs.len(), n, *w], v.as_slice())).collect();
    write_arrays(path, &refs)
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    let (policy, surface, starts) = check(&args)?;
    let robot = Robot::lwr3();
    let wiping = Wiping::default();
    let cl = ClosedLoop {
        robot: &robot,
        surface: &surface,
        truth: &wiping,
        radius: wiping.radius,
        steps: args.steps,
        dt: DT,
    };
    let learnt = LearntPolicy::new(&policy)?;
    let (runs, secs) = timed(|| cl.compare(&learnt, &starts));
    let runs = runs?;
    write_paths(&args.out, &runs, args.steps)?;
    let ok: Vec<&PathMetrics> = runs.iter().filter_map(|c| c.metrics.as_ref()).collect();
    let summary = Summary {
        format: "nullspace-rollout",
        version: 1,
        policy: args.policy.display().to_string(),
        model: policy.describe(),
        surface,
        target: surface.target().into(),
        steps: args.steps,
        dt: DT,
        runs: runs
            .iter()
            .zip(&starts)
            .map(|(c, s)| Run { start: s.clone(), metrics: c.metrics, error: c.path.as_ref().err().cloned() })
            .collect(),
        mean_to_true_mm: MeanStd::of(&ok.iter().map(|m| m.mean_to_true_mm).collect::<Vec<_>>()),
        radius_error: MeanStd::of(&ok.iter().map(|m| m.radius_error).collect::<Vec<_>>()),
        finished: ok.len(),
        wiping: ok.iter().filter(|m| m.wipes).count(),
    };
    if let Some(j) = &args.json {
        write_json(j, &summary)?;
    }
    let frame = SurfaceFrame::of(&surface);
    let n = surface.n();
    println!(
        "policy {} ({}) under surface n = ({:.3}, {:.3}, {:.3}), target ({:.3}, {:.3}, {:.3}) m; {} steps of {DT} s from {} start pose(s)",
        args.policy.display(),
        summary.model,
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
        "  {:>5}  {:>10}  {:>10}  {:>10}  {:>10}  {:>10}  {:>11}  wipes",
        "start", "mean (mm)", "RMS (mm)", "max (mm)", "radius", "true r", "end height"
    );
    for (k, c) in runs.iter().enumerate() {
        match (&c.metrics, &c.path) {
            (Some(m), _) => println!(
                "  {k:>5}  {:>10.2}  {:>10.2}  {:>10.2}  {:>7.1} mm  {:>7.1} mm  {:>8.3} mm  {}",
                m.mean_to_true_mm,
                m.rms_to_true_mm,
                m.max_to_true_mm,
                m.radius_mm,
                m.true_radius_mm,
                m.final_off_surface_mm,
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
        "  wrote {}{}",
        args.out.display(),
        args.json.as_ref().map_or(String::new(), |j| format!(", {}", j.display()))
    );
    Ok(())
}
