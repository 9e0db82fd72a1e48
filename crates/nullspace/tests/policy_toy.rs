//! Policy learning on a toy problem with a known answer: a linear policy in 2-D observed under
//! many random 1-D constraints (issue 4, "How it is checked").

use nalgebra::DMatrix;
use nullspace::data::Dataset;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::{FieldOptions, LocalLinearPolicy, Method, PolicyLearner, ReceptiveFields, Weighting};
use rand::Rng;

/// π(x) = W x + w0, the answer every consistent learner should find.
fn true_policy(x: &[f64]) -> [f64; 2] {
    [-x[0] + 0.5 * x[1] + 0.3, 0.2 * x[0] - 0.8 * x[1] - 0.1]
}

/// `n` states in [−1, 1]², each observed under its own random 1-D constraint `a_nᵀ u = 0`;
/// constraint label = sample (so every constraint is its own group), Pi and N recorded.
fn toy(n: usize, seed: u64) -> Dataset {
    let mut rng = nullspace::rng::stream(seed, &[42]);
    let (mut x, mut u, mut pi, mut nn) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let xi = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        let th: f64 = rng.random_range(0.0..std::f64::consts::PI);
        let a = DMatrix::from_row_slice(1, 2, &[th.cos(), th.sin()]);
        let np = nullspace::linalg::null_space_projection(&a);
        let p = true_policy(&xi);
        let ui = &np * nalgebra::DVector::from_column_slice(&p);
        x.extend_from_slice(&xi);
        u.extend_from_slice(ui.as_slice());
        pi.extend_from_slice(&p);
        nn.extend_from_slice(np.transpose().as_slice()); // row-major
    }
    let mut d = Dataset::from_states_actions(2, 2, x, u).unwrap();
    d.pi = Some(pi);
    d.n = Some(nn);
    d.labels.constraint = (0..n as i64).collect();
    d.labels.pose = (0..n as i64).collect();
    d
}

fn true_projections(d: &Dataset) -> Vec<DMatrix<f64>> {
    (0..d.len()).map(|i| d.projection(i).unwrap()).collect()
}

fn errors(pol: &LocalLinearPolicy, test: &Dataset) -> PolicyErrors {
    PolicyErrors::evaluate(test, &pol.predict_all(&test.x).unwrap()).unwrap()
}

#[test]
fn lwcc_and_lwcp_recover_a_linear_policy_and_dpl_does_not() {
    let train = toy(600, 1);
    let test = toy(200, 2);
    let proj = true_projections(&train);
    let lwcc = PolicyLearner::new(Method::Lwcc).scale(4.0).fit(&train, None).unwrap();
    let lwcp = PolicyLearner::new(Method::Lwcp).scale(4.0).fit(&train, Some(&proj)).unwrap();
    let dpl = PolicyLearner::new(Method::Dpl).scale(4.0).fit(&train, None).unwrap();
    assert!(lwcc.models() > 3, "only {} models", lwcc.models());
    let (ec, ep, ed) = (errors(&lwcc, &test), errors(&lwcp, &test), errors(&dpl, &test));
    assert!(ec.nupe.unwrap() < 1e-8, "LWCC NUPE {:e}", ec.nupe.unwrap());
    assert!(ep.nupe.unwrap() < 1e-8, "LWCP NUPE {:e}", ep.nupe.unwrap());
    assert!(ep.ncpe.unwrap() < 1e-8 && ec.ncce.unwrap() < 1e-8);
    // DPL regresses the projected actions: on average they are about half the policy
    assert!(ed.nupe.unwrap() > 0.1, "DPL NUPE {:e}", ed.nupe.unwrap());
    // every local model is the true one (each sees the policy under many constraints)
    for m in 0..lwcp.models() {
        let b = lwcp.model(m);
        let want = [-1.0, 0.5, 0.3, 0.2, -0.8, -0.1];
        for (a, w) in b.iter().zip(want) {
            assert!((a - w).abs() < 1e-6, "model {m}: {b:?}");
        }
    }
}

#[test]
fn normalised_weights_also_recover_it_and_fields_can_be_given() {
    let train = toy(400, 3);
    let test = toy(100, 4);
    let fields =
        ReceptiveFields::new(2, vec![-0.5, -0.5, 0.5, 0.5, -0.5, 0.5, 0.5, -0.5], 0.2, Weighting::Gaussian).unwrap();
    let pol =
        PolicyLearner::new(Method::Lwcc).fields(fields.clone()).normalised_weights(true).fit(&train, None).unwrap();
    assert_eq!(pol.models(), 4);
    assert_eq!(pol.fields.weighting, Weighting::Normalised);
    assert!(errors(&pol, &test).nupe.unwrap() < 1e-8);
    // a given field set of another dimension is refused
    let wrong = ReceptiveFields::new(3, vec![0.0; 3], 0.2, Weighting::Gaussian).unwrap();
    assert!(PolicyLearner::new(Method::Lwcc).fields(wrong).fit(&train, None).is_err());
}

#[test]
fn a_nonlinear_policy_is_approximated_and_improves_with_thinner_fields() {
    // π(x) = (sin 2x₀, cos 2x₁) under random constraints: local linear models approximate it
    let mut d = toy(3000, 5);
    let mut t = toy(300, 6);
    for set in [&mut d, &mut t] {
        let n = set.len();
        for i in 0..n {
            let x = set.x(i).to_vec();
            let p = [(2.0 * x[0]).sin(), (2.0 * x[1]).cos()];
            let np = set.projection(i).unwrap();
            let u = &np * nalgebra::DVector::from_column_slice(&p);
            set.pi.as_mut().unwrap()[2 * i..2 * i + 2].copy_from_slice(&p);
            set.u[2 * i..2 * i + 2].copy_from_slice(u.as_slice());
        }
    }
    let proj = true_projections(&d);
    let e = |s: f64| {
        let pol =
            PolicyLearner::new(Method::Lwcp).field_options(FieldOptions::with_scale(s)).fit(&d, Some(&proj)).unwrap();
        errors(&pol, &t).nupe.unwrap()
    };
    let (wide, thin) = (e(1.0), e(16.0));
    assert!(thin < wide && thin < 0.01, "NUPE wide {wide:e}, thin {thin:e}");
}

#[test]
fn fitting_is_deterministic_across_thread_counts() {
    let train = toy(500, 7);
    let proj = true_projections(&train);
    let fit = || PolicyLearner::new(Method::Lwcp).scale(9.0).fit(&train, Some(&proj)).unwrap();
    let a = fit();
    let b = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(fit);
    assert_eq!(a, b);
    let x = toy(50, 8).x;
    let pa = a.predict_all(&x).unwrap();
    for (i, xi) in x.chunks(2).enumerate() {
        let one = a.predict(xi);
        assert!((one[0] - pa[2 * i]).abs() < 1e-12 && (one[1] - pa[2 * i + 1]).abs() < 1e-12);
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let mut d = toy(50, 9);
    // every action zero
    let mut z = d.clone();
    z.u.iter_mut().for_each(|v| *v = 0.0);
    let e = PolicyLearner::new(Method::Lwcc).fit(&z, None).unwrap_err().to_string();
    assert!(e.contains("every action is zero"), "{e}");
    // LWCP without projections, or with too few
    assert!(PolicyLearner::new(Method::Lwcp).fit(&d, None).unwrap_err().to_string().contains("projection"));
    let proj = true_projections(&d);
    assert!(PolicyLearner::new(Method::Lwcp).fit(&d, Some(&proj[..10])).is_err());
    // non-finite states
    d.x[3] = f64::NAN;
    let e = PolicyLearner::new(Method::Dpl).fit(&d, None).unwrap_err().to_string();
    assert!(e.contains("non-finite"), "{e}");
    // a policy applied to data of another dimension
    let pol = PolicyLearner::new(Method::Dpl).fit(&toy(50, 10), None).unwrap();
    assert!(pol.predict_all(&[0.0; 3]).is_err());
    assert!(pol.check_dimensions(3, 2).is_err());
}
