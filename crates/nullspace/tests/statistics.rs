//! Sufficient statistics (docs/distributed.md): the statistics of chunks of the data, added, equal
//! the statistics of all of it, and finished they give the model `fit` gives on all of it; JSON
//! round-trips them; adding is associative.

use nalgebra::DMatrix;
use nullspace::constraint::{
    ClosedForm, ConstraintEstimator, ConstraintOptions, ConstraintStatistics, ForcedAction, PhiSpec, TaskFeatures,
};
use nullspace::policy::{
    FieldOptions, LocalStatistics, Method, ParametricPolicy, ParametricStatistics, PolicyLearner, Solver,
};
use nullspace::robot::Robot;
use nullspace::sim::recipe::{Recipe, RecipeOptions};
use nullspace::Dataset;

/// Table 3.3's wiping data, small: 6 poses × 40 steps under 4 surfaces, with observation noise.
fn wiping() -> Dataset {
    let o = RecipeOptions { seed: 7, poses: Some(6), steps: Some(40), constraints: Some(4), ..Default::default() };
    Recipe::Table33.plan(&o).unwrap().run(&|_| {}).unwrap()
}

/// `data` cut into `k` chunks of consecutive samples (each holding parts of several groups).
fn chunks(data: &Dataset, k: usize) -> Vec<Dataset> {
    let n = data.len();
    (0..k).map(|c| data.subset(&(c * n / k..(c + 1) * n / k).collect::<Vec<_>>())).collect()
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

fn close(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    d / b.iter().map(|y| y * y).sum::<f64>().sqrt().max(f64::MIN_POSITIVE)
}

/// The largest difference between the projections of two models at every sample of `data`.
fn projections_differ(
    a: &nullspace::constraint::ConstraintModel,
    b: &nullspace::constraint::ConstraintModel,
    data: &Dataset,
) -> f64 {
    let (pa, pb) = (a.projections(data).unwrap(), b.projections(data).unwrap());
    pa.iter().zip(&pb).map(|(x, y)| (x - y).amax()).fold(0.0, f64::max)
}

fn summed(parts: &[Dataset], stats: impl Fn(&Dataset) -> ConstraintStatistics) -> ConstraintStatistics {
    let mut it = parts.iter().map(stats);
    let mut s = it.next().unwrap();
    for o in it {
        s.add(&o).unwrap();
    }
    s
}

#[test]
fn closed_form_statistics_of_chunks_add_up_and_finish_as_fit() {
    let data = wiping();
    let parts = chunks(&data, 4);
    for (phi, dim) in [(PhiSpec::Data, Some(3)), (PhiSpec::Jacobian, None), (PhiSpec::Identity, None)] {
        let cf = ClosedForm::new(ConstraintOptions { phi, dim, ..Default::default() });
        let all = cf.statistics(&data).unwrap();
        let sum = summed(&parts, |d| cf.statistics(d).unwrap());
        assert_eq!(sum.samples(), data.len());
        assert_eq!(sum.groups.len(), all.groups.len());
        for (a, b) in sum.groups.iter().zip(&all.groups) {
            assert_eq!((a.label, a.n, a.nonzero), (b.label, b.n, b.nonzero));
            assert!(rel(&a.d, &b.d) < 1e-13, "{phi}: D differs by {:e}", rel(&a.d, &b.d));
            // M is always summed: the span of Φ_A's rows (and the automatic S) is read from it
            assert!(a.m.is_some());
            if let (Some(x), Some(y)) = (&a.m, &b.m) {
                assert!(rel(x, y) < 1e-13);
            }
        }
        // associative: (a + b) + c against a + (b + c)
        let s: Vec<ConstraintStatistics> = parts.iter().map(|d| cf.statistics(d).unwrap()).collect();
        let left = s[0].clone().sum(&s[1]).unwrap().sum(&s[2]).unwrap();
        let right = s[0].clone().sum(&s[1].clone().sum(&s[2]).unwrap()).unwrap();
        for (a, b) in left.groups.iter().zip(&right.groups) {
            assert!(rel(&a.d, &b.d) < 1e-14);
        }
        // serialisable: JSON round-trips it exactly
        let back: ConstraintStatistics = serde_json::from_str(&serde_json::to_string(&sum).unwrap()).unwrap();
        assert_eq!(back, sum);
        let fitted = cf.fit(&data).unwrap();
        let finished = cf.finish(&back).unwrap();
        assert_eq!(
            fitted.groups.iter().map(|g| g.dim).collect::<Vec<_>>(),
            finished.groups.iter().map(|g| g.dim).collect::<Vec<_>>()
        );
        let d = projections_differ(&fitted, &finished, &data);
        assert!(d < 1e-10, "{phi}: projections differ by {d:e}");
        // the diagnostics from the summed Σ u uᵀ are those of the data
        let rule = cf.options.rule;
        let from_data = nullspace::constraint::diagnostics::diagnose(&fitted, &data, &rule).unwrap();
        let from_stats = sum.diagnostics(&finished, &rule).unwrap();
        let ranks =
            |d: &nullspace::constraint::diagnostics::Diagnostics| d.groups.iter().map(|g| g.rank).collect::<Vec<_>>();
        assert_eq!(ranks(&from_data), ranks(&from_stats));
    }
}

#[test]
fn finishing_checks_the_sums_and_adding_checks_the_fit() {
    let data = wiping();
    let cf = ClosedForm::new(ConstraintOptions { phi: PhiSpec::Data, dim: Some(3), ..Default::default() });
    // a chunk of fewer samples than T has statistics but cannot be finished alone
    let small = data.subset(&[0, 1]);
    let s = cf.statistics(&small).unwrap();
    let e = cf.finish(&s).unwrap_err().to_string();
    assert!(e.contains("at least T samples"), "{e}");
    let other = ClosedForm::new(ConstraintOptions { phi: PhiSpec::Identity, dim: Some(3), ..Default::default() });
    let mut a = cf.statistics(&data).unwrap();
    let e = a.add(&other.statistics(&data).unwrap()).unwrap_err().to_string();
    assert!(e.contains("cannot add"), "{e}");
    assert!(other.finish(&a).is_err());
}

#[test]
fn forced_action_statistics_finish_as_fit() {
    let data = wiping();
    let robot = Robot::lwr3();
    let features: TaskFeatures = "state".parse().unwrap();
    let estimator = |d: &Dataset| {
        let (r, phi_b) = features.evaluate(&d.x, d.p, d.q, Some(&robot), None).unwrap();
        ForcedAction::new(ConstraintOptions { phi: PhiSpec::Data, dim: Some(3), ..Default::default() }, phi_b, r)
    };
    let parts = chunks(&data, 3);
    let sum = summed(&parts, |d| estimator(d).statistics(d).unwrap());
    let whole = estimator(&data);
    let fitted = whole.fit(&data).unwrap();
    let finished = whole.finish(&sum).unwrap();
    let d = projections_differ(&fitted, &finished, &data);
    assert!(d < 1e-10, "projections differ by {d:e}");
}

#[test]
fn parametric_policy_statistics_finish_as_fit() {
    let data = wiping();
    let robot = Robot::lwr3();
    let model = ClosedForm::new(ConstraintOptions { phi: PhiSpec::Data, dim: Some(3), ..Default::default() })
        .fit(&data)
        .unwrap();
    let parts = chunks(&data, 4);
    for spec in ["task:J=tool.xyz,y=tool-pose,v=rbf:20", "task:J=joint,y=q,v=linear"] {
        let spec: nullspace::policy::ParametricSpec = spec.parse().unwrap();
        let set_up = spec.build(&data, &robot, 3).unwrap();
        for method in [Method::Lwcp, Method::Lwcc, Method::Dpl] {
            let proj = |d: &Dataset| (method == Method::Lwcp).then(|| model.projections(d).unwrap());
            let umax = nullspace::policy::linear::max_action_norm(&data.u, data.q);
            let tol = nullspace::policy::statistics::zero_tolerance(umax);
            let mut sum: Option<ParametricStatistics> = None;
            for d in &parts {
                let s = ParametricStatistics::of(set_up.clone(), method, d, proj(d).as_deref(), Some(tol)).unwrap();
                let s: ParametricStatistics = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
                match &mut sum {
                    None => sum = Some(s),
                    Some(t) => t.add(&s).unwrap(),
                }
            }
            let finished = sum.unwrap().finish(1e-5).unwrap();
            let fitted = ParametricPolicy::fit(set_up.clone(), method, 1e-5, &data, proj(&data).as_deref()).unwrap();
            let (mut a, mut b) = (vec![0.0; data.u.len()], vec![0.0; data.u.len()]);
            finished.predict_into(&data.x, &mut a).unwrap();
            fitted.predict_into(&data.x, &mut b).unwrap();
            assert!(close(&a, &b) < 1e-10, "{spec} {method:?}: predictions differ by {:e}", close(&a, &b));
        }
    }
}

#[test]
fn lwcc_statistics_with_different_tolerances_refuse_to_add() {
    let data = wiping();
    let spec: nullspace::policy::ParametricSpec = "task:J=joint,y=q,v=linear".parse().unwrap();
    let m = spec.build(&data, &Robot::lwr3(), 1).unwrap();
    let parts = chunks(&data, 2);
    let mut a = ParametricStatistics::of(m.clone(), Method::Lwcc, &parts[0], None, None).unwrap();
    let b = ParametricStatistics::of(m, Method::Lwcc, &parts[1], None, None).unwrap();
    if a.zero_tol != b.zero_tol {
        let e = a.add(&b).unwrap_err().to_string();
        assert!(e.contains("zero-action tolerances"), "{e}");
    }
}

#[test]
fn local_policy_statistics_on_given_fields_finish_as_fit() {
    let data = wiping();
    let model = ClosedForm::new(ConstraintOptions { phi: PhiSpec::Data, dim: Some(3), ..Default::default() })
        .fit(&data)
        .unwrap();
    let fields = FieldOptions { scale: 9.0, seed: 2, ..Default::default() }.fit(&data.x, data.p).unwrap();
    let parts = chunks(&data, 3);
    for (method, normalised) in [(Method::Lwcp, false), (Method::Dpl, true)] {
        let learner = PolicyLearner::new(method)
            .fields(fields.clone())
            .normalised_weights(normalised)
            .solver(Solver::Ridge { lambda: 1e-2 });
        let proj = |d: &Dataset| (method == Method::Lwcp).then(|| model.projections(d).unwrap());
        let mut sum: Option<LocalStatistics> = None;
        for d in &parts {
            let s = learner.statistics(d, proj(d).as_deref(), None).unwrap();
            match &mut sum {
                None => sum = Some(s),
                Some(t) => t.add(&s).unwrap(),
            }
        }
        let sum = sum.unwrap();
        assert_eq!(sum.samples, data.len());
        let finished = learner.finish(&sum).unwrap();
        let fitted = learner.fit(&data, proj(&data).as_deref()).unwrap();
        let (a, b) = (finished.predict_all(&data.x).unwrap(), fitted.predict_all(&data.x).unwrap());
        assert!(close(&a, &b) < 1e-10, "{method:?}: predictions differ by {:e}", close(&a, &b));
    }
    // placing fields is not a sum: statistics need given ones
    assert!(PolicyLearner::new(Method::Dpl).statistics(&data, None, None).is_err());
}
