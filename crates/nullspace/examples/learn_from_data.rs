//! Learn a constraint and a policy through the library API alone (no CLI).
//!
//! Simulates the wiping data of Table 3.2 (one start pose, eight surfaces), holds one surface
//! out, learns each training surface's constraint in closed form (docs/methods.md §2), learns the
//! unconstrained policy π̃ with LWCP on the learnt projections Ñ (§4), and evaluates both on the
//! training and held-out data (§3).
//!
//! Run: `cargo run --release -p nullspace --example learn_from_data`
//! (or give a Dataset file: `... --example learn_from_data -- data.npz`; it needs labels
//! `constraint`, and `Pi`/`N` for the errors against the truth).

use nullspace::constraint::{self, ConstraintOptions};
use nullspace::format::fmt_num;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::{Method, PolicyLearner};
use nullspace::sim::recipe::{Recipe, RecipeOptions};
use nullspace::Result;

/// An error that needs the truth, or "-" where the data have none.
fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), fmt_num)
}

fn main() -> Result<()> {
    // 1. Data: a file given on the command line, or the simulator's Table 3.2 recipe.
    let data = match std::env::args().nth(1) {
        Some(path) => nullspace::data::read_dataset(std::path::Path::new(&path))?,
        None => Recipe::Table32.plan(&RecipeOptions { seed: 7, ..Default::default() })?.run(&|_| {})?,
    };
    let groups = data.groups();
    println!("data: {} samples, P = {}, Q = {}, {} constraints", data.len(), data.p, data.q, groups.len());

    // 2. Split: the last constraint group is held out.
    let (&held_out, _) = groups.iter().next_back().ok_or_else(|| nullspace::Error::Invalid("no samples".into()))?;
    let (train_idx, test_idx): (Vec<usize>, Vec<usize>) =
        (0..data.len()).partition(|&i| data.labels.constraint[i] != held_out);
    let (train, test) = (data.subset(&train_idx), data.subset(&test_idx));

    // 3. Constraint: one closed-form Λ̃ per training group (S = 3, a surface contact).
    let estimator = constraint::exact(ConstraintOptions::default().dim(Some(3)));
    let model = estimator.fit(&train)?;
    let errors = model.errors(&train)?;
    println!("constraint: NPOE {}, NPPE {} (training surfaces)", fmt_num(errors.npoe), opt(errors.nppe));

    // 4. Policy: LWCP on the learnt projections, fields of width σ(X)/25 (Table 3.2's scale).
    let projections = model.projections(&train)?;
    let policy = PolicyLearner::new(Method::Lwcp).scale(25.0).fit(&train, Some(&projections))?;
    println!("policy: {} local models", policy.models());

    // 5. Errors on the training surfaces and on the held-out surface (NCPE uses the true N).
    for (name, set) in [("training", &train), ("held-out", &test)] {
        let pi_hat = policy.predict_all(&set.x)?;
        let e = PolicyErrors::evaluate(set, &pi_hat)?;
        println!("{name:9}: NCPE {}, NUPE {}, CCE {}", opt(e.ncpe), opt(e.nupe), fmt_num(e.cce));
    }
    Ok(())
}
