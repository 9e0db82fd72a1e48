//! The dense assembly of every model's normal equations (`policy::dense`, one product `W K`)
//! against the per-model sparse assembly on the same data: the same `B_m` to 1e-10 relative, for
//! every method, both weightings and both solvers; and the fill that picks between them against a
//! count of the weights themselves.

use nalgebra::{DMatrix, DVector};
use nullspace::policy::{Assembly, FieldOptions, Method, PolicyLearner, ReceptiveFields, Solver, Weighting};
use nullspace::Dataset;
use rand::Rng;
use rand_distr::StandardNormal;

/// States around (3, −2, 5) (so that the common origin and the centres differ), actions
/// `u = Ñ (π(x) + ε)` under a random one-row constraint per sample, every 17th action zero.
fn data(n: usize) -> (Dataset, Vec<DMatrix<f64>>) {
    let (p, q) = (3usize, 4usize);
    let mut rng = nullspace::rng::stream(11, &[]);
    let mut x = Vec::new();
    let mut u = Vec::new();
    let mut proj = Vec::new();
    for i in 0..n {
        let xi: Vec<f64> = [3.0, -2.0, 5.0].iter().map(|o| o + rng.sample::<f64, _>(StandardNormal)).collect();
        let a = DMatrix::from_fn(1, q, |_, _| rng.sample::<f64, _>(StandardNormal));
        let nm = nullspace::linalg::null_space_projection(&a);
        let pi = DVector::from_fn(q, |k, _| (xi[k % p] * (k as f64 + 1.0)).sin() + 0.3 * xi[(k + 1) % p]);
        let eps = DVector::from_fn(q, |_, _| 0.05 * rng.sample::<f64, _>(StandardNormal));
        let ui = if i % 17 == 0 { DVector::zeros(q) } else { &nm * (pi + eps) };
        x.extend_from_slice(&xi);
        u.extend_from_slice(ui.as_slice());
        proj.push(nm);
    }
    (Dataset::from_states_actions(p, q, x, u).unwrap(), proj)
}

fn fit(d: &Dataset, proj: &[DMatrix<f64>], m: Method, f: &ReceptiveFields, s: Solver, a: Assembly) -> Vec<f64> {
    PolicyLearner::new(m).fields(f.clone()).solver(s).assembly(a).fit(d, Some(proj)).unwrap().b
}

#[test]
fn dense_and_sparse_assembly_give_the_same_models() {
    let (d, proj) = data(1500);
    let wq = d.q * (d.p + 1);
    for scale in [1.0, 6.0] {
        let placed = FieldOptions::with_scale(scale).fit(&d.x, d.p).unwrap();
        for weighting in [Weighting::Gaussian, Weighting::Normalised] {
            let f = ReceptiveFields { weighting, ..placed.clone() };
            for method in [Method::Lwcc, Method::Lwcp, Method::Dpl] {
                for solver in [Solver::Pinv { rtol: 1e-3 }, Solver::Ridge { lambda: 1e-2 }] {
                    let sparse = fit(&d, &proj, method, &f, solver, Assembly::Sparse);
                    let dense = fit(&d, &proj, method, &f, solver, Assembly::Dense);
                    let mut worst = 0.0f64;
                    for (bs, bd) in sparse.chunks(wq).zip(dense.chunks(wq)) {
                        let norm = bs.iter().map(|v| v * v).sum::<f64>().sqrt();
                        let diff = bs.iter().zip(bd).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
                        assert!(norm > 0.0, "a model fitted on nothing");
                        worst = worst.max(diff / norm);
                    }
                    assert!(
                        worst < 1e-10,
                        "s = {scale}, {weighting:?}, {method:?}, {solver:?}: dense and sparse models differ by {worst:e} \
                         relative ({} models)",
                        f.len()
                    );
                }
            }
        }
    }
}

#[test]
fn auto_assembly_follows_the_fill() {
    let (d, proj) = data(1500);
    for (scale, dense) in [(0.5, true), (40.0, false)] {
        let f = FieldOptions::with_scale(scale).fit(&d.x, d.p).unwrap();
        let fill = f.fill(&d.x, 1e-4);
        assert_eq!(fill >= nullspace::policy::dense::DENSE_FILL, dense, "s = {scale}: fill {fill}");
        let want = if dense { Assembly::Dense } else { Assembly::Sparse };
        let auto = fit(&d, &proj, Method::Lwcp, &f, Solver::Ridge { lambda: 1e-2 }, Assembly::Auto);
        // bit for bit: the automatic choice runs exactly one of the two paths
        assert_eq!(auto, fit(&d, &proj, Method::Lwcp, &f, Solver::Ridge { lambda: 1e-2 }, want), "s = {scale}");
    }
}

#[test]
fn fill_counts_the_weights_above_the_minimum() {
    let (d, _) = data(700);
    for scale in [0.5, 3.0, 20.0] {
        let f = FieldOptions::with_scale(scale).fit(&d.x, d.p).unwrap();
        for w in [1e-4, 0.3] {
            let count = d.x.chunks(d.p).map(|x| (0..f.len()).filter(|&m| f.weight(m, x) >= w).count()).sum::<usize>();
            let want = count as f64 / (d.len() * f.len()) as f64;
            let got = f.fill(&d.x, w);
            assert!((got - want).abs() < 1e-12, "s = {scale}, w = {w}: fill {got}, counted {want}");
        }
    }
    assert_eq!(Assembly::parse("Dense").unwrap(), Assembly::Dense);
    assert!(Assembly::parse("blocked").unwrap_err().to_string().contains("auto, sparse or dense"));
}
