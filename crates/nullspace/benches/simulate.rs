//! Criterion benchmarks of the simulator: table-3.3's full data set (60 000 samples; target
//! < 2 s on the 2-core build machine) and the kinematics at its core.

use criterion::{criterion_group, criterion_main, Criterion};
use nullspace::robot::Robot;
use nullspace::sim::{simulate, Recipe, RecipeOptions};
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulate");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("table-3.3 (60 000 samples)", |b| {
        b.iter(|| simulate(Recipe::Table33, black_box(&RecipeOptions::default())).unwrap())
    });
    g.finish();

    let robot = Robot::lwr3();
    let q = [0.3, -0.7, 0.2, 1.4, -0.5, 0.9, 0.1];
    c.bench_function("lwr3 frames + geometric + axes Jacobian", |b| {
        b.iter(|| {
            let f = robot.frames(black_box(&q));
            let j = f.jacobian();
            f.axes_jacobian(&j)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
