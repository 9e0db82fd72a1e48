//! Bad input to the constraint estimators and the model gives a clear error naming the group,
//! never a panic (issue 3, "How it is checked").

use nullspace::constraint::{
    exact, ClosedForm, ConstraintEstimator, ConstraintModel, ConstraintOptions, PhiSpec, RbfFeatures,
};
use nullspace::data::Dataset;
use nullspace::Error;

/// Two groups (labels 4 and 9) of 30 samples with Q = 3, Phi_A 4×3, u varying.
fn base() -> Dataset {
    let n = 60;
    let q = 3;
    let x: Vec<f64> = (0..n * 2).map(|i| (i as f64 * 0.37).sin()).collect();
    let u: Vec<f64> = (0..n * q).map(|i| (i as f64 * 0.91).cos()).collect();
    let mut d = Dataset::from_states_actions(2, q, x, u).unwrap();
    d.labels.constraint = (0..n).map(|i| if i < 30 { 4 } else { 9 }).collect();
    d.phi_a = Some((4, (0..n * 4 * q).map(|i| ((i * 7) % 11) as f64 - 5.0).collect()));
    d
}

fn fit(d: &Dataset, opts: ConstraintOptions) -> Error {
    match exact(opts).fit(d) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

fn assert_names(e: &Error, words: &[&str]) {
    let s = e.to_string();
    for w in words {
        assert!(s.contains(w), "error '{s}' should mention '{w}'");
    }
}

#[test]
fn dimension_at_least_t_is_rejected() {
    let e = fit(&base(), ConstraintOptions::default().dim(Some(4)));
    assert!(matches!(e, Error::Invalid(_)));
    assert_names(&e, &["group 4", "S = 4", "T"]);
    let e = fit(&base(), ConstraintOptions::default().dim(Some(0)));
    assert_names(&e, &["group 4", "at least 1"]);
}

#[test]
fn fewer_samples_than_t_is_rejected() {
    let mut d = base();
    d.labels.constraint[30..].iter_mut().skip(3).for_each(|c| *c = 4); // group 9 keeps 3 samples < T = 4
    let e = fit(&d, ConstraintOptions::default());
    assert!(matches!(e, Error::InsufficientData(_)));
    assert_names(&e, &["group 9", "3 samples", "T = 4"]);
}

#[test]
fn phi_a_not_matching_u_is_rejected() {
    let mut d = base();
    if let Some((_, v)) = &mut d.phi_a {
        v.truncate(v.len() - 5);
    }
    let e = fit(&d, ConstraintOptions::default());
    assert!(matches!(e, Error::Shape(_)));
    assert_names(&e, &["group 4", "Phi_A"]);
    let mut d = base();
    d.phi_a = None;
    assert_names(&fit(&d, ConstraintOptions::default()), &["group 4", "no Phi_A"]);
}

#[test]
fn zero_or_non_finite_actions_are_rejected() {
    let mut d = base();
    d.u[30 * 3..].iter_mut().for_each(|v| *v = 0.0);
    let e = fit(&d, ConstraintOptions::default());
    assert!(matches!(e, Error::InsufficientData(_)));
    assert_names(&e, &["group 9", "zero"]);
    let mut d = base();
    d.u[35 * 3 + 1] = f64::NAN;
    let e = fit(&d, ConstraintOptions::default());
    assert!(matches!(e, Error::NonFinite(_)));
    assert_names(&e, &["group 9", "sample 35"]);
    let mut d = base();
    d.u[2] = f64::INFINITY;
    assert_names(&fit(&d, ConstraintOptions::with_phi(PhiSpec::Identity)), &["group 4", "inf"]);
}

#[test]
fn a_group_with_no_samples_is_rejected() {
    let opts = ConstraintOptions { groups: Some(vec![4, 7]), ..Default::default() };
    let e = fit(&base(), opts);
    assert!(matches!(e, Error::InsufficientData(_)));
    assert_names(&e, &["group 7", "no samples"]);
    let mut empty = base().subset(&[]);
    empty.phi_a = Some((4, vec![]));
    assert!(ClosedForm::new(ConstraintOptions::default()).fit(&empty).is_err());
}

#[test]
fn the_model_names_groups_it_lacks_and_checks_its_inputs() {
    let d = base();
    let model = ClosedForm::new(ConstraintOptions::default().dim(Some(1))).fit(&d).unwrap();
    let mut other = d.clone();
    other.labels.constraint[0] = 5;
    let e = model.projections(&other).unwrap_err();
    assert_names(&e, &["no group 5", "4, 9"]);
    assert_names(&model.projection(5, &[0.0, 0.0], None).unwrap_err(), &["no group 5"]);
    assert_names(&model.projection(4, &[0.0], None).unwrap_err(), &["group 4", "P = 2"]);
    assert_names(&model.projection(4, &[0.0, 0.0], None).unwrap_err(), &["group 4", "Phi_A"]);
    let wrong = nalgebra::DMatrix::zeros(3, 3);
    assert_names(&model.projection(4, &[0.0, 0.0], Some(&wrong)).unwrap_err(), &["group 4", "4×3"]);
    let mut no_phi = d.clone();
    no_phi.phi_a = None;
    assert_names(&model.projections(&no_phi).unwrap_err(), &["group 4", "Phi_A"]);
    // a file with a broken group is rejected on load, naming it
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    let mut broken = model.clone();
    broken.groups[1].lambda[0].pop();
    std::fs::write(&path, serde_json::to_string(&broken).unwrap()).unwrap();
    assert_names(&ConstraintModel::load(&path).unwrap_err(), &["group 9", "lambda"]);
    std::fs::write(&path, "{ not json").unwrap();
    assert!(ConstraintModel::load(&path).is_err());
    // and a failed save leaves nothing behind
    assert!(broken.save(&dir.path().join("out.json")).is_err());
    assert!(!dir.path().join("out.json").exists());
}

#[test]
fn rbf_variant_rejects_bad_input_too() {
    let mut d = base();
    d.x[31 * 2] = f64::NAN;
    let e = fit(&d, ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Fixed(3))));
    assert_names(&e, &["group 9", "X", "sample 31"]);
    let e = fit(&base(), ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Fixed(3))).dim(Some(3)));
    assert_names(&e, &["group 4", "S = 3"]);
    let e = fit(&base(), ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Fixed(20))));
    assert_names(&e, &["group 4", "30 samples"]);
}
