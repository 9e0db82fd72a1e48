//! `nullspace learn-constraint`: learn `Λ̃` (hence `Ñ`) of every constraint group of a dataset
//! and write the constraint model (JSON, docs/constraint.md).

use crate::common::{fmt_num, progress, timed};
use nullspace::constraint::{ConstraintSpec, Estimator, GroupEstimate, PhiSpec, TaskFeatures};
use nullspace::data::npz::read_array;
use nullspace::data::read_dataset;
use nullspace::metrics::projection::Normaliser;
use nullspace::{Error, Result};
use std::path::{Path, PathBuf};

/// Learn the constraint (Λ̃, hence Ñ) of every constraint group of a dataset.
///
/// One constraint is learnt per group of samples sharing a `constraint` label. The closed form
/// (default) takes the eigenvectors of D = Σ Φ_A u uᵀ Φ_Aᵀ with the S smallest eigenvalues (the
/// exact minimum of the thesis' objective, eq. 3.16); the baseline fits hyperspherical angles by
/// Levenberg–Marquardt (slow, for comparison). The forced-action method (docs/methods.md §3.1) learns from the
/// full actions U_full = A⁺b + Nπ when the task b(x) = W_b Φ_b(x) is linear in known task features
/// (--task-features): the smallest eigenvectors of Σ h hᵀ, h = [Φ_A u_full; −Φ_b], whose first T
/// columns give Λ̃. Example, the wiping data of table 3.3:
///   nullspace learn-constraint t33.npz --method forced --task-features fk --phi axes --out m.json
#[derive(clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Dataset file (.npz, or CSV with x0…, u0… columns) with X, U and optionally Phi_A, Pi, N and
    /// the constraint labels.
    pub data: PathBuf,
    /// Output model file (JSON, written atomically; an existing file is replaced, with a note).
    #[arg(long, value_name = "MODEL.json")]
    pub out: PathBuf,
    /// Where Phi_A comes from: `data` (the file's Phi_A), `jacobian` (the robot's 6×Q geometric
    /// Jacobian at q = the first Q state coordinates), `axes` (its 9×Q frame-axes Jacobian),
    /// `identity` (a constraint in joint space), `rbf:K` (K normalised RBF features of the state,
    /// φ(x) ⊗ I_Q, for a state-dependent constraint with no known Jacobian) or `rbf:auto` (the
    /// constant model or RBF models of several sizes, chosen by cross-validated NPOE on
    /// contiguous blocks of each group). Default: `data` if the file holds Phi_A, else `rbf:auto`.
    #[arg(long, value_name = "SOURCE")]
    pub phi: Option<PhiSpec>,
    /// Constraint dimension S for every group, or `auto` (the default: chosen from the
    /// noise-whitened spectrum, D w = μ M w with M = mean Φ_A Φ_Aᵀ, by its largest relative gap
    /// among the small values; see docs/constraint.md).
    #[arg(long, default_value = "auto", value_name = "S|auto")]
    pub dim: crate::common::Dim,
    /// Estimator: `closed-form` (with `--phi rbf:K` the state-dependent estimator), `baseline` or
    /// `forced` (forced action: reads U_full and needs --task-features).
    #[arg(long, default_value = "closed-form", value_name = "METHOD",
          value_parser = crate::common::one_of::<Estimator>(&Estimator::NAMES))]
    pub method: Estimator,
    /// Task features Φ_b(x) of `--method forced`, in which the task is linear, b = W_b Φ_b:
    /// `constant` (1), `state` ((x, 1)), `fk` ((t, x_T, y_T, 1) of the robot's end effector at
    /// q = the first Q state entries; the wiping task of table 3.3 is exactly linear in it) or
    /// `data` (the file's array Phi_b, N×R).
    #[arg(long, value_name = "constant|state|fk|data")]
    pub task_features: Option<TaskFeatures>,
    /// Robot for `--phi jacobian|axes` and `--task-features fk`: a preset (lwr3, ur5) or a robot
    /// TOML file. Default: lwr3.
    #[arg(long, value_name = "PRESET|FILE.toml|FILE.urdf")]
    pub robot: Option<String>,
    #[command(flatten)]
    pub chain: crate::common::ChainArgs,
    /// Only these groups (comma-separated labels), e.g. `--groups 0,3`.
    #[arg(long, value_delimiter = ',', value_name = "LABELS")]
    pub groups: Option<Vec<i64>>,
    /// Seed of k-means (RBF features) and of the baseline restarts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep the closed form as is: no refinement on the projection error Σ‖A⁺A u‖² (by default
    /// the closed form is refined by Levenberg–Marquardt; exact fits stay as they are).
    #[arg(long)]
    pub no_refine: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<()> {
    crate::common::check_output(&args.out, &[&args.data, Path::new(args.robot.as_deref().unwrap_or(""))])?;
    let (data, read_s) = timed(|| read_dataset(&args.data));
    let data = data?;
    let robot = args.chain.load_opt(args.robot.as_deref())?;
    let task_features = args.task_features;
    let spec = ConstraintSpec {
        estimator: args.method,
        phi: args.phi,
        dim: args.dim.given(),
        refine: !args.no_refine,
        task_features,
        robot,
        groups: args.groups.clone(),
        seed: args.seed,
    };
    let phi_b = match (args.method, task_features) {
        (Estimator::Forced, Some(TaskFeatures::Data)) => Some(read_array(&args.data, "Phi_b").map_err(|e| {
            Error::Invalid(format!("--task-features data reads the task features from an array 'Phi_b' (N×R): {e}"))
        })?),
        _ => None,
    };
    let groups = nullspace::constraint::select_groups(&data, args.groups.as_deref())?;
    let pb = progress(groups.len() as u64, "groups");
    let fit = spec.fit(&data, phi_b.as_ref(), &|| pb.inc(1)).map_err(|e| match e {
        Error::Invalid(m) if m.contains("'U_full'") => Error::Invalid(format!("{}: {m}", args.data.display())),
        e => e,
    });
    pb.finish_and_clear();
    let fit = fit?;
    let (model, times) = (&fit.model, &fit.seconds);
    let task = match &fit.task {
        Some((f, r)) => format!(" on U_full with task features {f} (R = {r})"),
        None => String::new(),
    };
    println!(
        "{}: {} samples, {} group(s), P = {}, Q = {}, Phi_A = {}, method {}{task} (read in {:.2} s)",
        args.data.display(),
        data.len(),
        groups.len(),
        data.p,
        data.q,
        fit.phi,
        args.method,
        read_s
    );
    // Saved before the report is printed, so a closed stdout cannot lose the model.
    model.save(&args.out)?;
    // Metrics per group, each normalised over its own samples.
    let header = format!(
        "{:>8} {:>8} {:>4} {:>9} {:<50} {:>10} {:>10} {:>9}",
        "group",
        "samples",
        "T",
        "S",
        match (args.method, args.dim.given()) {
            (Estimator::Forced, _) => "spectrum S is read from (whitened, of h hᵀ)",
            (Estimator::ClosedForm, None) => "spectrum S is read from (whitened; RBF: local)",
            _ => "smallest eigenvalues (of D/N; RBF: local)",
        },
        "NPOE",
        "NPPE",
        "time (s)"
    );
    println!("{header}");
    let mut normaliser = None;
    for (g, secs) in model.groups.iter().zip(times) {
        let idx = &groups.iter().find(|(l, _)| *l == g.constraint).map(|(_, i)| i.clone()).unwrap_or_default();
        let sub = data.subset(idx);
        let e = model.errors(&sub)?;
        normaliser = Some(e.normaliser);
        let spectrum = g.dim_spectrum.as_ref().unwrap_or(&g.eigenvalues);
        let shown: Vec<String> =
            spectrum.iter().take((g.dim + 2).min(spectrum.len()).max(3)).map(|v| format!("{v:.2e}")).collect();
        println!(
            "{:>8} {:>8} {:>4} {:>9} {:<50} {:>10} {:>10} {:>9}",
            g.constraint,
            g.samples,
            g.t,
            format!("{}{}", g.dim, if g.dim_auto { " (auto)" } else { "" }),
            shown.join(" "),
            fmt_num(e.npoe),
            e.nppe.map_or("-".to_string(), fmt_num),
            format!("{secs:.4}")
        );
        if let Some(note) = g.feature_note() {
            println!("note: {note}");
        }
        if let GroupEstimate::Rbf { rbf: r, ridge: k } = &g.estimate {
            println!(
                "{:>8} RBF: K = {} features, ridge {k:.0e}; S read from the local action spectrum above",
                "",
                r.len()
            );
        }
        if let Some(o) = &g.objectives {
            println!(
                "{:>8} projection error mean ‖A⁺Au‖²: closed form {}, refined {} ({} Levenberg–Marquardt steps)",
                "",
                fmt_num(o.closed_form),
                fmt_num(o.refined),
                o.iterations
            );
            if let Some((cf, rf)) = o.cv {
                println!(
                    "{:>8} held-out NPOE (5 contiguous blocks): closed form {}, refined {}: refinement {}",
                    "",
                    fmt_num(cf),
                    fmt_num(rf),
                    if rf < cf { "kept" } else { "not kept" }
                );
            }
        }
        if let Some(sel) = &g.selection {
            print_selection(sel);
        }
    }
    if normaliser == Some(Normaliser::Actions) {
        println!("(no Pi in the data: NPOE is normalised by the variance of U instead of that of the true policy)");
    }
    if let Some(d) = &model.diagnostics {
        print_diagnostics(d);
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// Per group its action rank and how clear `S` was; the directions constrained in every group;
/// the warnings (also on stderr).
fn print_diagnostics(d: &nullspace::constraint::diagnostics::Diagnostics) {
    println!("diagnostics:");
    for g in &d.groups {
        let s = match (g.gap, g.clear) {
            (None, _) => "given".to_string(),
            (Some(gap), true) => format!("clear-cut (gap {gap:.3e}×)"),
            (Some(gap), false) => format!(
                "ambiguous (gap {gap:.3}×{})",
                g.alternative.map_or(String::new(), |(s, a)| format!("; S = {s}: gap {a:.3}×"))
            ),
        };
        println!("{:>8} actions of rank {} of Q = {}; S = {} {s}", g.constraint, g.rank, g.q, g.dim);
    }
    if let Some(c) = &d.common {
        if c.directions.is_empty() {
            println!("  no direction (of Phi_A = {}) is constrained in every group", c.phi);
        } else {
            println!(
                "  constrained in every group (no policy can be learnt along them), in the space of Phi_A = {}:",
                c.phi
            );
            for v in &c.directions {
                let s: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
                println!("    [{}]", s.join(", "));
            }
        }
    }
    for w in d.groups.iter().flat_map(|g| &g.warnings) {
        println!("warning: {w}");
        eprintln!("warning: {w}");
    }
}

/// The candidates of `rbf:auto` and its choice, one line each.
fn print_selection(sel: &nullspace::constraint::selection::Selection) {
    println!(
        "{:>8} model selection: CV-NPOE on {} contiguous blocks (ties, within {} % or one standard error, go to the simpler model)",
        "",
        sel.folds,
        sel.tie_tolerance * 100.0
    );
    println!("{:>10} {:<10} {:>8} {:>12} {:>12}", "", "model", "ridge", "closed form", "refined");
    for (i, c) in sel.candidates.iter().enumerate() {
        println!(
            "{:>10} {:<10} {:>8} {:>12} {:>12}{}",
            "",
            c.name(),
            c.ridge.map_or("-".to_string(), |r| format!("{r:.0e}")),
            fmt_num(c.closed_form),
            c.refined.map_or("-".to_string(), fmt_num),
            if i == sel.chosen { "  <- chosen" } else { "" }
        );
    }
}
