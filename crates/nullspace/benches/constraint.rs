//! Constraint learning on one 24 000-sample group (a fig-3.6 set, 20 poses × 20 trajectories × 60
//! steps, 20 % observation noise): the closed form (target < 10 ms) against the baseline (expected
//! ≥ 100× slower), plus the scatter alone, the fit with `S` chosen from the whitened spectrum, and
//! the projected metrics.
use criterion::{criterion_group, criterion_main, Criterion};
use nullspace::constraint::{
    closed_form::{group_scatter, noise_metric},
    Baseline, BaselineOptions, ClosedForm, ConstraintEstimator, ConstraintOptions, FeatureMap,
};
use nullspace::metrics::projection::model_errors;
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
    let data = simulate(Recipe::Fig36, &o).expect("simulate");
    assert_eq!(data.len(), 24_000);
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
    g.bench_function("npoe_nppe", |b| b.iter(|| black_box(model_errors(&model, &data).expect("metrics"))));
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let bl = Baseline::new(opts, BaselineOptions::default());
    g.bench_function("baseline_fit", |b| b.iter(|| black_box(bl.fit(&data).expect("fit"))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
