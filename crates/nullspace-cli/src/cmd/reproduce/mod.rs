//! `nullspace reproduce`: the thesis' experiments (docs/methods.md §5), printed beside the thesis'
//! numbers, drawn as the thesis draws them, and gathered into one report. Every experiment comes
//! from the library's registry (`nullspace::experiments::registry`).

mod fig36;
mod policy;
mod report;
mod show;

use crate::common::write_json;
use nullspace::experiments::registry::{self, ConstraintTrials, Details, Experiment, Report, RunOptions};
use nullspace::experiments::tables::Table;
use nullspace::sim::recipe::StartPoses;
use nullspace::{Error, Result};
use std::path::{Path, PathBuf};

/// The experiment names `reproduce` accepts: the registry's, then `all`.
fn experiment_names() -> clap::builder::PossibleValuesParser {
    let mut names = registry::names();
    names.push("all");
    clap::builder::PossibleValuesParser::new(names)
}

/// Reproduce one of the thesis' experiments (or all) and print it beside the thesis' numbers.
#[derive(clap::Args, Clone)]
pub struct Args {
    /// Experiment (every one of the registry, in order, with `all`).
    #[arg(value_parser = experiment_names())]
    pub experiment: String,
    /// Number of trials (default: the thesis' number for the experiment; at most 1000).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Also write the results as JSON to this file, replacing an existing one with a note (with
    /// `all`: one file per experiment, named
    /// FILE's stem plus the experiment, e.g. results-table-3.3.json).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Master seed; every trial derives its own stream from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// fig-3.6: trials with policy noise (default 10; each level is its own simulation and the
    /// exact estimator is unaffected by policy noise, so more trials only cost time).
    #[arg(long, value_name = "N")]
    pub policy_trials: Option<usize>,
    /// fig-3.6: trials on which the (slow) baseline also runs (default 1; 0 skips it).
    #[arg(long, value_name = "N")]
    pub baseline_trials: Option<usize>,
    /// fig-3.6: samples per set the baseline (and the closed form beside it) fits, evenly spaced
    /// over the set (default 2400 of 24 000).
    #[arg(long, value_name = "N")]
    pub baseline_samples: Option<usize>,
    /// Draw each experiment's figures into DIR as <experiment>.png and .svg, with the numbers
    /// drawn in <experiment>.plot.json (default: the --report directory, else the --json file's
    /// directory, else no figures). DIR is created if its parent exists.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Write DIR/report.md with every table and figure (and each experiment's JSON and figures
    /// in DIR), the stage times, the thread count, the version and the command lines to rerun it.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Print every noise level of the figures' cells and every estimator's full grids.
    #[arg(long)]
    pub verbose: bool,
    /// generalise: how the start poses are drawn, `ready` (around the ready pose, the default) or
    /// `uniform` (within half the joint limits; the same as `reproduce generalise-uniform`).
    /// `all` runs both.
    #[arg(long, value_name = "DRAW", value_parser = crate::common::one_of::<StartPoses>(&StartPoses::NAMES))]
    pub start_poses: Option<StartPoses>,
}

/// `path` with the experiment's name appended to its stem (`results.json` → `results-fig-3.6.json`).
fn json_for(path: &Path, experiment: &str) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "results".into());
    path.with_file_name(format!("{stem}-{experiment}.json"))
}

/// An error unless `dir` is a directory or can be created as one (its parent exists).
fn check_dir(dir: &Path, what: &str) -> Result<()> {
    if dir.exists() {
        return if dir.is_dir() {
            Ok(())
        } else {
            Err(Error::Invalid(format!("{what} '{}' exists and is not a directory", dir.display())))
        };
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(Error::Invalid(format!("{what} '{}': '{}' does not exist", dir.display(), parent.display())));
    }
    Ok(())
}

/// Creates `dir` (checked by [`check_dir`]).
fn make_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Where figures go: `--plot`, else `--report`, else the `--json` file's directory.
fn plot_dir(args: &Args) -> Option<PathBuf> {
    args.plot.clone().or_else(|| args.report.clone()).or_else(|| {
        args.json.as_ref().map(|j| match j.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        })
    })
}

/// One finished experiment: its report and the figure files written (relative to the plot dir).
pub struct Done {
    /// The run's report.
    pub report: Report,
    /// `<name>.png` of every figure drawn.
    pub figures: Vec<String>,
    /// The command line that reruns it alone.
    pub rerun: String,
}

/// The command line that reruns the experiment of `rep` alone with the options of `args`.
fn rerun(args: &Args, rep: &Report) -> String {
    let mut c = format!("nullspace reproduce {} --trials {} --seed {}", rep.name(), rep.trials(), args.seed);
    if matches!(rep.details, Details::Constraint(_)) {
        let extra = [
            ("--policy-trials", args.policy_trials),
            ("--baseline-trials", args.baseline_trials),
            ("--baseline-samples", args.baseline_samples),
        ];
        for (flag, v) in extra {
            if let Some(v) = v {
                c += &format!(" {flag} {v}");
            }
        }
    }
    c
}

/// Runs the named experiment(s).
pub fn run(args: Args) -> Result<()> {
    if let Some(json) = &args.json {
        crate::common::check_output(json, &[])?;
    }
    // Bounded before any work (0 policy or baseline trials skips those runs).
    let counts = [
        (args.trials, "--trials"),
        (args.policy_trials, "--policy-trials"),
        (args.baseline_trials, "--baseline-trials"),
    ];
    for (count, what) in counts {
        if let Some(t) = count.filter(|&t| what == "--trials" || t > 0) {
            nullspace::experiments::check_trials(t, what)?;
        }
    }
    let all = args.experiment == "all";
    let name = match (args.start_poses, args.experiment.as_str()) {
        (None, name) => name,
        (Some(draw), "generalise" | "generalise-uniform") => nullspace::experiments::generalise::experiment_name(draw),
        (Some(_), _) => {
            return Err(Error::Invalid("--start-poses is for `reproduce generalise` (`all` runs both draws)".into()))
        }
    };
    let experiments: Vec<&dyn Experiment> =
        if all { registry::registry().to_vec() } else { vec![registry::find(name)?] };
    let plots = plot_dir(&args);
    if let Some(d) = &plots {
        check_dir(d, "--plot")?;
    }
    if let Some(d) = &args.report {
        check_dir(d, "--report")?;
    }
    let command = crate::common::Provenance::here().command;
    let mut ran: Vec<(&dyn Experiment, Report)> = Vec::new();
    // `generalise` reuses `table-3.3`'s fields, fits and selections (same data and seeds).
    let memo = nullspace::experiments::memo::Memo::default();
    for (i, e) in experiments.iter().enumerate() {
        if i > 0 {
            println!();
        }
        let bars = policy::Bars::default();
        let opts = RunOptions {
            trials: args.trials,
            seed: args.seed,
            constraint: ConstraintTrials {
                policy_trials: args.policy_trials,
                baseline_trials: args.baseline_trials,
                baseline_samples: args.baseline_samples,
            },
            progress: &bars,
            memo: Some(&memo),
        };
        let mut rep = e.run(&opts)?;
        rep.command = command.clone();
        print(&rep, &args);
        ran.push((*e, rep));
    }
    // Files only once every experiment has run: a failure (or Ctrl-C) part-way writes nothing.
    let mut done = Vec::new();
    for (e, rep) in ran {
        let json = args.json.as_ref().map(|p| if all { json_for(p, e.name()) } else { p.clone() });
        if let Some(path) = &json {
            write_json(path, &rep)?;
            println!("wrote {}", path.display());
        }
        let mut figures = Vec::new();
        if let Some(dir) = &plots {
            make_dir(dir)?;
            for f in &rep.figures {
                let footer = format!(
                    "nullspace {}, seed {}, {}",
                    rep.version,
                    rep.seed,
                    nullspace::format::trials(rep.trials())
                );
                let drawn = crate::plot::figure::write(dir, f, &footer)?;
                let data = serde_json::json!({"version": rep.version, "command": rep.command, "figure": drawn});
                write_json(&dir.join(format!("{}.plot.json", f.name)), &data)?;
                figures.push(format!("{}.png", f.name));
            }
            let names: Vec<String> = rep.figures.iter().map(|f| format!("{}.png/.svg", f.name)).collect();
            println!("figures: {} in {}", names.join(", "), dir.display());
        }
        if let Some(dir) = &args.report {
            make_dir(dir)?;
            write_json(&dir.join(format!("{}.json", e.name())), &rep)?;
        }
        let rerun = rerun(&args, &rep);
        done.push(Done { report: rep, figures, rerun });
    }
    if all {
        let parts: Vec<String> =
            done.iter().map(|d| format!("{} {:.1} s", d.report.name(), d.report.seconds())).collect();
        println!();
        let total: f64 = done.iter().map(|d| d.report.seconds()).sum();
        println!("reproduce all: {} (total {total:.1} s)", parts.join(", "));
    }
    if let Some(dir) = &args.report {
        make_dir(dir)?;
        let path = report::write(dir, plots.as_deref(), &done, &command)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Prints one experiment's report.
fn print(rep: &Report, args: &Args) {
    match &rep.details {
        Details::Constraint(r) => {
            let o = nullspace::experiments::fig_3_6::Fig36Options::reproduce(
                args.trials,
                args.seed,
                args.policy_trials,
                args.baseline_trials,
                args.baseline_samples,
            );
            fig36::print(rep, r, &o, args.verbose)
        }
        Details::Policy(r) => match Table::parse(rep.name()) {
            Ok(t) => policy::print_table(t, rep, r),
            Err(_) => policy::print_fig(rep, r),
        },
        Details::Generalise(r) => policy::print_generalise(rep, r),
    }
}
