//! `reproduce fig-3.8 | table-3.1 | table-3.2 | table-3.3`: the policy-learning experiments
//! (docs/methods.md §5), printed beside the thesis' numbers, with model counts and stage timings.

use super::Args;
use crate::common::{progress, spinner, write_json};
use indicatif::ProgressBar;
use nullspace::experiments::fig_3_8::{run_fig_3_8, NOISE_LEVELS, SCALE, THESIS};
use nullspace::experiments::tables::{run_table, ExperimentResult, Progress, Table, TableSize};
use nullspace::experiments::MeanStd;
use nullspace::Result;
use std::sync::Mutex;

/// Progress bars on stderr, one per stage (a spinner where the stage has no unit count).
struct Bars(Mutex<Option<ProgressBar>>);

impl Progress for Bars {
    fn start(&self, stage: &str, total: u64) {
        let pb = if total > 0 { progress(total, stage) } else { spinner(stage) };
        *self.0.lock().expect("progress lock") = Some(pb);
    }
    fn inc(&self, n: u64) {
        if let Some(pb) = self.0.lock().expect("progress lock").as_ref() {
            pb.inc(n);
        }
    }
    fn finish(&self) {
        if let Some(pb) = self.0.lock().expect("progress lock").take() {
            pb.finish_and_clear();
        }
    }
}

/// `mean ± std` scaled by `f`, in a fixed width.
fn ms(m: &MeanStd, f: f64) -> String {
    let s = format!("{} ± {}", sig(m.mean * f), sig(m.std * f));
    format!("{s:<24}")
}

/// Five significant digits, scientific for very small or large numbers.
fn sig(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
        format!("{v:.4e}")
    } else {
        let digits = if v == 0.0 { 4 } else { (4 - v.abs().log10().floor() as i32).max(0) as usize };
        format!("{v:.digits$}")
    }
}

fn print_stages(r: &ExperimentResult) {
    let parts: Vec<String> = r.stages.0.iter().map(|(n, s)| format!("{n} {s:.1} s")).collect();
    println!("time: {} (total {:.1} s)", parts.join(", "), r.seconds);
    let mut dims = r.constraint_dims.clone();
    dims.sort_unstable();
    dims.dedup();
    println!("constraints: closed-form Λ̃ per training constraint with S = {dims:?} given");
}

/// The fraction of test states inside a receptive field: the rest is extrapolation.
fn print_coverage(r: &ExperimentResult) {
    if let Some(c) = &r.test_coverage {
        println!(
            "test states inside a receptive field (largest weight ≥ 0.7, as every training state): {:.1} ± {:.1} %;",
            100.0 * c.mean,
            100.0 * c.std
        );
        println!("  predictions elsewhere extrapolate the local models (docs/policy.md, \"Why our wiping errors are larger\").");
    }
}

fn print_table(table: Table, r: &ExperimentResult) {
    let f = if table == Table::T31 { 1e3 } else { 1.0 };
    let unit = if table == Table::T31 { " (errors ×10⁻³, as the thesis prints them)" } else { "" };
    println!("{}: {}", table.name(), table.description());
    println!("{} trials, mean ± std{unit}", r.trials);
    println!();
    println!("{:<14}{:<24}{:<24}{:<24}local models", "method", "NUPE", "NCPE", "NCCE");
    for (row, th) in r.rows.iter().zip(table.thesis()) {
        let name = row.method.to_uppercase();
        println!(
            "{:<14}{}{}{}{}",
            format!("{name} ours"),
            ms(&row.nupe, f),
            ms(&row.ncpe, f),
            ms(&row.ncce, f),
            format!("{:.0} ± {:.0}", row.models.mean, row.models.std)
        );
        let t: Vec<String> = th.values.iter().map(|(m, s)| format!("{:<24}", format!("{m} ± {s}"))).collect();
        println!("{:<14}{}{}", format!("{name} thesis"), t.concat(), table.thesis_models().unwrap_or("-"));
    }
    for row in r.rows.iter().skip(2) {
        let label = format!("{} auto", row.method.trim_start_matches("auto-").to_uppercase());
        let (nupe, ncpe, ncce) = (ms(&row.nupe, f), ms(&row.ncpe, f), ms(&row.ncce, f));
        println!("{label:<14}{nupe}{ncpe}{ncce}{:.0} parameters", row.models.mean);
    }
    if !r.selected.is_empty() {
        println!("auto: --model auto per trial and objective (docs/policy.md, \"Model classes\"):");
        for s in &r.selected {
            println!("  {s}");
        }
    }
    println!();
    print_coverage(r);
    print_stages(r);
    if table != Table::T32 {
        println!("note: the data are noise-free, as the thesis' tables do not state a noise level.");
    }
}

fn print_fig(r: &ExperimentResult) {
    println!(
        "fig-3.8: joint-limit avoidance under 4 coordinate sets, 10 poses × 10 trajectories × 60 steps, policy noise;"
    );
    println!("LWCP with Λ̃ learnt per training set, s = {SCALE}; test: last trajectory of the last pose under the last set (60 samples)");
    println!("{} trials per noise level, mean ± std", r.trials);
    println!();
    println!("{:<8}{:<24}{:<24}{:<24}local models", "noise", "NCPE", "NCCE", "NUPE");
    for row in &r.rows {
        println!(
            "{:<8}{}{}{}{}",
            format!("{:.0} %", row.noise.unwrap_or(0.0) * 100.0),
            ms(&row.ncpe, 1.0),
            ms(&row.ncce, 1.0),
            ms(&row.nupe, 1.0),
            format!("{:.0} ± {:.0}", row.models.mean, row.models.std)
        );
    }
    println!("thesis: {THESIS} (the thesis omits NUPE, \"consistently high\")");
    println!();
    print_coverage(r);
    print_stages(r);
    println!("note: stage times are summed over runs, which run in parallel.");
}

/// Runs one of the policy-learning experiments and prints it; returns its wall-clock seconds.
pub fn run(args: &Args, experiment: &str) -> Result<f64> {
    let bars = Bars(Mutex::new(None));
    let result = if experiment == "fig-3.8" {
        let r = run_fig_3_8(args.trials.unwrap_or(10), args.seed, &NOISE_LEVELS, None, &bars)?;
        print_fig(&r);
        r
    } else {
        let table = Table::parse(experiment)?;
        let r =
            run_table(table, args.trials.unwrap_or(table.default_trials()), args.seed, &TableSize::default(), &bars)?;
        print_table(table, &r);
        r
    };
    if let Some(path) = &args.json {
        write_json(path, &result)?;
    }
    Ok(result.seconds)
}
