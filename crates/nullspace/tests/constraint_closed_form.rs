//! The closed-form estimator recovers a known constraint from its own data (docs/methods.md §3.1), on
//! synthetic data independent of the simulator: random orthonormal `Λ`, random `Φ_A(x_n)`,
//! random policies, `u = N π` (or with noise).

use nalgebra::DMatrix;
use nullspace::constraint::{
    ClosedForm, ConstraintEstimator, ConstraintModel, ConstraintOptions, ForcedAction, PhiSpec,
};
use nullspace::data::{Dataset, Labels};
use nullspace::linalg::{null_space_projection, pinv, PINV_RTOL};
use nullspace::metrics::projection::{nppe, projection_errors};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn gauss(rng: &mut ChaCha8Rng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.sample(StandardNormal))
}

/// `s×t` with orthonormal rows (thesis eq. 3.13).
fn orthonormal_rows(rng: &mut ChaCha8Rng, s: usize, t: usize) -> DMatrix<f64> {
    let q = gauss(rng, t, s).qr().q();
    q.transpose()
}

#[derive(Clone, Copy, PartialEq)]
enum Noise {
    None,
    Policy(f64),
    Observation(f64),
}

struct Truth {
    lambda: Vec<DMatrix<f64>>,
}

/// Groups `0..dims.len()`, group `g` of dimension `dims[g]`, `n` samples each, `T×Q` random `Φ_A`.
fn synthetic(dims: &[usize], t: usize, q: usize, n: usize, noise: Noise, seed: u64) -> (Dataset, Truth) {
    let p = q;
    let (mut x, mut u, mut pi, mut nn, mut phi, mut label) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut lambdas = vec![];
    for (g, &s) in dims.iter().enumerate() {
        let mut rng = nullspace::rng::stream(seed, &[g as u64]);
        let lambda = orthonormal_rows(&mut rng, s, t);
        for _ in 0..n {
            let xs = gauss(&mut rng, p, 1);
            let f = gauss(&mut rng, t, q);
            let pol = gauss(&mut rng, q, 1).add_scalar(0.5);
            let n_true = null_space_projection(&(&lambda * &f));
            let obs = match noise {
                Noise::None => &n_true * &pol,
                Noise::Policy(nu) => {
                    let e = gauss(&mut rng, q, 1) * (nu * pol.norm() / (q as f64).sqrt());
                    &n_true * (&pol + e)
                }
                Noise::Observation(nu) => {
                    let clean = &n_true * &pol;
                    let e = gauss(&mut rng, q, 1) * (nu * clean.norm() / (q as f64).sqrt());
                    clean + e
                }
            };
            x.extend(xs.iter());
            u.extend(obs.iter());
            pi.extend(pol.iter());
            nn.extend(n_true.transpose().iter()); // row-major
            phi.extend(f.transpose().iter());
            label.push(g as i64);
        }
        lambdas.push(lambda);
    }
    let total = label.len();
    let mut labels = Labels::single_group(total);
    labels.constraint = label;
    let d = Dataset {
        p,
        q,
        x,
        u,
        u_full: None,
        pi: Some(pi),
        n: Some(nn),
        phi_a: Some((t, phi)),
        labels,
        task_points: None,
    };
    d.validate().unwrap();
    (d, Truth { lambda: lambdas })
}

fn row_space_distance(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a.transpose() * a - b.transpose() * b).norm()
}

#[test]
fn noise_free_and_policy_noise_recover_the_constraint_exactly_with_s_chosen() {
    let dims = [1, 3, 5];
    for noise in [Noise::None, Noise::Policy(0.2)] {
        let (d, truth) = synthetic(&dims, 9, 7, 400, noise, 11);
        let model = ClosedForm::new(ConstraintOptions::default()).fit(&d).unwrap();
        for (g, &s) in dims.iter().enumerate() {
            let grp = model.group(g as i64).unwrap();
            assert_eq!(grp.dim, s, "group {g}: S chosen from the spectrum {:?}", grp.eigenvalues);
            assert!(grp.dim_auto);
            // the spectrum: S zeros, then a jump
            assert!(grp.eigenvalues[s - 1] < 1e-12 * grp.eigenvalues[8], "{:?}", grp.eigenvalues);
            assert!(row_space_distance(&grp.lambda_matrix(), &truth.lambda[g]) < 1e-9);
            let sub = d.subset(&d.groups()[&(g as i64)]);
            let e = nppe(&sub, &model.projections(&sub).unwrap()).unwrap();
            assert!(e < 1e-12, "group {g}: NPPE {e}");
        }
    }
}

#[test]
fn observation_noise_degrades_gracefully() {
    let (d, _) = synthetic(&[2], 6, 7, 2000, Noise::Observation(0.2), 5);
    let model = ClosedForm::new(ConstraintOptions::default().dim(Some(2))).fit(&d).unwrap();
    let e = projection_errors(&d, &model.projections(&d).unwrap()).unwrap();
    let nppe = e.nppe.unwrap();
    assert!(nppe > 1e-8 && nppe < 3e-2, "NPPE {nppe}");
    // NPOE then measures the observation noise the estimate projects out: of order ν² S / Q of ‖u‖²
    assert!(e.npoe > 1e-4 && e.npoe < 5e-2, "NPOE {}", e.npoe);
}

#[test]
fn identity_features_learn_a_joint_space_constraint() {
    // Φ_A = I: the data's own Phi_A replaced by the identity, Λ acting on actions directly.
    let q = 5;
    let mut rng = nullspace::rng::stream(3, &[]);
    let lambda = orthonormal_rows(&mut rng, 2, q);
    let n_true = null_space_projection(&lambda);
    let n = 300;
    let pi: Vec<f64> = (0..n * q).map(|_| rng.sample::<f64, _>(StandardNormal)).collect();
    let u: Vec<f64> = pi
        .chunks(q)
        .flat_map(|p| (&n_true * DMatrix::from_column_slice(q, 1, p)).iter().copied().collect::<Vec<_>>())
        .collect();
    let mut d = Dataset::from_states_actions(q, q, pi.clone(), u).unwrap();
    d.pi = Some(pi);
    d.n = Some((0..n).flat_map(|_| n_true.transpose().iter().copied().collect::<Vec<_>>()).collect());
    let model = ClosedForm::new(ConstraintOptions::with_phi(PhiSpec::Identity)).fit(&d).unwrap();
    assert_eq!(model.groups[0].dim, 2);
    assert!(nppe(&d, &model.projections(&d).unwrap()).unwrap() < 1e-12);
    let one = model.projection(0, d.x(0), None).unwrap();
    assert!((one - &n_true).norm() < 1e-10);
}

#[test]
fn fit_is_independent_of_thread_count_and_model_round_trips() {
    let (d, _) = synthetic(&[2, 4], 8, 6, 5000, Noise::Observation(0.05), 9);
    let opts = ConstraintOptions::default();
    let par = ClosedForm::new(opts.clone()).fit(&d).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let ser = pool.install(|| ClosedForm::new(opts).fit(&d).unwrap());
    assert_eq!(par, ser);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    par.save(&path).unwrap();
    let back = ConstraintModel::load(&path).unwrap();
    assert_eq!(back, par);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let g0 = &json["groups"][0];
    assert_eq!(g0["constraint"], 0);
    assert_eq!(g0["dim"], 2);
    assert_eq!(g0["phi"], "data");
    assert_eq!(g0["lambda"].as_array().unwrap().len(), 2);
    assert_eq!(g0["lambda"][0].as_array().unwrap().len(), 8);
    let eig: Vec<f64> = g0["eigenvalues"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(eig.windows(2).all(|w| w[0] <= w[1]));
    // one-state projection equals the batch one
    let batch = back.projections(&d).unwrap();
    let one = back.projection(1, d.x(5000), d.phi_a(5000).as_ref()).unwrap();
    assert!((one - &batch[5000]).norm() < 1e-14);
}

#[test]
fn forced_action_recovers_the_constraint_from_full_actions() {
    // u_full = A⁺b + Nπ with b = W_b Φ_b(x): the plain estimator on u_full is wrong, the forced one exact.
    let (q, t, s, r, n) = (7, 9, 3, 4, 600);
    let mut rng = nullspace::rng::stream(21, &[]);
    let lambda = orthonormal_rows(&mut rng, s, t);
    let wb = gauss(&mut rng, s, r);
    let (mut x, mut uf, mut pi, mut nn, mut phi, mut phib) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..n {
        let f = gauss(&mut rng, t, q);
        let fb = gauss(&mut rng, r, 1);
        let pol = gauss(&mut rng, q, 1);
        let a = &lambda * &f;
        let n_true = null_space_projection(&a);
        let full = pinv(&a, PINV_RTOL) * (&wb * &fb) + &n_true * &pol;
        x.extend(fb.iter());
        uf.extend(full.iter());
        pi.extend(pol.iter());
        nn.extend(n_true.transpose().iter());
        phi.extend(f.transpose().iter());
        phib.extend(fb.iter());
    }
    let mut d = Dataset::from_states_actions(r, q, x, uf.clone()).unwrap();
    d.u_full = Some(uf);
    d.pi = Some(pi);
    d.n = Some(nn);
    d.phi_a = Some((t, phi));
    let opts = ConstraintOptions::default();
    let forced = ForcedAction::new(opts.clone(), phib.to_vec(), r).fit(&d).unwrap();
    assert_eq!(forced.groups[0].dim, s);
    assert!(row_space_distance(&forced.groups[0].lambda_matrix(), &lambda) < 1e-9);
    let e = nppe(&d, &forced.projections(&d).unwrap()).unwrap();
    assert!(e < 1e-12, "forced-action NPPE {e}");
    let plain = ClosedForm::new(opts.dim(Some(s))).fit(&d).unwrap();
    let e_plain = nppe(&d, &plain.projections(&d).unwrap()).unwrap();
    assert!(e_plain > 1e-3, "the plain estimator should not see through the task part: NPPE {e_plain}");
    assert!(ForcedAction::new(ConstraintOptions::default(), phib[..10].to_vec(), r).fit(&d).is_err());
}
