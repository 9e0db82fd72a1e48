//! The constraint estimators on the simulator's data (issue 3, "How it is checked"): the fig-3.6
//! coordinate sets and the table-3.3 wiping surfaces, noise-free, with policy noise and with
//! observation noise, against the true projections the simulator records. Data are smaller than
//! the thesis' (fewer poses and trajectories) to keep the test quick; the estimator is the same.

use nullspace::constraint::{
    exact, Baseline, BaselineOptions, ClosedForm, ConstraintEstimator, ConstraintOptions, FeatureMap, PhiSpec,
};
use nullspace::data::Dataset;
use nullspace::metrics::projection::projection_errors;
use nullspace::sim::{recipe::FIG_3_6_SETS, simulate, Noise, NoiseKind, Recipe, RecipeOptions};

/// One fig-3.6 set with `poses × trajectories × 60` samples.
fn fig36(set: &str, noise: Noise, seed: u64, poses: usize, trajectories: usize) -> Dataset {
    let o = RecipeOptions {
        seed,
        noise,
        set: Some(set.into()),
        poses: Some(poses),
        trajectories: Some(trajectories),
        ..Default::default()
    };
    simulate(Recipe::Fig36, &o).unwrap()
}

fn nppe(model: &nullspace::constraint::ConstraintModel, d: &Dataset) -> f64 {
    model.errors(d).unwrap().nppe.unwrap()
}

#[test]
fn fig_3_6_sets_are_recovered_exactly_without_noise_and_with_policy_noise() {
    for (k, set) in FIG_3_6_SETS.iter().enumerate() {
        for noise in [Noise::none(), Noise::new(0.2, NoiseKind::Policy)] {
            let d = fig36(set, noise, 3, 5, 4);
            let model = ClosedForm::new(ConstraintOptions::default()).fit(&d).unwrap();
            let g = &model.groups[0];
            assert_eq!(g.dim, k + 1, "set {{{set}}}, {noise:?}: S chosen from {:?}", g.eigenvalues);
            let e = nppe(&model, &d);
            assert!(e < 1e-12, "set {{{set}}}, {noise:?}: NPPE {e}");
            // the robot's Jacobian as Phi_A gives the same constraint as the recorded Phi_A
            let jac = ClosedForm::new(ConstraintOptions::with_phi(PhiSpec::Jacobian)).fit(&d).unwrap();
            assert_eq!(jac.groups[0].dim, k + 1);
            assert!(nppe(&jac, &d) < 1e-12);
        }
    }
}

#[test]
fn table_3_3_surfaces_are_recovered_exactly() {
    let o = RecipeOptions { seed: 5, poses: Some(4), ..Default::default() };
    for noise in [Noise::none(), Noise::new(0.2, NoiseKind::Policy)] {
        let d = simulate(Recipe::Table33, &RecipeOptions { noise, ..o.clone() }).unwrap();
        for phi in [PhiSpec::Data, PhiSpec::Axes] {
            let model = ClosedForm::new(ConstraintOptions::with_phi(phi)).fit(&d).unwrap();
            assert_eq!(model.groups.len(), 8);
            for g in &model.groups {
                assert_eq!(g.dim, 3, "surface {}: S from {:?}", g.constraint, g.eigenvalues);
            }
            // per surface (each its own σ²_π) and over all
            for (label, idx) in d.groups() {
                let sub = d.subset(&idx);
                let e = nppe(&model, &sub);
                assert!(e < 1e-12, "surface {label}, {phi:?}, {noise:?}: NPPE {e}");
            }
        }
    }
}

#[test]
fn observation_noise_20_percent_closed_form_accurate_and_no_worse_than_baseline() {
    let bo = BaselineOptions { restarts: 2, ..Default::default() };
    for (k, set) in FIG_3_6_SETS.iter().enumerate() {
        // The thesis' size (24 000 samples): the estimate's error falls as 1/N.
        let d = fig36(set, Noise::new(0.2, NoiseKind::Observation), 7, 20, 20);
        let opts = ConstraintOptions::default().dim(Some(k + 1));
        let cf = ClosedForm::new(opts.clone()).fit(&d).unwrap();
        let e_cf = projection_errors(&d, &cf.projections(&d).unwrap()).unwrap();
        let fast = cf.errors(&d).unwrap();
        assert!((fast.nppe.unwrap() - e_cf.nppe.unwrap()).abs() <= 1e-9 * e_cf.nppe.unwrap());
        assert!((fast.npoe - e_cf.npoe).abs() <= 1e-9 * e_cf.npoe);
        let nppe_cf = e_cf.nppe.unwrap();
        assert!(nppe_cf < 3e-2, "set {{{set}}}: NPPE {nppe_cf}");
        let t0 = std::time::Instant::now();
        let bl = Baseline::new(opts, bo.clone()).fit(&d).unwrap();
        eprintln!("baseline {:.2} s", t0.elapsed().as_secs_f64());
        let nppe_bl = nppe(&bl, &d);
        let npoe_bl = bl.errors(&d).unwrap().npoe;
        eprintln!(
            "{{{set}}}: NPPE closed form {nppe_cf:.6e}, baseline {nppe_bl:.6e}; NPOE {:.9e} vs {npoe_bl:.9e}",
            e_cf.npoe
        );
        // The closed form is the exact global minimiser of the thesis' objective
        // E(Λ) = ½ tr(Λ D Λᵀ) (eq. 3.16, Ky Fan); the baseline minimises the same objective by
        // local search, so it cannot beat it there.
        let idx: Vec<usize> = (0..d.len()).collect();
        let dm = nullspace::constraint::scatter::group_scatter(&d, &idx, &FeatureMap::Data { t: 6 });
        let objective = |l: nalgebra::DMatrix<f64>| (&l * &dm * l.transpose()).trace();
        let (e_cf_obj, e_bl_obj) = (objective(cf.groups[0].lambda_matrix()), objective(bl.groups[0].lambda_matrix()));
        assert!(e_cf_obj <= e_bl_obj * (1.0 + 1e-12), "set {{{set}}}: E(Λ) {e_cf_obj} vs baseline {e_bl_obj}");
        // NPPE and NPOE are not the objective (‖A⁺Au‖² ≠ ‖ΛΦ_A u‖² unless the rows of ΛΦ_A are
        // orthonormal): an estimate a hair away from the optimum can score a hair better on them
        // (seen: up to 1.4e-4 relative), far below the trial-to-trial spread. "At least as
        // accurate" is therefore checked to 1e-3 relative.
        assert!(nppe_cf <= nppe_bl * (1.0 + 1e-3), "set {{{set}}}: NPPE {nppe_cf} vs baseline {nppe_bl}");
        assert!(e_cf.npoe <= npoe_bl * (1.0 + 1e-3), "set {{{set}}}: NPOE {} vs baseline {npoe_bl}", e_cf.npoe);
    }
}

#[test]
fn phi_sources_other_than_data_ignore_the_files_phi_a() {
    // Regression: the file's Phi_A (T = 9 here) must not be read by an identity, RBF or baseline map.
    let o = RecipeOptions { seed: 2, poses: Some(2), constraints: Some(2), ..Default::default() };
    let d = simulate(Recipe::Table33, &o).unwrap();
    for phi in [PhiSpec::Identity, PhiSpec::Rbf(nullspace::constraint::RbfFeatures::Fixed(3))] {
        let m = exact(ConstraintOptions::with_phi(phi).dim(Some(3))).fit(&d).unwrap();
        assert_eq!(m.groups.len(), 2, "{phi:?}");
        assert!(m.errors(&d).unwrap().npoe.is_finite());
        let b = Baseline::new(
            ConstraintOptions::with_phi(phi).dim(Some(3)),
            BaselineOptions { restarts: 1, ..Default::default() },
        )
        .fit(&d)
        .unwrap();
        assert!(b.errors(&d).unwrap().npoe.is_finite(), "{phi:?}");
    }
}

#[test]
fn automatic_dimension_reads_the_noise_whitened_spectrum() {
    // Fig. 3.8's sets under 10 % observation noise: the plain spectrum of D puts a Jacobian's
    // larger angular noise eigenvalues beside weakly excited free directions (its largest gap
    // was wrong for 8 of 12 sets over seeds 0–2); the whitened spectrum has the constrained
    // values in one tight cluster.
    // The earlier rule: the largest gap of the plain spectrum, no cluster bound.
    let rule = nullspace::constraint::DimensionRule { cluster: f64::INFINITY, ..Default::default() };
    let mut plain_right = 0;
    for seed in 0..2 {
        let o = RecipeOptions { seed, noise: Noise::new(0.1, NoiseKind::Observation), ..Default::default() };
        let d = simulate(Recipe::Fig38, &o).unwrap();
        let model = ClosedForm::new(ConstraintOptions::default()).fit(&d).unwrap();
        for g in &model.groups {
            let w = g.dim_spectrum.as_ref().expect("the closed form keeps the whitened spectrum");
            assert_eq!(g.dim, 3, "seed {seed}, set {}: whitened spectrum {w:?}", g.constraint);
            // the constrained cluster: 3 values within a factor 3, then a jump of more than 5×
            assert!(w[2] < 3.0 * w[0] && w[3] > 5.0 * w[2], "seed {seed}, set {}: {w:?}", g.constraint);
            plain_right += usize::from(rule.choose(&g.eigenvalues).dim == 3);
        }
        // the whitened spectrum is the generalised one: D w = μ M w (checked on one group)
        let (label, idx) = d.groups().into_iter().next().unwrap();
        let map = FeatureMap::Data { t: 6 };
        let dm = nullspace::constraint::scatter::group_scatter(&d, &idx, &map) / idx.len() as f64;
        let m = nullspace::constraint::scatter::noise_metric(&d, &idx, &map) / idx.len() as f64;
        for &mu in model.group(label).unwrap().dim_spectrum.as_ref().unwrap() {
            let s = (&dm - &m * mu).svd(false, false).singular_values.min();
            assert!(s < 1e-6 * dm.norm(), "μ = {mu}: σ_min(D − μM) = {s}");
        }
    }
    assert!(plain_right < 8, "the plain rule was expected to fail here ({plain_right} of 8 right)");
}
