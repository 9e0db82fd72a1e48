//! Independent checks of the baseline constraint estimator (docs/methods.md §3.2): the hyperspherical
//! parametrisation against its defining formula and finite differences, recovery of known
//! constraints, the dimension criterion, and bad input.

use nalgebra::{DMatrix, DVector};
use nullspace::cluster::Rbf;
use nullspace::constraint::baseline::hyperspherical::{angles, rotate_basis, rotate_into_complement, unit_vector};
use nullspace::constraint::baseline::{fit_group, BaselineGroup, BaselineOptions};
use nullspace::Error;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn gauss(rng: &mut ChaCha8Rng, n: usize) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.sample(StandardNormal))
}

/// A random S×T matrix with orthonormal rows (QR of a Gaussian matrix).
fn random_lambda(rng: &mut ChaCha8Rng, s: usize, t: usize) -> DMatrix<f64> {
    let g = DMatrix::from_fn(t, s, |_, _| rng.sample(StandardNormal));
    g.qr().q().transpose()
}

fn projector(l: &DMatrix<f64>) -> DMatrix<f64> {
    l.transpose() * l
}

/// Samples `v = (I − ΛᵀΛ) w` with Gaussian `w`: in the null space of Λ.
fn null_space_samples(rng: &mut ChaCha8Rng, lambda: &DMatrix<f64>, n: usize) -> Vec<DVector<f64>> {
    let t = lambda.ncols();
    let nproj = DMatrix::identity(t, t) - projector(lambda);
    (0..n).map(|_| &nproj * gauss(rng, t)).collect()
}

fn assert_orthonormal_rows(l: &DMatrix<f64>, tol: f64) {
    let err = (l * l.transpose() - DMatrix::identity(l.nrows(), l.nrows())).abs().max();
    assert!(err < tol, "rows not orthonormal: ‖ΛΛᵀ − I‖_max = {err:e}");
}

#[test]
fn hyperspherical_angles_give_unit_vectors_and_round_trip() {
    let mut rng = nullspace::rng::stream(1, &[]);
    for d in 2..=7 {
        for _ in 0..200 {
            // angles → vector: unit norm for any angles
            let th: Vec<f64> = (0..d - 1).map(|_| rng.random_range(-7.0..7.0)).collect();
            let a = unit_vector(&th);
            let norm: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-14);
            // vector → angles → vector: every direction is reached (covers the sphere)
            let u = gauss(&mut rng, d);
            let th = angles(u.as_slice());
            assert_eq!(th.len(), d - 1);
            for &x in &th[..d - 2] {
                assert!((0.0..=std::f64::consts::PI).contains(&x));
            }
            let back = DVector::from_vec(unit_vector(&th));
            assert!((back - u.normalize()).norm() < 1e-13);
        }
        // the axes, both signs, including the singular points of the parametrisation
        for i in 0..d {
            for sign in [1.0, -1.0] {
                let mut e = vec![0.0; d];
                e[i] = sign;
                let back = unit_vector(&angles(&e));
                let err: f64 = back.iter().zip(&e).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(err < 1e-15, "axis {i} sign {sign}: {back:?}");
            }
        }
    }
}

#[test]
fn rotation_chain_matches_the_angles_and_its_derivatives_match_finite_differences() {
    let mut rng = nullspace::rng::stream(2, &[]);
    for d in 2..=6 {
        for _ in 0..50 {
            let th: Vec<f64> = (0..d - 1).map(|_| rng.random_range(-4.0..4.0)).collect();
            let w = gauss(&mut rng, d);
            let alpha = DVector::from_vec(unit_vector(&th));
            // R(θ): first column α(θ), orthogonal
            let mut b = DMatrix::identity(d, d);
            rotate_basis(&mut b, &th);
            assert!((b.column(0) - &alpha).norm() < 1e-14);
            assert!((b.transpose() * &b - DMatrix::identity(d, d)).abs().max() < 1e-14);
            // residual and complement coordinates are R(θ)ᵀ w
            let (mut grad, mut rest) = (vec![0.0; d - 1], vec![0.0; d - 1]);
            let r = rotate_into_complement(&th, w.as_slice(), &mut grad, &mut rest);
            assert!((r - alpha.dot(&w)).abs() < 1e-13);
            let rest_expected = b.columns(1, d - 1).transpose() * &w;
            assert!((DVector::from_vec(rest.clone()) - rest_expected).norm() < 1e-13);
            // ∂r/∂θ_j against central differences of α(θ)ᵀ w
            for j in 0..d - 1 {
                let h = 1e-6;
                let (mut tp, mut tm) = (th.clone(), th.clone());
                tp[j] += h;
                tm[j] -= h;
                let fd = (DVector::from_vec(unit_vector(&tp)).dot(&w) - DVector::from_vec(unit_vector(&tm)).dot(&w))
                    / (2.0 * h);
                assert!((fd - grad[j]).abs() < 1e-8 * (1.0 + w.norm()), "d = {d}, j = {j}: {fd} vs {}", grad[j]);
            }
        }
    }
}

#[test]
fn recovers_a_known_constant_constraint_and_its_dimension() {
    let t = 6;
    for s in 1..=3 {
        for trial in 0..3u64 {
            let mut rng = nullspace::rng::stream(10 + s as u64, &[trial]);
            let lambda = random_lambda(&mut rng, s, t);
            let v = null_space_samples(&mut rng, &lambda, 200);
            for dim in [Some(s), None] {
                let opts = BaselineOptions { dim, seed: trial, ..Default::default() };
                let g = fit_group(&v, None, &opts).unwrap();
                assert_eq!(
                    g.dim(),
                    s,
                    "S = {s}, dim = {dim:?}: residuals {:?}, rejected {:?}",
                    g.residuals,
                    g.rejected
                );
                let l = g.lambda(None);
                assert_eq!(l.shape(), (s, t));
                assert_orthonormal_rows(&l, 1e-12);
                let err = (projector(&lambda) - projector(&l)).norm();
                eprintln!("S = {s}, dim {dim:?}: error {err:e}, rejected {:?}", g.rejected);
                assert!(err < 1e-6, "S = {s}: ‖ΛᵀΛ − Λ̃ᵀΛ̃‖ = {err:e}");
                if dim.is_none() {
                    // the first spurious row was tried and is far above the noise-free residuals
                    let rej = g.rejected.expect("a row beyond S was tried");
                    assert!(rej.relative > 0.1 && rej.residual > 1e-3, "rejected row {rej:?}");
                }
            }
        }
    }
}

#[test]
fn small_noise_gives_small_residuals_and_a_close_projection() {
    let (t, s) = (6, 2);
    let mut rng = nullspace::rng::stream(20, &[]);
    let lambda = random_lambda(&mut rng, s, t);
    let v: Vec<DVector<f64>> =
        null_space_samples(&mut rng, &lambda, 500).into_iter().map(|x| x + 0.01 * gauss(&mut rng, t)).collect();
    let g = fit_group(&v, None, &BaselineOptions::default()).unwrap();
    assert_eq!(g.dim(), s, "residuals {:?}", g.residuals);
    for e in &g.residuals {
        assert!(e.residual < 1e-3, "row residual {e:?}");
    }
    assert_orthonormal_rows(&g.lambda(None), 1e-12);
    let err = (projector(&lambda) - projector(&g.lambda(None))).norm();
    eprintln!("1% noise: projection error {err:e}, rows {:?}, rejected {:?}", g.residuals, g.rejected);
    assert!(err < 0.02, "projection error {err}");
}

/// A single constraint row that rotates with a scalar state: `a(x) = (0.8 cos 1.5x, 0.8 sin 1.5x, 0.6, 0)`.
fn rotating_row(x: f64) -> DVector<f64> {
    DVector::from_vec(vec![0.8 * (1.5 * x).cos(), 0.8 * (1.5 * x).sin(), 0.6, 0.0])
}

fn rotating_samples(rng: &mut ChaCha8Rng, n: usize) -> (Vec<f64>, Vec<DVector<f64>>) {
    let xs: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
    let v = xs
        .iter()
        .map(|&x| {
            let a = rotating_row(x);
            let w = gauss(rng, 4);
            let aw = a.dot(&w);
            w - a * aw
        })
        .collect();
    (xs, v)
}

#[test]
fn state_dependent_angles_follow_a_rotating_constraint_on_held_out_states() {
    let mut rng = nullspace::rng::stream(30, &[]);
    let (xs, v) = rotating_samples(&mut rng, 400);
    let rbf = Rbf::fit(&xs, 1, 8, 5).unwrap();
    let feats: Vec<DVector<f64>> = xs.iter().map(|&x| rbf.features(&[x])).collect();
    let g = fit_group(&v, Some(&feats), &BaselineOptions { dim: Some(1), ..Default::default() }).unwrap();
    assert_eq!(g.features, Some(8));
    let trained = g.residuals[0].residual;
    assert!(trained < 1e-4, "training residual {trained}");

    // a constant row cannot follow the rotation: the state-dependent fit must do much better
    let c = fit_group(&v, None, &BaselineOptions { dim: Some(1), ..Default::default() }).unwrap();
    let constant = c.residuals[0].residual;
    assert!(constant > 100.0 * trained, "constant {constant} vs state-dependent {trained}");

    let (xt, vt) = rotating_samples(&mut rng, 200);
    let (mut num, mut den, mut worst, mut mean_err) = (0.0, 0.0, 0.0f64, 0.0);
    for (&x, v) in xt.iter().zip(&vt) {
        let l = g.lambda(Some(&rbf.features(&[x])));
        assert_orthonormal_rows(&l, 1e-12);
        let r = (&l * v).norm_squared();
        num += r;
        den += v.norm_squared();
        let a = rotating_row(x);
        let pe = (a.clone() * a.transpose() - projector(&l)).norm();
        mean_err += pe / xt.len() as f64;
        worst = worst.max(pe);
    }
    eprintln!("state-dependent: train {trained:e}, constant {constant:e}, held-out residual {:e}, projection error mean {mean_err:e}, worst {worst:e}", num / den);
    assert!(num / den < 1e-4, "held-out normalised residual {}", num / den);
    // what is left is the RBF approximation of the angles (largest near the ends of the range);
    // a constant row would be off by ~0.3 here
    assert!(mean_err < 1e-2 && worst < 0.03, "held-out projection error mean {mean_err}, worst {worst}");
}

#[test]
fn fits_are_reproducible_and_serialise() {
    let mut rng = nullspace::rng::stream(40, &[]);
    let lambda = random_lambda(&mut rng, 2, 5);
    let v: Vec<DVector<f64>> =
        null_space_samples(&mut rng, &lambda, 100).into_iter().map(|x| x + 0.05 * gauss(&mut rng, 5)).collect();
    let opts = BaselineOptions { dim: Some(2), seed: 9, ..Default::default() };
    let a = fit_group(&v, None, &opts).unwrap();
    let b = fit_group(&v, None, &opts).unwrap();
    assert_eq!(a, b);
    let json = serde_json::to_string(&a).unwrap();
    let back: BaselineGroup = serde_json::from_str(&json).unwrap();
    // serde_json's default float parsing may be off by an ulp
    assert_eq!((back.dim(), back.t, back.features), (a.dim(), a.t, a.features));
    assert!((back.lambda(None) - a.lambda(None)).abs().max() < 1e-14);
    // state-dependent model without its features: NaN from lambda, an error from try_lambda
    let xs: Vec<f64> = (0..100).map(|i| i as f64 / 100.0).collect();
    let rbf = Rbf::fit(&xs, 1, 3, 1).unwrap();
    let feats: Vec<DVector<f64>> = xs.iter().map(|&x| rbf.features(&[x])).collect();
    let g = fit_group(&v, Some(&feats), &BaselineOptions { dim: Some(1), restarts: 2, ..Default::default() }).unwrap();
    assert!(g.lambda(None).iter().all(|x| x.is_nan()));
    assert!(g.try_lambda(None).is_err());
    assert!(matches!(g.try_lambda(Some(&DVector::zeros(2))), Err(Error::Shape(_))));
    assert_orthonormal_rows(&g.lambda(Some(&feats[0])), 1e-12);
    // a malformed model (e.g. an edited file) is an error, not a panic
    let mut bad = a.clone();
    bad.rows[1].push(0.0);
    assert!(bad.try_lambda(None).is_err() && bad.lambda(None).iter().all(|x| x.is_nan()));
    let mut bad = a.clone();
    bad.t = 2;
    assert!(bad.try_lambda(None).is_err());
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let ok: Vec<DVector<f64>> = (0..10).map(|i| DVector::from_fn(3, |j, _| ((i * 3 + j) as f64).sin())).collect();
    let d = BaselineOptions::default();
    let fit = |v: &[DVector<f64>], f: Option<&[DVector<f64>]>, o: &BaselineOptions| fit_group(v, f, o).unwrap_err();
    assert!(matches!(fit(&[], None, &d), Error::InsufficientData(_)));
    let mut ragged = ok.clone();
    ragged[4] = DVector::zeros(2);
    assert!(matches!(fit(&ragged, None, &d), Error::Shape(_)));
    let mut nan = ok.clone();
    nan[2][1] = f64::NAN;
    assert!(matches!(fit(&nan, None, &d), Error::NonFinite(_)));
    let mut inf = ok.clone();
    inf[0][0] = f64::INFINITY;
    assert!(matches!(fit(&inf, None, &d), Error::NonFinite(_)));
    assert!(matches!(fit(&vec![DVector::zeros(3); 10], None, &d), Error::InsufficientData(_)));
    assert!(matches!(fit(&ok[..2], None, &d), Error::InsufficientData(_)));
    for s in [0, 3, 4] {
        assert!(matches!(fit(&ok, None, &BaselineOptions { dim: Some(s), ..d.clone() }), Error::Invalid(_)));
    }
    let feats: Vec<DVector<f64>> = vec![DVector::from_element(2, 0.5); 10];
    assert!(matches!(fit(&ok, Some(&feats[..9]), &d), Error::Shape(_)));
    let mut ragged_f = feats.clone();
    ragged_f[3] = DVector::from_element(3, 0.3);
    assert!(matches!(fit(&ok, Some(&ragged_f), &d), Error::Shape(_)));
    let mut nan_f = feats.clone();
    nan_f[5][0] = f64::NAN;
    assert!(matches!(fit(&ok, Some(&nan_f), &d), Error::NonFinite(_)));
    assert!(matches!(fit(&ok, Some(&vec![DVector::zeros(0); 10]), &d), Error::Shape(_)));
    assert!(matches!(fit(&ok, None, &BaselineOptions { restarts: 0, ..d.clone() }), Error::Invalid(_)));
    assert!(matches!(fit(&ok, None, &BaselineOptions { ftol: -1.0, ..d.clone() }), Error::Invalid(_)));
    assert!(matches!(fit(&ok, None, &BaselineOptions { patience: 0, ..d.clone() }), Error::Invalid(_)));
    // messages name what is wrong
    assert!(fit(&ok, None, &BaselineOptions { dim: Some(3), ..d.clone() }).to_string().contains("S = 3"));
    assert!(fit(&nan, None, &d).to_string().contains("sample 2"));
}

#[test]
fn without_a_constraint_the_row_stays_unit_and_reaches_the_smallest_eigenvalue() {
    // anisotropic data with no exact constraint: the objective cannot be driven to zero by
    // shrinking the row; the best unit row leaves λ_min(D) / tr(D) (Rayleigh quotient)
    let t = 5;
    let mut rng = nullspace::rng::stream(50, &[]);
    let scale = [1.0, 0.9, 0.8, 0.7, 0.6];
    let mix = random_lambda(&mut rng, t, t);
    let v: Vec<DVector<f64>> = (0..300)
        .map(|_| mix.transpose() * DVector::from_fn(t, |i, _| scale[i] * rng.sample::<f64, _>(StandardNormal)))
        .collect();
    let d: DMatrix<f64> = v.iter().map(|x| x * x.transpose()).fold(DMatrix::zeros(t, t), |a, b| a + b);
    let lmin = d.clone().symmetric_eigen().eigenvalues.min();
    let g = fit_group(&v, None, &BaselineOptions { dim: Some(1), ..Default::default() }).unwrap();
    let e = g.residuals[0].residual;
    // 1e-6: LM stops at a relative objective change of ftol = 1e-8; the next eigenvalue is ≳ 10% away
    assert!((e - lmin / d.trace()).abs() < 1e-6 * e, "row residual {e} vs λ_min/tr {}", lmin / d.trace());
    assert_orthonormal_rows(&g.lambda(None), 1e-12);
    // with the dimension left open, no row passes: S = 0
    let auto = fit_group(&v, None, &BaselineOptions::default()).unwrap();
    assert_eq!(auto.dim(), 0, "{:?}", auto.rejected);
    assert_eq!(auto.lambda(None).shape(), (0, t));
}
