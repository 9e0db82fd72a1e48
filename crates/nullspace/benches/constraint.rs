//! Constraint learning on one 24 000-sample group (a fig-3.6 set, 20 poses × 20 trajectories × 60
//! steps, 20 % observation noise): the closed form (target < 10 ms) against the baseline (expected
//! ≥ 100× slower), plus the scatter alone, the fit with `S` chosen from the whitened spectrum, and
//! the projected metrics. `NULLSPACE_BENCH_FIG36=FILE.npz` runs the group on that file's samples
//! instead (e.g. `nullspace simulate fig-3.6 --set x,y,z --noise 20 --noise-kind observation`).
mod support;

use criterion::{criterion_group, criterion_main, Criterion};
use nullspace::constraint::{
    scatter::{group_scatter, noise_metric},
    Baseline, BaselineOptions, ClosedForm, ConstraintEstimator, ConstraintOptions, FeatureMap,
};
use nullspace::sim::{simulate, Noise, NoiseKind, Recipe, RecipeOptions};
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let o = RecipeOptions {
        seed: 1,
        noise: Noise::new(0.2, NoiseKind::Observation),
        set: Some("x,y,z".into()),
        ..Default::default()
    };
    let data = support::bench_data("NULLSPACE_BENCH_FIG36", || simulate(Recipe::Fig36, &o).expect("simulate"));
    let idx: Vec<usize> = (0..data.len()).collect();
    let opts = ConstraintOptions::default().dim(Some(3));
    let cf = ClosedForm::new(opts.clone());
    let model = cf.fit(&data).expect("fit");

    let mut g = c.benchmark_group("constraint_24000");
    g.bench_function("scatter_D", |b| b.iter(|| black_box(group_scatter(&data, &idx, &FeatureMap::Data { t: 6 }))));
    g.bench_function("closed_form_fit", |b| b.iter(|| black_box(cf.fit(&data).expect("fit"))));
    // S chosen from the noise-whitened spectrum: the noise metric M is one more scatter, of Q
    // vectors per sample.
    g.bench_function("noise_metric_M", |b| b.iter(|| black_box(noise_metric(&data, &idx, &FeatureMap::Data { t: 6 }))));
    let cf_auto = ClosedForm::new(ConstraintOptions::default());
    g.bench_function("closed_form_fit_auto_S", |b| b.iter(|| black_box(cf_auto.fit(&data).expect("fit"))));
    g.bench_function("npoe_nppe", |b| b.iter(|| black_box(model.errors(&data).expect("metrics"))));
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let bl = Baseline::new(opts, BaselineOptions::default());
    g.bench_function("baseline_fit", |b| b.iter(|| black_box(bl.fit(&data).expect("fit"))));
    g.finish();
}

/// Refinement on the projection error (constraint::refine) on 3 000 samples: the closed form
/// with and without it, for a Jacobian Φ_A (a fig-3.6 set, 20 % observation noise, S = 3) and
/// for RBF features (points on a unit sphere, velocities tangent to it plus 10 % noise, K = 10),
/// and `rbf:auto`'s whole model selection on the same data.
fn bench_refine(c: &mut Criterion) {
    use nullspace::constraint::{exact, PhiSpec, RbfFeatures, RefineOptions};
    let o = RecipeOptions {
        seed: 1,
        noise: Noise::new(0.2, NoiseKind::Observation),
        set: Some("x,y,z".into()),
        ..Default::default()
    };
    let full = simulate(Recipe::Fig36, &o).expect("simulate");
    let jac = full.subset(&(0..3000).collect::<Vec<_>>());
    let mut x = Vec::new();
    let mut u = Vec::new();
    for i in 0..3000 {
        let (a, b) = ((i as f64 * 0.618).fract(), (i as f64 * 0.381).fract());
        let th = a.sqrt() * 1.2;
        let p = [th.sin() * (std::f64::consts::TAU * b).cos(), th.sin() * (std::f64::consts::TAU * b).sin(), th.cos()];
        let pi = [(2.0 * p[1]).sin() + 0.3, (2.0 * p[2]).sin(), (2.0 * p[0]).sin()];
        let d: f64 = (0..3).map(|k| p[k] * pi[k]).sum();
        let v: Vec<f64> = (0..3).map(|k| pi[k] - d * p[k]).collect();
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        x.extend(p);
        u.extend(v.iter().enumerate().map(|(k, a)| a + 0.1 * norm / 3f64.sqrt() * ((i * 7 + k * 13) as f64).sin()));
    }
    let sphere = nullspace::Dataset::from_states_actions(3, 3, x, u).expect("sphere data");
    let mut g = c.benchmark_group("refine_3000");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for (name, data, opts) in [
        ("jacobian", &jac, ConstraintOptions::default().dim(Some(3))),
        ("rbf10", &sphere, ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Fixed(10))).dim(Some(1))),
        ("rbf_auto", &sphere, ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Auto)).dim(Some(1))),
    ] {
        let plain = exact(opts.clone());
        let refined = exact(opts.refine(Some(RefineOptions::default())));
        g.bench_function(format!("{name}_closed_form"), |b| b.iter(|| black_box(plain.fit(data).expect("fit"))));
        g.bench_function(format!("{name}_refined"), |b| b.iter(|| black_box(refined.fit(data).expect("fit"))));
    }
    g.finish();
}

criterion_group!(benches, bench, bench_refine);
criterion_main!(benches);
