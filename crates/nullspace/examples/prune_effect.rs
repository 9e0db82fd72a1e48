//! Held-out errors with and without pruning redundant receptive fields (`FieldOptions::prune`),
//! on a table experiment's own trials (the experiment's data, split, learnt projections and
//! ridge solve): the number of models and LWCC / LWCP test NCPE per trial, both ways.
//!
//! `cargo run --release -p nullspace --example prune_effect -- [TABLE] [TRIALS] [SEED]`
//! (defaults `table-3.3 5 1`).

use nullspace::experiments::tables::{learnt_projections, random_split, Table, CONSTRAINT_DIM, EXPERIMENT_SOLVER};
use nullspace::experiments::trial_seed;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::{FieldOptions, Method, PolicyLearner};
use nullspace::sim::recipe::RecipeOptions;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let table = Table::parse(args.first().map_or("table-3.3", |s| s.as_str())).expect("table");
    let trials: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    println!("{} seed {seed}: NCPE per trial, all centres vs pruned", table.name());
    println!(
        "{:>5} {:>7} {:>7} {:>10} {:>10} {:>10} {:>10} {:>7} {:>7}",
        "trial", "models", "pruned", "lwcc", "lwcc'", "lwcp", "lwcp'", "fit s", "fit' s"
    );
    let mut sums = [0.0f64; 4];
    for t in 0..trials {
        let tseed = trial_seed(seed, t);
        let data = table.recipe().plan(&RecipeOptions { seed: tseed, ..Default::default() }).expect("plan");
        let data = data.run(&|_| {}).expect("simulate");
        let split = random_split(&data, table.test_poses(), tseed).expect("split");
        let (train, test) = (data.subset(&split.train), data.subset(&split.test));
        let (proj, _) = learnt_projections(&train, Some(CONSTRAINT_DIM)).expect("constraints");
        let mut row = Vec::new();
        let mut models = Vec::new();
        let mut secs = Vec::new();
        for prune in [false, true] {
            let fields = FieldOptions { scale: table.scale(), seed: tseed, prune, ..Default::default() }
                .fit(&train.x, train.p)
                .expect("fields");
            models.push(fields.len());
            let t0 = Instant::now();
            for m in [Method::Lwcc, Method::Lwcp] {
                let pol = PolicyLearner::new(m)
                    .fields(fields.clone())
                    .solver(EXPERIMENT_SOLVER)
                    .fit(&train, (m == Method::Lwcp).then_some(&proj[..]))
                    .expect("fit");
                let e = PolicyErrors::evaluate(&test, &pol.predict_all(&test.x).expect("predict")).expect("errors");
                row.push(e.ncpe.unwrap_or(f64::NAN));
            }
            secs.push(t0.elapsed().as_secs_f64());
        }
        // row: lwcc, lwcp (all), lwcc, lwcp (pruned)
        let r = [row[0], row[2], row[1], row[3]];
        sums.iter_mut().zip(r).for_each(|(s, v)| *s += v);
        println!(
            "{t:>5} {:>7} {:>7} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>7.1} {:>7.1}",
            models[0], models[1], r[0], r[1], r[2], r[3], secs[0], secs[1]
        );
    }
    let k = trials as f64;
    println!(
        "mean NCPE: lwcc {:.5} → {:.5} ({:+.2} %), lwcp {:.5} → {:.5} ({:+.2} %)",
        sums[0] / k,
        sums[1] / k,
        100.0 * (sums[1] / sums[0] - 1.0),
        sums[2] / k,
        sums[3] / k,
        100.0 * (sums[3] / sums[2] - 1.0)
    );
}
