//! `nullspace reproduce`: the thesis' experiments (docs/methods.md §5), printed beside the thesis' numbers.

mod fig36;
mod policy;

use nullspace::{Error, Result};
use std::path::PathBuf;

/// Arguments of `reproduce`.
#[derive(clap::Args, Clone)]
pub struct Args {
    /// Experiment: fig-3.6, fig-3.8, table-3.1, table-3.2, table-3.3, or all.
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
}

/// The arguments for one experiment of `all`: its own JSON file beside the one given.
fn for_experiment(args: &Args, experiment: &str) -> Args {
    let mut a = args.clone();
    if let Some(path) = &args.json {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "results".into());
        a.json = Some(path.with_file_name(format!("{stem}-{experiment}.json")));
    }
    a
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
    match args.experiment.as_str() {
        "fig-3.6" => fig36::run(&args).map(drop),
        "fig-3.8" | "table-3.1" | "table-3.2" | "table-3.3" => policy::run(&args, &args.experiment).map(drop),
        "all" => {
            let mut times = vec![("fig-3.6", fig36::run(&for_experiment(&args, "fig-3.6"))?)];
            for e in ["fig-3.8", "table-3.1", "table-3.2", "table-3.3"] {
                println!();
                times.push((e, policy::run(&for_experiment(&args, e), e)?));
            }
            let parts: Vec<String> = times.iter().map(|(e, s)| format!("{e} {s:.1} s")).collect();
            println!();
            println!("reproduce all: {} (total {:.1} s)", parts.join(", "), times.iter().map(|t| t.1).sum::<f64>());
            Ok(())
        }
        other => Err(Error::Invalid(format!(
            "unknown experiment '{other}' (expected fig-3.6, fig-3.8, table-3.1, table-3.2, table-3.3 or all)"
        ))),
    }
}
