//! `reproduce fig-3.6`: the constraint-learning experiment of the thesis' §3.5.1 (docs/methods.md §5),
//! printed as NPPE and NPOE tables (constraint sets × noise levels) per noise kind and estimator.

use super::Args;
use crate::common::{fmt_num, progress, write_json};
use nullspace::experiments::fig_3_6::{fits, run as run_experiment, Estimator, Fig36Options, Fig36Results, Fig36Row};
use nullspace::sim::NoiseKind;
use nullspace::Result;

/// Runs Figure 3.6's experiment and prints it; returns its wall-clock seconds.
pub fn run(args: &Args) -> Result<f64> {
    let o = Fig36Options::reproduce(
        args.trials,
        args.seed,
        args.policy_trials,
        args.baseline_trials,
        args.baseline_samples,
    );
    let pb = progress(fits(&o) as u64, "fig-3.6");
    let r = run_experiment(&o, &|k| pb.inc(k))?;
    pb.finish_and_clear();
    print(&r, &o);
    if let Some(path) = &args.json {
        write_json(path, &r)?;
        println!("wrote {}", path.display());
    }
    Ok(r.seconds)
}

fn print(r: &Fig36Results, o: &Fig36Options) {
    println!("fig-3.6 (thesis §3.5.1): joint-limit avoidance under 5 end-effector coordinate sets, Phi_A = J(q);");
    println!("the constraint is learnt per set (20 poses x 20 trajectories x 60 steps = 24 000 samples), S given (the set's size),");
    println!("and scored by NPPE and NPOE over all the set's data. Thesis: errors \"very low\", nearly flat from 2% to 20% noise,");
    println!("rising with the number of constraints.");
    println!(
        "Trials: {} noise-free and observation-noise, {} policy-noise (--policy-trials), {} with the baseline (--baseline-trials)",
        r.trials,
        o.policy_trials.unwrap_or(r.trials),
        o.baseline_trials
    );
    if o.baseline_trials > 0 {
        println!(
            "The baseline is slow: it fits {} evenly spaced samples per set (--baseline-samples); 'closed-form-subsample' is the",
            o.baseline_samples.map_or("all".into(), |n| n.to_string())
        );
        println!(
            "closed form on that same subsample, its like-for-like reference. Both are scored on all the set's data."
        );
    }
    for e in [Estimator::ClosedForm, Estimator::ClosedFormSubsample, Estimator::Baseline] {
        for kind in [NoiseKind::Policy, NoiseKind::Observation] {
            let rows: Vec<&Fig36Row> = r.rows.iter().filter(|x| x.estimator == e && x.noise_kind == kind).collect();
            let Some(first) = rows.first() else { continue };
            let noisy_trials = rows.iter().map(|x| x.trials).min().unwrap_or(0);
            println!();
            println!(
                "{} — {kind} noise — {} trial(s) per noisy cell, {} samples per fit",
                e.name(),
                noisy_trials,
                first.samples
            );
            if kind == NoiseKind::Policy {
                println!(
                    "  policy-noise data stay exactly in the null space (docs/methods.md §2.4): an exact estimator is unaffected,"
                );
                println!("  its errors are rounding-level at every level");
            }
            table("NPPE", &rows, |x| x.nppe.mean);
            table("NPOE", &rows, |x| x.npoe.mean);
            let secs: Vec<f64> = rows.iter().map(|x| x.seconds.mean).collect();
            let auto: Vec<f64> = rows.iter().map(|x| x.dim_auto_correct).collect();
            println!(
                "  fit time per set (one thread): mean {} s, max {} s; S chosen from the spectrum = true S in {:.1}% of fits",
                fmt_num(secs.iter().sum::<f64>() / secs.len() as f64),
                fmt_num(secs.iter().cloned().fold(0.0, f64::max)),
                100.0 * auto.iter().sum::<f64>() / auto.len() as f64
            );
        }
    }
    let mean_time = |e: Estimator| {
        let v: Vec<f64> = r.rows.iter().filter(|x| x.estimator == e).map(|x| x.seconds.mean).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    if let (Some(cf), Some(bl)) = (mean_time(Estimator::ClosedFormSubsample), mean_time(Estimator::Baseline)) {
        println!();
        println!(
            "on the same subsample the baseline took {:.0}x the closed form's time ({} s vs {} s per fit)",
            bl / cf,
            fmt_num(bl),
            fmt_num(cf)
        );
    }
    println!();
    // stage times: each estimator's fits, summed over fits (they run in parallel)
    let parts: Vec<String> = [Estimator::ClosedForm, Estimator::ClosedFormSubsample, Estimator::Baseline]
        .iter()
        .filter_map(|&e| {
            let rows = r.rows.iter().filter(|x| x.estimator == e);
            let total: f64 = rows.clone().map(|x| x.seconds.mean * x.trials as f64).sum();
            (rows.count() > 0).then(|| format!("{} fits {total:.1} s", e.name()))
        })
        .collect();
    println!("time: {}, simulation and scoring the rest (total {:.1} s)", parts.join(", "), r.seconds);
    println!("note: fit times are summed over fits, which run in parallel.");
}

fn table(metric: &str, rows: &[&Fig36Row], value: impl Fn(&Fig36Row) -> f64) {
    let mut levels: Vec<f64> = rows.iter().map(|x| x.noise).collect();
    levels.sort_by(f64::total_cmp);
    levels.dedup();
    let mut sets: Vec<&str> = Vec::new();
    for x in rows {
        if !sets.contains(&x.set.as_str()) {
            sets.push(&x.set);
        }
    }
    print!("  {metric:<14}");
    for l in &levels {
        print!("{:>10}", format!("{:.0}%", l * 100.0));
    }
    println!();
    for set in sets {
        print!("  {:<14}", format!("{{{set}}}"));
        for l in &levels {
            let v = rows.iter().find(|x| x.set == set && x.noise == *l).map(|x| value(x)).unwrap_or(f64::NAN);
            print!("{:>10}", format!("{v:.2e}"));
        }
        println!();
    }
}
