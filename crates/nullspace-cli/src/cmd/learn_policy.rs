//! `nullspace learn-policy`: learn the unconstrained policy π̃ with LWCC, LWCP or DPL (docs/methods.md §4).

use crate::common::{fmt_num, progress, spinner, timed};
use nalgebra::DMatrix;
use nullspace::constraint::ConstraintModel;
use nullspace::data::{read_dataset, TaskPoints};
use nullspace::policy::fields::read_centres_csv;
use nullspace::policy::{Method, Policy, PolicySpec, Stage};
use nullspace::{Dataset, Error, Result};
use std::path::PathBuf;

/// Learn the unconstrained policy π̃ with LWCC, LWCP or DPL.
///
/// Learns π̃ with the objective --method and writes it as a policy file (JSON, tagged with its
/// model class; docs/policy.md). The model class is --model:
///   auto (the default)  every candidate of docs/policy.md's family scored by cross-validation
///                       on the objective's own residual (no true π or N), leaving out one
///                       constraint group at a time (one trajectory when the data hold one group,
///                       one of 5 contiguous blocks of samples without trajectories; printed):
///                       local linear models at field widths s, 4s, 16s, 64s, 256s (narrowing
///                       while the score improves) with the exact solve and with the thesis'
///                       cut-off rtol 1e-3, the global RBF models rbf:K,w=W (K = 20, 50, 100;
///                       W = 1, 4, 16), the additive models and the task-space members the data
///                       and --robot allow, each with ridges 1e-9 … 1e-1; the lowest score wins,
///                       within 0.1 % the fewest parameters. Prints every score and the choice.
///   local               local linear models π_m(x) = B_m (x, 1) on Gaussian receptive fields
///                       (thesis eq. 2.18; JSON: method, centres M×P, var, weights, B M×Q×(P+1)).
///                       Fields are placed by k-means followed by the coverage rule (every training
///                       state has a weight ≥ 0.7 in some field), with var = σ(X)/s; or given with
///                       --centres and --var. The width (without --scale or --centres) and the
///                       cut-off (without --rtol or --ridge) are chosen by auto's
///                       cross-validation among the same candidates, printed. Chosen when
///                       --model is not given but an option of local models is (--scale,
///                       --centres, --initial-centres, --normalised-weights, --min-weight,
///                       --rtol, --ridge).
///   rbf, additive, task the members of that class in auto's family, scored as auto scores
///                       them (rbf: the number of centres K and the width W chosen).
///   rbf:K[,w=W],        one parametric model (a class of docs/policy.md's registry), with
///   task:…, poly:D      --ridge (default 1e-7); rbf:K takes its K centres and variance from
///                       --centres and --var when given.
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Training data (Dataset .npz or CSV: X, U, and for --true-n also N; labels `constraint` for
    /// --constraint-model).
    pub data: PathBuf,
    /// Objective: lwcc (constraint-consistent learning, thesis eq. 2.14), lwcp (constrained
    /// policy learning with the projections Ñ, eq. 3.11) or dpl (direct regression of U, eq. 2.8).
    #[arg(long, value_parser = crate::common::one_of::<Method>(&Method::NAMES))]
    pub method: Method,
    /// Output policy file (JSON), written atomically; an existing file is replaced, with a note.
    #[arg(long)]
    pub out: PathBuf,
    /// Scale factor s of the field width var = σ(X)/s (thesis eq. 3.28); larger s, thinner fields
    /// and more models (default: chosen by cross-validation among 1, 4, 16, 64, 256). Thesis: 1
    /// (Table 3.1), 25 (Table 3.2), 9 (Table 3.3).
    #[arg(long)]
    pub scale: Option<f64>,
    /// Centres file instead of k-means: CSV, one centre per row, P numbers, no header. Needs --var.
    /// The fields of local models, or with --model rbf:K the K centres of the global RBF model.
    #[arg(long, requires = "var")]
    pub centres: Option<PathBuf>,
    /// Field (or RBF) variance var of w = exp(−‖x − c‖²/(2 var)), with --centres.
    #[arg(long, requires = "centres")]
    pub var: Option<f64>,
    /// Normalise each sample's weights across models when fitting (as the MATLAB CCL toolbox does).
    #[arg(long)]
    pub normalised_weights: bool,
    /// LWCP: constraint model (from `learn-constraint`) giving Ñ for every constraint group.
    #[arg(long, conflicts_with = "true_n")]
    pub constraint_model: Option<PathBuf>,
    /// LWCP: use the true projections N stored in the data (an oracle, for diagnosis).
    #[arg(long)]
    pub true_n: bool,
    /// Number of k-means centres to start from (default: half a greedy cover of the data).
    #[arg(long)]
    pub initial_centres: Option<usize>,
    /// Samples weighing less than this in a model are left out of its fit (default 1e-4).
    #[arg(long)]
    pub min_weight: Option<f64>,
    /// Relative eigenvalue cut-off of each model's minimum-norm (pseudo-inverse) solve:
    /// directions of the Hessian with eigenvalues below rtol·λ_max are left out.
    /// Default: chosen by cross-validation between 1e-12 (exact) and 1e-3 (the thesis').
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Instead of the pseudo-inverse, a Cholesky solve of (H + ridge·tr(H)/dim·I) b = g
    /// (about 20 times faster per model; e.g. 1e-2).
    #[arg(long)]
    pub ridge: Option<f64>,
    /// Seed of the k-means draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Model class (docs/policy.md, "Model classes"): `auto` (default; see above), `local`
    /// (local linear models, the thesis'), `rbf:K[,w=W]` (global RBF model, W times the
    /// nearest-centre variance), `additive:K[,diag]`, `poly:D` (monomials of the
    /// state up to degree D) or a task-space member
    /// `task:J=<joint|base.ROWS|tool.ROWS>,y=<q|tool-pose|point.tool[.xy]|point.base[.xy]>,
    /// v=<linear|rbf:K|rbf+linear:K>`, e.g. task:J=tool.xy,y=point.tool.xy,v=rbf:200.
    #[arg(long)]
    pub model: Option<String>,
    /// The arm whose kinematics task-space models use (preset name or TOML file).
    #[arg(long, default_value = "lwr3", value_name = "PRESET|FILE.toml|FILE.urdf")]
    pub robot: String,
    #[command(flatten)]
    pub chain: crate::common::ChainArgs,
    /// Which state columns are a task point, for the `point.*` features of task-space models
    /// (and their candidates in auto), where the data file does not say (recordings, CSV):
    /// COLS[:FRAME], COLS 1 to 3 state columns (0-based index 7 or CSV name x7) along the base
    /// frame's x, y, z; FRAME base (origin at the base, the default) or base@X,Y,Z (origin at that
    /// point, m). The wiping data's map: 7,8:base@0.4,0,0.2. Replaces the data file's map.
    #[arg(long, value_name = "COLS[:FRAME]", conflicts_with = "scene")]
    pub task_points: Option<TaskPoints>,
    /// A scene file giving the task-point map with any axes: JSON {"task_points": {"columns":
    /// [7, 8], "origin": [0.4, 0, 0.2], "axes": [[1, 0, 0], [0, 1, 0]]}} (docs/recordings.md).
    #[arg(long, value_name = "SCENE.json")]
    pub scene: Option<PathBuf>,
}

/// The data's task-point map from --task-points or --scene, checked against the states; `None`
/// keeps the data file's own.
fn task_points(args: &Args, p: usize) -> Result<Option<TaskPoints>> {
    if let Some(t) = &args.task_points {
        t.check(p).map_err(|e| e.within("--task-points"))?;
        return Ok(Some(t.clone()));
    }
    args.scene.as_deref().map(|s| TaskPoints::from_scene(s, p)).transpose()
}

/// The projections LWCP needs, from the flags (None for the other methods).
fn projections(args: &Args, method: Method, data: &Dataset) -> Result<Option<Vec<DMatrix<f64>>>> {
    if method != Method::Lwcp {
        if args.true_n || args.constraint_model.is_some() {
            return Err(Error::Invalid(format!("--true-n and --constraint-model are for lwcp, not {}", method.name())));
        }
        return Ok(None);
    }
    if args.true_n {
        if data.n.is_none() {
            return Err(Error::Invalid(format!("--true-n: {} holds no true projections 'N'", args.data.display())));
        }
        return Ok(Some((0..data.len()).map(|i| data.projection(i).expect("N present")).collect()));
    }
    match &args.constraint_model {
        Some(path) => constraint_projections(path, data),
        None => {
            Err(Error::Invalid("lwcp needs the projections: give --constraint-model MODEL.json or --true-n".into()))
        }
    }
}

/// Ñ of every sample from a learnt constraint model.
fn constraint_projections(path: &std::path::Path, data: &Dataset) -> Result<Option<Vec<DMatrix<f64>>>> {
    let model = ConstraintModel::load(path)?;
    let proj = model.projections(data).map_err(|e| e.within(path.display()))?;
    Ok(Some(proj))
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    let method = args.method;
    let inputs = [Some(&args.data), args.centres.as_ref(), args.constraint_model.as_ref(), args.scene.as_ref()];
    crate::common::check_output(&args.out, &inputs.iter().flatten().map(|p| p.as_path()).collect::<Vec<_>>())?;
    let (data, t_read) = timed(|| read_dataset(&args.data));
    let mut data = data?;
    if let Some(t) = task_points(&args, data.p)? {
        data.task_points = Some(t);
    }
    let proj = projections(&args, method, &data)?;
    let fields = match (&args.centres, args.var) {
        (Some(c), Some(v)) => Some((read_centres_csv(c, data.p)?, v)),
        _ => None,
    };
    let spec = PolicySpec {
        method,
        model: args.model.as_deref().map(str::parse).transpose()?,
        scale: args.scale,
        fields,
        normalised_weights: args.normalised_weights,
        initial_centres: args.initial_centres,
        min_weight: args.min_weight,
        rtol: args.rtol,
        ridge: args.ridge,
        seed: args.seed,
        robot: Some(args.chain.load(&args.robot)?),
    };
    let bar = std::sync::Mutex::new(None::<indicatif::ProgressBar>);
    let show = |stage: Stage| {
        let mut b = bar.lock().unwrap_or_else(|e| e.into_inner());
        let next = match stage {
            Stage::Tick => {
                if let Some(b) = b.as_ref() {
                    b.inc(1)
                }
                return;
            }
            Stage::Models(n) => progress(n, "fit"),
            Stage::Fields => spinner("centres"),
            Stage::Select => spinner("select"),
            Stage::Fit => spinner("fit"),
        };
        if let Some(old) = b.replace(next) {
            old.finish_and_clear()
        }
    };
    let fitted = spec.fit(&data, proj.as_deref(), &show);
    if let Some(b) = bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
        b.finish_and_clear()
    }
    let fit = fitted?;
    fit.policy.save(&args.out)?;
    if let Some(s) = &fit.selection {
        println!("folds           {}", s.folds);
        println!("candidates (score: held-out residual / Σ‖u‖²; * the choice)");
        for (i, c) in s.candidates.iter().enumerate() {
            let mark = if i == s.chosen { "*" } else { " " };
            println!(
                "{mark} {:44} {:<14} parameters {:6} score {}",
                c.model,
                c.regulariser,
                c.parameters,
                fmt_num(c.score)
            );
        }
    }
    println!("method          {}", method.name());
    println!("samples         {} (P = {}, Q = {})", data.len(), data.p, data.q);
    match (&fit.policy, &fit.selection) {
        (policy, Some(s)) => {
            if let Policy::LocalLinear(p) = policy {
                println!("local models    {}", p.models());
                println!("var             {}", fmt_num(p.fields.var));
            }
            println!(
                "model           {} ({}), chosen by cross-validation",
                policy.describe(),
                s.candidates[s.chosen].regulariser
            );
            println!("time            read {t_read:.2} s, select {:.2} s", fit.fit_secs);
        }
        (Policy::Parametric(p), None) => {
            println!("model           {} (ridge {})", p.model.spec(), fmt_num(p.ridge));
            println!("time            read {t_read:.2} s, fit {:.2} s", fit.fit_secs);
        }
        (Policy::LocalLinear(p), None) => {
            println!("local models    {}", p.models());
            println!("var             {}", fmt_num(p.fields.var));
            println!("weights         {}", p.fields.weighting.name());
            println!("time            read {t_read:.2} s, centres {:.2} s, fit {:.2} s", fit.fields_secs, fit.fit_secs);
        }
    }
    println!("wrote           {}", args.out.display());
    Ok(())
}
