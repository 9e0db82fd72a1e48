//! Times one baseline constraint fit (docs/methods.md §3.2) on a fig-3.6-sized group: 24 000 samples, T = 6,
//! S = 3, `v = (I − ΛᵀΛ) w` for a random orthonormal Λ, optionally with observation noise.
//!
//! `cargo run --release -p nullspace --example baseline_timing [NOISE] [REPEATS] [LM_TOL]`

use nalgebra::{DMatrix, DVector};
use nullspace::constraint::baseline::{fit_group, BaselineOptions};
use rand::Rng;
use rand_distr::StandardNormal;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let noise: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let repeats: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let defaults = BaselineOptions::default();
    let tol: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(defaults.ftol);
    let base = BaselineOptions { ftol: tol, xtol: tol, gtol: tol, ..defaults };
    let (n, t, s) = (24_000, 6, 3);
    let mut rng = nullspace::rng::stream(2026, &[]);
    let g = DMatrix::from_fn(t, s, |_, _| rng.sample(StandardNormal));
    let lambda: DMatrix<f64> = g.qr().q().transpose();
    let nproj = DMatrix::identity(t, t) - lambda.transpose() * &lambda;
    let v: Vec<DVector<f64>> = (0..n)
        .map(|_| {
            let w = DVector::from_fn(t, |_, _| rng.sample::<f64, _>(StandardNormal));
            let e = DVector::from_fn(t, |_, _| rng.sample::<f64, _>(StandardNormal));
            &nproj * w + noise * e
        })
        .collect();
    println!(
        "N = {n}, T = {t}, S = {s}, noise = {noise}, LM tolerances = {tol:e}, threads = {}",
        rayon::current_num_threads()
    );
    println!("{:<28} {:>4} {:>12} {:>12} {:>10} {:>10}", "variant", "S", "‖P − P̃‖", "evaluations", "min ms", "mean ms");
    for (name, opts) in [
        ("per-sample, S given", BaselineOptions { dim: Some(s), ..base.clone() }),
        ("per-sample, S chosen", base.clone()),
        ("compressed, S given", BaselineOptions { dim: Some(s), compress: true, ..base.clone() }),
        ("compressed, S chosen", BaselineOptions { compress: true, ..base.clone() }),
    ] {
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..repeats {
            let t0 = Instant::now();
            let fit = fit_group(&v, None, &opts).expect("fit");
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            last = Some(fit);
        }
        let fit = last.expect("at least one repeat");
        let l = fit.lambda(None);
        let err = (lambda.transpose() * &lambda - l.transpose() * &l).norm();
        let min = times.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        println!("{name:<28} {:>4} {err:>12.3e} {:>12} {min:>10.2} {mean:>10.2}", fit.dim(), fit.evaluations);
    }
}
