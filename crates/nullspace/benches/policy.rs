//! Criterion benchmarks of policy learning on Table 3.3's training data (issue 4, "Speed"): one
//! LWCP fit (47 250 samples, ≈3 500 models with this simulator's data) with the default
//! pseudo-inverse and with the experiments' ridge solve, field placement, prediction of 750
//! states, and the fit on the training data of 25 instead of 50 start poses (21 000 samples) for
//! the same field width, and on every other training sample with the same fields (the same
//! models over the same region with half the data): fitting cost should grow linearly with the
//! samples. And one LWCP fit on Table 3.1's training data (47 250 samples, `s = 1`: about 80 % of
//! all (sample, model) weights above the minimum, so the dense assembly), with the experiment's
//! fields and ridge solve; its data are simulated only when that benchmark is selected.
//!
//! `NULLSPACE_BENCH_TABLE33=FILE.npz` replaces the training data of group `policy` by that file's
//! samples (to time two versions of the library on the same samples).
//!
//! Selection (issue 10, "Speed"; group `selection`, data simulated on first use): `--model auto`'s
//! parametric scoring as the experiments run it (`policy::select::select`: every member of the
//! family × 5 ridges, leave-one-constraint-group-out over the 7 training surfaces, learnt `Ñ`) on
//! Table 3.3's training data (target < 20 s), and one task-space fit there, the member the
//! selection picks on these data, with its RBF centres placed (`build` + `fit`, target < 2 s) and
//! without (`fit` only).

mod support;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use nullspace::experiments::tables::{random_split, Table, EXPERIMENT_SOLVER};
use nullspace::experiments::trial_seed;
use nullspace::policy::{FieldOptions, Method, PolicyLearner, ReceptiveFields};
use nullspace::sim::recipe::{simulate, RecipeOptions};
use nullspace::Dataset;

fn table_data(table: Table, poses: Option<usize>) -> Dataset {
    let seed = trial_seed(1, 0);
    let data = simulate(table.recipe(), &RecipeOptions { seed, poses, ..Default::default() }).expect("simulate");
    let split = random_split(&data, table.test_poses(), seed).expect("split");
    data.subset(&split.train)
}

fn training_data(poses: usize) -> Dataset {
    table_data(Table::T33, Some(poses))
}

fn true_n(d: &Dataset) -> Vec<DMatrix<f64>> {
    (0..d.len()).map(|i| d.projection(i).expect("N")).collect()
}

fn bench(c: &mut Criterion) {
    let full = support::bench_data("NULLSPACE_BENCH_TABLE33", || training_data(50));
    let half = training_data(25);
    let fields = FieldOptions { scale: Table::T33.scale(), ..Default::default() }.fit(&full.x, full.p).expect("fields");
    // the same field width (var) for both sizes; centres placed on each set
    let var = fields.var;
    let half_fields = {
        let f = FieldOptions { scale: Table::T33.scale(), ..Default::default() }.fit(&half.x, half.p).expect("fields");
        ReceptiveFields::new(half.p, f.centres, var, f.weighting).expect("fields")
    };
    eprintln!(
        "table-3.3 training data: {} samples, {} models; half: {} samples, {} models (var {var:.4})",
        full.len(),
        fields.len(),
        half.len(),
        half_fields.len()
    );
    let (nf, nh) = (true_n(&full), true_n(&half));
    let mut g = c.benchmark_group("policy");
    g.sample_size(10);
    g.bench_function("lwcp_fit_table_3_3", |b| {
        b.iter(|| PolicyLearner::new(Method::Lwcp).fields(fields.clone()).fit(&full, Some(&nf)).expect("fit"))
    });
    g.bench_function("lwcp_fit_table_3_3_half_samples", |b| {
        b.iter(|| PolicyLearner::new(Method::Lwcp).fields(half_fields.clone()).fit(&half, Some(&nh)).expect("fit"))
    });
    // Same fields, every other sample: isolates the cost per sample from the number of models.
    let every_other: Vec<usize> = (0..full.len()).step_by(2).collect();
    let thin = full.subset(&every_other);
    let nt = true_n(&thin);
    g.bench_function("lwcp_fit_table_3_3_every_other_sample", |b| {
        b.iter(|| PolicyLearner::new(Method::Lwcp).fields(fields.clone()).fit(&thin, Some(&nt)).expect("fit"))
    });
    g.bench_function("lwcp_fit_table_3_3_ridge", |b| {
        b.iter(|| {
            PolicyLearner::new(Method::Lwcp)
                .fields(fields.clone())
                .solver(EXPERIMENT_SOLVER)
                .fit(&full, Some(&nf))
                .expect("fit")
        })
    });
    g.bench_function("fields_table_3_3", |b| {
        b.iter(|| {
            FieldOptions { scale: Table::T33.scale(), ..Default::default() }.fit(&full.x, full.p).expect("fields")
        })
    });
    let policy = PolicyLearner::new(Method::Lwcp).fields(fields.clone()).fit(&full, Some(&nf)).expect("fit");
    let test: Vec<f64> = full.x[..750 * full.p].to_vec();
    g.bench_function("predict_750", |b| b.iter(|| policy.predict_all(&test).expect("predict")));
    g.finish();
}

fn bench_wide(c: &mut Criterion) {
    let mut g = c.benchmark_group("policy_wide");
    g.sample_size(10);
    // criterion calls the closure once per batch: simulate and place the fields on the first call only
    let mut setup: Option<(Dataset, Vec<DMatrix<f64>>, PolicyLearner)> = None;
    g.bench_function("lwcp_fit_table_3_1", |b| {
        let (data, n, learner) = setup.get_or_insert_with(|| {
            let data = table_data(Table::T31, None);
            let seed = trial_seed(1, 0);
            let fields = FieldOptions { scale: Table::T31.scale(), seed, ..Default::default() }
                .fit(&data.x, data.p)
                .expect("fields");
            eprintln!(
                "table-3.1 training data: {} samples, {} models, fill {:.2}",
                data.len(),
                fields.len(),
                fields.fill(&data.x, 1e-4)
            );
            let n = true_n(&data);
            (data, n, PolicyLearner::new(Method::Lwcp).fields(fields).solver(EXPERIMENT_SOLVER))
        });
        b.iter(|| learner.fit(data, Some(n)).expect("fit"))
    });
    g.finish();
}

/// The selection's inputs: Table 3.3's training data, their learnt `Ñ` (closed form, `S = 3`),
/// the robot and the RBF seed.
struct SelectSetup {
    data: Dataset,
    proj: Vec<DMatrix<f64>>,
    robot: nullspace::robot::Robot,
    seed: u64,
}

fn select_setup() -> SelectSetup {
    use nullspace::experiments::tables::{learnt_projections, CONSTRAINT_DIM};
    let data = table_data(Table::T33, None);
    let (proj, _) = learnt_projections(&data, Some(CONSTRAINT_DIM)).expect("constraints");
    let robot = nullspace::robot::Robot::lwr3();
    let seed = trial_seed(1, 0);
    let family = nullspace::policy::select::family(&data, &robot);
    eprintln!(
        "table-3.3 training data: {} samples in {} groups; family of {} members",
        data.len(),
        data.groups().len(),
        family.len()
    );
    SelectSetup { data, proj, robot, seed }
}

fn bench_select(c: &mut Criterion) {
    use nullspace::policy::select::{family, select};
    use nullspace::policy::{ParametricPolicy, ParametricSpec};
    let mut g = c.benchmark_group("selection");
    g.sample_size(10);
    let mut setup: Option<SelectSetup> = None;
    g.bench_function("select_lwcp_table_3_3", |b| {
        let s = setup.get_or_insert_with(select_setup);
        let fam = family(&s.data, &s.robot);
        b.iter(|| select(&s.data, Some(&s.proj), Method::Lwcp, &s.robot, &fam, s.seed).expect("select"))
    });
    let spec: ParametricSpec = "task:J=tool.xy,y=point.tool.xy,v=rbf:200".parse().expect("spec");
    g.bench_function("task_space_build_and_fit_table_3_3", |b| {
        let s = setup.get_or_insert_with(select_setup);
        b.iter(|| {
            let model = spec.build(&s.data, &s.robot, s.seed).expect("build");
            ParametricPolicy::fit(model, Method::Lwcp, 1e-5, &s.data, Some(&s.proj)).expect("fit")
        })
    });
    g.bench_function("task_space_fit_table_3_3", |b| {
        let s = setup.get_or_insert_with(select_setup);
        let model = spec.build(&s.data, &s.robot, s.seed).expect("build");
        b.iter(|| ParametricPolicy::fit(model.clone(), Method::Lwcp, 1e-5, &s.data, Some(&s.proj)).expect("fit"))
    });
    g.finish();
}

criterion_group!(benches, bench, bench_wide, bench_select);
criterion_main!(benches);
