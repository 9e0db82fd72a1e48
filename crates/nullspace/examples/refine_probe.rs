//! Measures `rbf:auto` with refinement on the curved constraints of `tests/constraint_refine.rs`:
//! per surface and observation-noise level, the held-out NPOE over k-means seeds, the noise
//! floor (the true projection's NPOE), the chosen model and the fit time.
//!
//!   cargo run --release -p nullspace --example refine_probe -- [N_TRAIN] [SEEDS] [--no-refine] [--table]
#[path = "../tests/common/surfaces.rs"]
mod surfaces;

use nullspace::constraint::{
    ConstraintEstimator, ConstraintOptions, PhiSpec, RbfFeatures, RefineOptions, StateDependent,
};
use surfaces::{npoe, surface_data, SURFACES};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let nums: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let n_train = nums.first().copied().unwrap_or(2000);
    let seeds = nums.get(1).copied().unwrap_or(5) as u64;
    let refine = !args.iter().any(|a| a == "--no-refine");
    let table = args.iter().any(|a| a == "--table");
    println!("{n_train} training, 1000 test samples; refinement {}", if refine { "on" } else { "off" });
    println!(
        "{:<12} {:>5} {:>10} {:>22} {:>8} {:>9} {:>7}  models",
        "surface", "noise", "floor", "test NPOE (min–max)", "spread", "vs floor", "time"
    );
    for surface in SURFACES {
        for nu in [0.0, 0.05, 0.1, 0.2] {
            let train = surface_data(surface, n_train, nu, 1);
            let test = surface_data(surface, 1000, nu, 2);
            let (mut errs, mut names, mut secs) = (Vec::new(), Vec::new(), 0f64);
            let mut floor = 0.0;
            for seed in 0..seeds {
                let mut o = ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Auto))
                    .refine(refine.then(RefineOptions::default));
                o.rbf.seed = seed;
                let t0 = std::time::Instant::now();
                let model = StateDependent::new(o).fit(&train).expect("fit");
                secs = secs.max(t0.elapsed().as_secs_f64());
                let (e, f) = npoe(&model, &test);
                floor = f;
                errs.push(e);
                let g = &model.groups[0];
                let sel = g.selection.as_ref().expect("selection");
                let refined = g.objectives.is_some_and(|o| o.iterations > 0);
                names.push(format!("{}{}", sel.candidates[sel.chosen].name(), if refined { "*" } else { "" }));
                if table && seed == 0 {
                    for (i, c) in sel.candidates.iter().enumerate() {
                        println!(
                            "    {:<10} ridge {:>8} closed {:.4e} refined {:>11}{}",
                            c.name(),
                            c.ridge.map_or("-".into(), |r| format!("{r:.0e}")),
                            c.closed_form,
                            c.refined.map_or("-".into(), |r| format!("{r:.4e}")),
                            if i == sel.chosen { "  <-" } else { "" }
                        );
                    }
                }
            }
            let (lo, hi) = errs.iter().fold((f64::INFINITY, 0f64), |(a, b), &v| (a.min(v), b.max(v)));
            println!(
                "{:<12} {:>4}% {:>10.3e} {:>10.3e}–{:<10.3e} {:>7.1}% {:>8.1}% {:>6.2}s  {}",
                format!("{surface:?}"),
                (nu * 100.0) as u32,
                floor,
                lo,
                hi,
                100.0 * (hi / lo - 1.0),
                100.0 * (hi / floor.max(1e-300) - 1.0),
                secs,
                names.join(" ")
            );
        }
    }
}
