//! Times one policy fit on a table experiment's training data (trial 0 of seed 1, the
//! experiment's fields and ridge solve, true projections for LWCP), and, with `--scaling`, the
//! same fit at 1×, 2× and 4× the table's start poses with the field width of the 1× data fixed;
//! with `--same-fields` also its centres (the same models, so the work is linear in the samples).
//!
//! `cargo run --release -p nullspace --example fit_cost -- [TABLE] [METHOD] [ASSEMBLY] [--scaling [--same-fields]]`
//! with TABLE `table-3.1` | `table-3.3` (default), METHOD `lwcp` (default) | `lwcc` | `dpl`,
//! ASSEMBLY `auto` (default) | `dense` | `sparse`; `--scale=S` replaces the table's field scale.

use nalgebra::DMatrix;
use nullspace::experiments::tables::{random_split, Table, EXPERIMENT_SOLVER};
use nullspace::experiments::trial_seed;
use nullspace::policy::{Assembly, FieldOptions, Method, PolicyLearner, ReceptiveFields};
use nullspace::sim::recipe::{simulate, RecipeOptions};
use nullspace::Dataset;
use std::time::Instant;

fn training_data(table: Table, poses: Option<usize>) -> Dataset {
    let seed = trial_seed(1, 0);
    let data = simulate(table.recipe(), &RecipeOptions { seed, poses, ..Default::default() }).expect("simulate");
    let split = random_split(&data, table.test_poses(), seed).expect("split");
    data.subset(&split.train)
}

/// CPU seconds of this process so far (user + system, Linux `/proc/self/stat`), which the other
/// jobs on a shared machine disturb less than wall-clock time; 0 where unavailable.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    // fields 14 and 15 (utime, stime, in clock ticks of 1/100 s) are the 12th and 13th after the name
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

/// Wall-clock and CPU seconds of one fit.
fn fit_seconds(data: &Dataset, fields: &ReceptiveFields, method: Method, assembly: Assembly) -> (f64, f64) {
    let proj: Vec<DMatrix<f64>> = (0..data.len()).map(|i| data.projection(i).expect("N")).collect();
    let mut learner = PolicyLearner::new(method).fields(fields.clone()).solver(EXPERIMENT_SOLVER);
    learner.options.assembly = assembly;
    let (t, c) = (Instant::now(), cpu_seconds());
    learner.fit(data, Some(&proj)).expect("fit");
    (t.elapsed().as_secs_f64(), cpu_seconds() - c)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scaling = args.iter().any(|a| a == "--scaling");
    let same_fields = args.iter().any(|a| a == "--same-fields");
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let scale: Option<f64> = args.iter().find_map(|a| a.strip_prefix("--scale=")).map(|s| s.parse().expect("scale"));
    let table = Table::parse(pos.first().map_or("table-3.3", |s| s.as_str())).expect("table");
    let method = Method::parse(pos.get(1).map_or("lwcp", |s| s.as_str())).expect("method");
    let assembly = Assembly::parse(pos.get(2).map_or("auto", |s| s.as_str())).expect("assembly");
    let data = training_data(table, None);
    let t = Instant::now();
    let fields = FieldOptions { scale: scale.unwrap_or(table.scale()), seed: trial_seed(1, 0), ..Default::default() }
        .fit(&data.x, data.p)
        .expect("fields");
    let place = t.elapsed().as_secs_f64();
    println!(
        "{}: {} samples, {} models (placed in {place:.2} s), fill {:.3}, threads {}",
        table.name(),
        data.len(),
        fields.len(),
        fields.fill(&data.x, 1e-4),
        rayon::current_num_threads()
    );
    if !scaling {
        let (s, c) = fit_seconds(&data, &fields, method, assembly);
        println!("{} fit ({}): {s:.2} s wall, {c:.2} s CPU", method.name(), assembly.name());
        return;
    }
    let poses = table.recipe().defaults().0;
    println!(
        "{:>6} {:>8} {:>7} {:>8} {:>8} {:>8} {:>16} {:>6} {:>14} {:>6}",
        "poses",
        "samples",
        "models",
        "pairs M",
        "wall s",
        "CPU s",
        "CPU µs / sample",
        "ratio",
        "CPU ns / pair",
        "ratio"
    );
    let mut first_pair = None;
    let mut first = None;
    for k in [1usize, 2, 4] {
        let d = if k == 1 { data.clone() } else { training_data(table, Some(k * poses)) };
        let f = if same_fields {
            fields.clone()
        } else {
            let f = FieldOptions { scale: table.scale(), seed: trial_seed(1, 0), ..Default::default() }
                .fit(&d.x, d.p)
                .expect("fields");
            // the width of the 1× data, so that only the amount of data changes
            ReceptiveFields::new(d.p, f.centres, fields.var, f.weighting).expect("fields")
        };
        let (s, c) = fit_seconds(&d, &f, method, assembly);
        let per = c / d.len() as f64;
        let base = *first.get_or_insert(per);
        // (sample, model) pairs above the minimum weight: the work of the sparse assembly
        let pairs = f.fill(&d.x, 1e-4) * d.len() as f64 * f.len() as f64;
        let per_pair = c / pairs;
        let base_pair = *first_pair.get_or_insert(per_pair);
        println!(
            "{:>6} {:>8} {:>7} {:>8.1} {s:>8.2} {c:>8.2} {:>16.1} {:>6.2} {:>14.1} {:>6.2}",
            k * poses,
            d.len(),
            f.len(),
            pairs / 1e6,
            per * 1e6,
            per / base,
            per_pair * 1e9,
            per_pair / base_pair
        );
    }
}
