//! How often the automatic constraint dimension is right under observation noise: the closed
//! form's rule on the noise-whitened spectrum (the default) against the earlier rule (the largest
//! gap, no cluster bound) on the plain spectrum of `D`, per recipe and noise level, over seeds
//! 0–2 (docs/constraint.md's table).
//!
//! `cargo run --release -p nullspace --example dimension_sweep`
use nullspace::constraint::{ClosedForm, ConstraintEstimator, ConstraintOptions, DimensionRule};
use nullspace::sim::{simulate, Noise, NoiseKind, Recipe, RecipeOptions};

fn main() -> nullspace::error::Result<()> {
    let recipes = [
        (Recipe::Fig36, "fig-3.6", vec![1, 2, 3, 4, 5]),
        (Recipe::Fig38, "fig-3.8", vec![3; 4]),
        (Recipe::Table33, "table-3.3", vec![3; 8]),
        (Recipe::Table32, "table-3.2", vec![3; 8]),
    ];
    let levels = [0.0, 0.02, 0.05, 0.1, 0.2];
    let plain_rule = DimensionRule { cluster: f64::INFINITY, ..Default::default() };
    println!("{:<10} {:>6} {:>10} {:>10}", "data", "noise", "whitened", "plain");
    for (recipe, name, truth) in &recipes {
        for &nu in &levels {
            let (mut whitened, mut plain, mut fits) = (0, 0, 0);
            for seed in 0..3 {
                let o = RecipeOptions { seed, noise: Noise::new(nu, NoiseKind::Observation), ..Default::default() };
                let data = simulate(*recipe, &o)?;
                let model = ClosedForm::new(ConstraintOptions::default()).fit(&data)?;
                for g in &model.groups {
                    let s = truth[g.constraint as usize];
                    fits += 1;
                    whitened += usize::from(g.dim == s);
                    plain += usize::from(plain_rule.choose(&g.eigenvalues).dim == s);
                }
            }
            println!("{name:<10} {:>5.0}% {:>7}/{fits} {:>7}/{fits}", 100.0 * nu, whitened, plain);
        }
    }
    Ok(())
}
