//! The forced-action estimator (docs/methods.md §3.1) on the simulator's wiping data (table-3.3), which
//! record the full actions `u_full = A⁺b + Nπ` with the task `b = −K_t[nᵀ(t − p_s); nᵀx_T; nᵀy_T]`
//! (docs/methods.md §2.3): checked against the simulator's true `N`, beside the plain closed form on the same
//! full actions and the forced action with task features the task is not linear in.

use nullspace::constraint::{
    ClosedForm, ConstraintEstimator, ConstraintModel, ConstraintOptions, ForcedAction, PhiSpec, TaskFeatures,
};
use nullspace::data::Dataset;
use nullspace::robot::Robot;
use nullspace::sim::{simulate, Noise, NoiseKind, Recipe, RecipeOptions};

/// Table-3.3 data with 6 start poses per surface (8 surfaces × 6 × 150 = 7200 samples).
fn table33(noise: Noise) -> Dataset {
    simulate(Recipe::Table33, &RecipeOptions { seed: 7, noise, poses: Some(6), ..Default::default() }).unwrap()
}

/// NPPE of `model` on each surface's own samples.
fn nppe_per_group(model: &ConstraintModel, d: &Dataset) -> Vec<f64> {
    d.groups().values().map(|idx| model.errors(&d.subset(idx)).unwrap().nppe.unwrap()).collect()
}

fn sci(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.2e}")).collect::<Vec<_>>().join(" ")
}

fn features(d: &Dataset, f: TaskFeatures) -> (usize, Vec<f64>) {
    f.evaluate(&d.x, d.p, d.q, Some(&Robot::lwr3()), None).unwrap()
}

#[test]
fn fk_features_recover_every_surface_where_the_plain_closed_form_on_full_actions_cannot() {
    for noise in [Noise::none(), Noise::new(0.2, NoiseKind::Policy)] {
        let d = table33(noise);
        let (r, phi_b) = features(&d, TaskFeatures::Fk);
        assert_eq!(r, 10);
        for phi in [PhiSpec::Axes, PhiSpec::Data] {
            for dim in [None, Some(3)] {
                let opts = ConstraintOptions::with_phi(phi).dim(dim);
                let model = ForcedAction::new(opts, phi_b.to_vec(), r).fit(&d).unwrap();
                assert_eq!(model.groups.len(), 8);
                for g in &model.groups {
                    assert_eq!(g.dim, 3, "surface {}, {phi:?}: S from {:?}", g.constraint, g.eigenvalues);
                    assert_eq!(g.dim_auto, dim.is_none());
                }
                let e = nppe_per_group(&model, &d);
                let worst = e.iter().cloned().fold(0.0, f64::max);
                eprintln!("forced fk, {noise:?}, {phi:?}, S {dim:?}: worst NPPE {worst:.3e}");
                assert!(worst < 1e-10, "{noise:?} {phi:?}: NPPE per surface {e:?}");
            }
        }
        // A feature repeated (linearly dependent on every sample) changes nothing.
        let doubled: Vec<f64> = phi_b.chunks(r).flat_map(|row| row.iter().chain(&row[..2]).copied()).collect();
        let model =
            ForcedAction::new(ConstraintOptions::with_phi(PhiSpec::Axes), doubled.to_vec(), r + 2).fit(&d).unwrap();
        assert!(model.groups.iter().all(|g| g.dim == 3 && g.eigenvalues.len() == 9 + r));
        let e = nppe_per_group(&model, &d);
        assert!(e.iter().all(|&v| v < 1e-10), "with repeated features: {e:?}");
        // The plain closed form on the same full actions mistakes the task part for null-space motion.
        let mut full = d.clone();
        full.u = d.u_full.clone().unwrap();
        let plain = ClosedForm::new(ConstraintOptions::with_phi(PhiSpec::Axes).dim(Some(3))).fit(&full).unwrap();
        let e = nppe_per_group(&plain, &full);
        let best = e.iter().cloned().fold(f64::INFINITY, f64::min);
        eprintln!("plain closed form on U_full, {noise:?}: NPPE per surface {}", sci(&e));
        assert!(best > 1e-3, "the plain closed form on U_full should be wrong: {e:?}");
    }
}

#[test]
fn fk_features_stay_accurate_under_observation_noise() {
    // Sensor noise on the recorded actions (U_full too): the estimate degrades gracefully, with S right.
    // The v1 start-pose draw (uniform in half the limits): the forced-action estimate needs the
    // task part excited, and from poses around the ready pose (v2's wiping default) 10 %
    // observation noise drowns it (NPPE 0.08–0.43 per surface).
    let o = RecipeOptions {
        seed: 7,
        noise: Noise::new(0.1, NoiseKind::Observation),
        poses: Some(6),
        start_poses: Some(nullspace::sim::recipe::StartPoses::Uniform),
        ..Default::default()
    };
    let d = simulate(Recipe::Table33, &o).unwrap();
    let (r, phi_b) = features(&d, TaskFeatures::Fk);
    let model = ForcedAction::new(ConstraintOptions::with_phi(PhiSpec::Axes), phi_b.to_vec(), r).fit(&d).unwrap();
    assert!(
        model.groups.iter().all(|g| g.dim == 3),
        "S per surface {:?}",
        model.groups.iter().map(|g| g.dim).collect::<Vec<_>>()
    );
    let e = nppe_per_group(&model, &d);
    eprintln!("forced fk, 10 % observation noise: NPPE {}", sci(&e));
    assert!(e.iter().all(|&v| v < 1e-2), "NPPE per surface {e:?}");
}

#[test]
fn state_and_constant_features_fail_or_are_poor_on_the_wiping_task() {
    let d = table33(Noise::none());
    for f in [TaskFeatures::State, TaskFeatures::Constant] {
        let (r, phi_b) = features(&d, f);
        for dim in [None, Some(3)] {
            let opts = ConstraintOptions::with_phi(PhiSpec::Axes).dim(dim);
            match ForcedAction::new(opts, phi_b.to_vec(), r).fit(&d) {
                Ok(model) => {
                    let e = nppe_per_group(&model, &d);
                    let dims: Vec<usize> = model.groups.iter().map(|g| g.dim).collect();
                    let best = e.iter().cloned().fold(f64::INFINITY, f64::min);
                    eprintln!("forced {f}, S {dim:?}: S per surface {dims:?}, NPPE {}", sci(&e));
                    assert!(best > 1e-4, "{f}: the task is not linear in these features, yet NPPE {e:?}");
                }
                // The group's constant centre (c_x, c_y) makes the state features dependent,
                // which the fit removes, so a given S always fits.
                Err(err) => {
                    assert!(dim.is_none(), "forced {f} with S = 3 should fit: {err}");
                    eprintln!("forced {f}, S {dim:?}: error: {err}")
                }
            }
        }
    }
}

#[test]
fn the_projection_removes_the_task_part_of_full_actions() {
    // N A⁺ = 0, so N u_full = N (π + ε) = u: the null-space part needs no knowledge of b.
    for noise in [Noise::none(), Noise::new(0.2, NoiseKind::Policy)] {
        let d = table33(noise);
        let (q, uf) = (d.q, d.u_full.as_ref().unwrap());
        let (mut worst, mut task) = (0.0f64, 0.0f64);
        for i in 0..d.len() {
            let n = d.projection(i).unwrap();
            let full = nalgebra::DVector::from_column_slice(&uf[i * q..(i + 1) * q]);
            let u = nalgebra::DVector::from_column_slice(d.u(i));
            worst = worst.max((&n * &full - &u).norm() / full.norm().max(1e-300));
            task = task.max((&full - &u).norm() / full.norm().max(1e-300));
            if noise.level == 0.0 {
                let pi = nalgebra::DVector::from_column_slice(d.pi(i).unwrap());
                worst = worst.max((&n * &full - &n * &pi).norm() / full.norm().max(1e-300));
            }
        }
        eprintln!("{noise:?}: max ‖N u_full − u‖/‖u_full‖ = {worst:.2e}; largest task share {task:.2e}");
        assert!(worst < 1e-10, "N u_full differs from the null-space action: {worst}");
        assert!(task > 0.1, "the data should hold a task-space part");
        // The learnt Ñ does the same: Ñ u_full = N π.
        let (r, phi_b) = features(&d, TaskFeatures::Fk);
        let model = ForcedAction::new(ConstraintOptions::with_phi(PhiSpec::Axes), phi_b.to_vec(), r).fit(&d).unwrap();
        let proj = model.projections(&d).unwrap();
        let mut learnt = 0.0f64;
        for (i, nt) in proj.iter().enumerate() {
            let full = nalgebra::DVector::from_column_slice(&uf[i * q..(i + 1) * q]);
            let u = nalgebra::DVector::from_column_slice(d.u(i));
            learnt = learnt.max((nt * &full - &u).norm() / full.norm().max(1e-300));
        }
        assert!(learnt < 1e-6, "Ñ u_full differs from the null-space action: {learnt}");
    }
}

#[test]
fn bad_inputs_are_errors_naming_what_is_wrong() {
    let d = table33(Noise::none());
    let (r, phi_b) = features(&d, TaskFeatures::Fk);
    let opts = ConstraintOptions::with_phi(PhiSpec::Axes);
    let fit = |d: &Dataset, phi_b: &[f64], r: usize| ForcedAction::new(opts.clone(), phi_b.to_vec(), r).fit(d);
    let mut no_full = d.clone();
    no_full.u_full = None;
    assert!(fit(&no_full, &phi_b, r).unwrap_err().to_string().contains("U_full"));
    assert!(fit(&d, &phi_b[..10], r).unwrap_err().to_string().contains("task features"));
    let mut nan = phi_b.clone();
    nan[3 * r + 1] = f64::NAN;
    assert!(fit(&d, &nan, r).unwrap_err().to_string().contains("sample 3"));
    let mut bad = d.clone();
    bad.u_full.as_mut().unwrap()[5 * d.q] = f64::INFINITY;
    assert!(fit(&bad, &phi_b, r).unwrap_err().to_string().contains("U_full of sample 5"));
    // Too few samples for T + R = 19 rows.
    let few = d.subset(&(0..15).collect::<Vec<_>>());
    let e = fit(&few, &phi_b[..15 * r], r).unwrap_err().to_string();
    assert!(e.contains("T + R"), "{e}");
    // RBF features for Φ_A are not supported.
    let rbf = ForcedAction::new(ConstraintOptions::with_phi("rbf:5".parse().unwrap()), phi_b.to_vec(), r).fit(&d);
    assert!(rbf.unwrap_err().to_string().contains("RBF"));
    // S ≥ T.
    let big = ForcedAction::new(opts.clone().dim(Some(9)), phi_b.to_vec(), r).fit(&d);
    assert!(big.unwrap_err().to_string().contains("S = 9"));
}
