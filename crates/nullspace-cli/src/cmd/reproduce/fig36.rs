//! `reproduce fig-3.6`: the constraint-learning experiment of the thesis' §3.5.1 (SPEC §5),
//! printed as NPPE and NPOE tables (constraint sets × noise levels) per noise kind and estimator.

use super::Args;
use crate::common::{fmt_num, progress, write_json};
use nullspace::experiments::fig_3_6::{run as run_experiment, Fig36Options, Fig36Results, Fig36Row};
use nullspace::Result;

/// Runs Figure 3.6's experiment and prints it.
pub fn run(args: &Args) -> Result<()> {
    let mut o = Fig36Options { seed: args.seed, ..Default::default() };
    if let Some(t) = args.trials {
        o.trials = t;
    }
    let units = nullspace::experiments::fig_3_6::fits(&o);
    let pb = progress(units as u64, "fig-3.6");
    let r = run_experiment(&o, &|k| pb.inc(k))?;
    pb.finish_and_clear();
    print(&r);
    if let Some(path) = &args.json {
        write_json(path, &r)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn print(r: &Fig36Results) {
    println!("fig-3.6 (thesis §3.5.1): joint-limit avoidance under 5 end-effector coordinate sets, Phi_A = J(q),");
    println!("constraint learnt per set on all its data (20 poses x 20 trajectories x 60 steps), S given (the set's size).");
    println!("Mean over trials of NPPE and NPOE on the learning data; thesis: \"very low\", nearly flat from 2% to 20%,");
    println!("rising with the number of constraints.");
    let mut estimators: Vec<_> = r.rows.iter().map(|x| x.estimator).collect();
    estimators.dedup();
    let mut kinds: Vec<&str> = r.rows.iter().map(|x| x.noise_kind.as_str()).collect();
    kinds.dedup();
    kinds.sort();
    kinds.dedup();
    for &e in &estimators {
        for kind in kinds.iter().rev() {
            let rows: Vec<&Fig36Row> = r.rows.iter().filter(|x| x.estimator == e && x.noise_kind == *kind).collect();
            let Some(first) = rows.first() else { continue };
            println!();
            println!(
                "{} — {} noise — {} trial(s), {} samples per fit",
                e.name(),
                kind,
                first.trials,
                first.samples
            );
            if *kind == "policy" {
                println!("  (policy-noise data stay exactly in the null space: an exact estimator is unaffected, SPEC §2.4)");
            }
            for (metric, pick) in [("NPPE", 0usize), ("NPOE", 1)] {
                table(metric, &rows, pick);
            }
            let secs: Vec<f64> = rows.iter().map(|x| x.seconds.mean).collect();
            let auto: Vec<f64> = rows.iter().map(|x| x.dim_auto_correct).collect();
            println!(
                "  fit time per set: mean {} s (max {} s); S chosen from the spectrum = true S in {:.1}% of fits",
                fmt_num(secs.iter().sum::<f64>() / secs.len() as f64),
                fmt_num(secs.iter().cloned().fold(0.0, f64::max)),
                100.0 * auto.iter().sum::<f64>() / auto.len() as f64
            );
        }
    }
    println!();
    println!("total wall time {:.1} s", r.seconds);
}

fn table(metric: &str, rows: &[&Fig36Row], pick: usize) {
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
            let v = rows
                .iter()
                .find(|x| x.set == set && x.noise == *l)
                .map(|x| if pick == 0 { x.nppe.mean } else { x.npoe.mean })
                .unwrap_or(f64::NAN);
            print!("{:>10}", format!("{v:.2e}"));
        }
        println!();
    }
}
