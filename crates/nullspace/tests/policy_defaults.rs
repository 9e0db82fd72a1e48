//! The defaults on data nobody tuned for (the MATLAB toolbox's kinds of demonstration problems,
//! generated here from known functions): the defaults of `PolicySpec` (`--model auto`, and
//! `--model local` with its width and cut-off left to the cross-validation) against every
//! configuration a user could choose by hand, scored on the true policy (NUPE), which the
//! selection never sees. Each test prints its numbers (`cargo test --release --test
//! policy_defaults -- --nocapture`).
//!
//! - the toolbox's 2-D limit cycle, every sample at a uniform random state under its own random
//!   1-D constraint, no labels: the defaults within 4× of the best hand-chosen model, which is
//!   picked on the test samples themselves (measured 3.1e-6 against 9.2e-7 for `rbf:200,w=16`
//!   and 1.7e-6 for the toolbox's own grid RBF; the toolbox's demonstration reports 7.4e-4 on its
//!   data), `--model local` within 2× of the best local models by hand;
//! - a nonlinear limit cycle, each trajectory under its own random 1-D constraint (labelled);
//! - a 2-link arm whose every sample has its own random constraint, the file without group or
//!   trajectory labels (the folds are contiguous blocks), exact data: rounding-level errors by
//!   default, also for `--model local` (the thesis' cut-off 1e-3 at the same width is not);
//! - supplied features with more rows than action dimensions (18 rows of `Φ_A` for 2-D actions):
//!   the automatic `S` never above `Q − 1` nor the features' rank, a given `S ≥ Q` one line.

use nalgebra::{DMatrix, DVector};
use nullspace::data::{Dataset, Labels};
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::select::{folds, select_auto, Folds};
use nullspace::policy::{
    FieldOptions, Method, ModelChoice, ParametricPolicy, ParametricSpec, Policy, PolicyFit, PolicyLearner, PolicySpec,
    ReceptiveFields, Solver, Weighting,
};
use nullspace::robot::Robot;

/// A tiny deterministic generator (xorshift), uniform in [-1, 1].
struct Draw(u64);
impl Draw {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    /// Uniform in [0, 1].
    fn unit(&mut self) -> f64 {
        0.5 * (self.next() + 1.0)
    }
}

/// `N = I − a aᵀ / ‖a‖²` of a constraint row `a`.
fn null_of(a: &[f64]) -> DMatrix<f64> {
    let a = DVector::from_column_slice(a);
    DMatrix::identity(a.len(), a.len()) - &a * a.transpose() / a.norm_squared()
}

/// Data of `pi` seen through the projections `proj`, with the true `π` and `N` (for scoring).
fn dataset(x: Vec<f64>, pi: Vec<f64>, proj: &[DMatrix<f64>], labels: Labels) -> Dataset {
    let q = proj[0].nrows();
    let p = x.len() / proj.len();
    let mut u = Vec::new();
    let mut n = Vec::new();
    for (i, m) in proj.iter().enumerate() {
        u.extend((m * DVector::from_column_slice(&pi[i * q..(i + 1) * q])).iter());
        n.extend(m.transpose().iter()); // row-major
    }
    let mut d = Dataset::from_states_actions(p, q, x, u).unwrap();
    d.pi = Some(pi);
    d.n = Some(n);
    d.labels = labels;
    d
}

/// NUPE of `policy` on `test`.
fn nupe(policy: &Policy, test: &Dataset) -> f64 {
    PolicyErrors::evaluate(test, &policy.predict_all(&test.x).unwrap()).unwrap().nupe.unwrap()
}

/// The limit cycle `ṙ = r(1 − r²)`, `θ̇ = 1` in Cartesian form.
fn limit_cycle(x: &[f64]) -> [f64; 2] {
    let r2 = x[0] * x[0] + x[1] * x[1];
    [x[0] * (1.0 - r2) - x[1], x[1] * (1.0 - r2) + x[0]]
}

/// `trajectories` of `steps` samples from random starts in [-2, 2]², each under its own random
/// 1-D constraint (labelled), integrated with `dt = 0.05`; `u = N π` exactly.
fn limit_cycle_data(trajectories: usize, steps: usize, seed: u64) -> (Dataset, Vec<DMatrix<f64>>) {
    let mut g = Draw(seed);
    let (mut x, mut pi, mut proj) = (Vec::new(), Vec::new(), Vec::new());
    let mut labels = Labels::single_group(trajectories * steps);
    for t in 0..trajectories {
        let mut s = [2.0 * g.next(), 2.0 * g.next()];
        let n = null_of(&[g.next(), g.next()]);
        for k in 0..steps {
            let f = limit_cycle(&s);
            x.extend(s);
            pi.extend(f);
            let u = &n * DVector::from_column_slice(&f);
            labels.constraint[t * steps + k] = t as i64;
            labels.trajectory[t * steps + k] = t as i64;
            labels.step[t * steps + k] = k as i64;
            proj.push(n.clone());
            s = [s[0] + 0.05 * u[0], s[1] + 0.05 * u[1]];
        }
    }
    (dataset(x, pi, &proj, labels), proj)
}

/// The lowest NUPE on `test` of local linear models fitted on `train` by `method` at scale
/// factors 1 … 256 with both cut-offs, and which.
fn best_local_by_hand(train: &Dataset, proj: &[DMatrix<f64>], test: &Dataset, method: Method) -> (f64, String) {
    let pr = (method == Method::Lwcp).then_some(proj);
    let mut best = (f64::INFINITY, String::new());
    for scale in [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0] {
        let fields = FieldOptions { scale, ..Default::default() }.fit(&train.x, train.p).unwrap();
        for rtol in [1e-12, 1e-3] {
            let l = PolicyLearner::new(method).fields(fields.clone()).solver(Solver::Pinv { rtol });
            let e = nupe(&Policy::LocalLinear(l.fit(train, pr).unwrap()), test);
            if e < best.0 {
                best = (e, format!("local s={scale} rtol {rtol:e}"));
            }
        }
    }
    best
}

/// Every configuration a user could choose by hand on `train`: the local linear models of
/// [`best_local_by_hand`], global RBF models with 10 … 200 centres at 1 … 64 times the
/// nearest-centre variance and the additive models, each at every ridge of the selection; the
/// lowest NUPE on `test`, and which.
fn best_by_hand(train: &Dataset, proj: &[DMatrix<f64>], test: &Dataset, method: Method) -> (f64, String) {
    let pr = (method == Method::Lwcp).then_some(proj);
    let mut best = best_local_by_hand(train, proj, test, method);
    let mut specs: Vec<String> = vec!["additive:8".into(), "additive:16".into()];
    for k in [10, 20, 50, 100, 200] {
        specs.extend(["", ",w=4", ",w=16", ",w=64"].iter().map(|w| format!("rbf:{k}{w}")));
    }
    for spec in specs {
        let spec: ParametricSpec = spec.parse().unwrap();
        for ridge in nullspace::policy::select::RIDGES {
            let model = spec.build(train, &Robot::lwr3(), 0).unwrap();
            let p = ParametricPolicy::fit(model, method, ridge, train, pr).unwrap();
            let e = nupe(&Policy::Parametric(p), test);
            if e < best.0 {
                best = (e, format!("{spec} ridge {ridge:e}"));
            }
        }
    }
    best
}

/// The defaults' fit of `spec` and its NUPE on `test`, with what it chose.
fn by_default(spec: PolicySpec, train: &Dataset, proj: &[DMatrix<f64>], test: &Dataset) -> (f64, String, PolicyFit) {
    let pr = (spec.method == Method::Lwcp).then_some(proj);
    let fit = spec.fit(train, pr, &|_| {}).unwrap();
    let s = fit.selection.as_ref().expect("the defaults select");
    let c = &s.candidates[s.chosen];
    let which = format!("{} {} ({})", c.model, c.regulariser, s.folds);
    (nupe(&fit.policy, test), which, fit)
}

/// `--model local` with nothing else given.
fn local_default(method: Method) -> PolicySpec {
    PolicySpec { model: Some(ModelChoice::Local), ..PolicySpec::new(method) }
}

/// The toolbox's 2-D limit cycle (`demo_toy_example_2D`: radius² 0.75, unit angular velocity):
/// `n` states uniform in [-1, 1]², each under its own 1-D constraint whose normal is a random
/// direction of the first quadrant, `u = Nπ` exactly; no labels.
fn toolbox_limit_cycle(n: usize, seed: u64) -> (Dataset, Vec<DMatrix<f64>>) {
    let mut g = Draw(seed);
    let (mut x, mut pi, mut proj) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let s = [g.next(), g.next()];
        let r = 0.75 - s[0] * s[0] - s[1] * s[1];
        x.extend(s);
        pi.extend([-(r * s[0] - s[1]), -(r * s[1] + s[0])]);
        proj.push(null_of(&[g.unit(), g.unit()]));
    }
    (dataset(x, pi, &proj, Labels::single_group(n)), proj)
}

/// A `k × k` grid over [lo, hi]² (row-major centres).
fn grid(k: usize, lo: f64, hi: f64) -> Vec<f64> {
    let at = |i: usize| lo + (hi - lo) * i as f64 / (k - 1) as f64;
    (0..k * k).flat_map(|i| [at(i / k), at(i % k)]).collect()
}

#[test]
fn the_toolbox_limit_cycle_is_learnt_as_well_as_the_best_hand_chosen_model() {
    let (train, proj) = toolbox_limit_cycle(500, 11);
    let (test, _) = toolbox_limit_cycle(500, 12);
    let method = Method::Lwcc; // the toolbox's objective; here LWCP gives the same numbers
    let (ours, which, fit) = by_default(PolicySpec::new(method), &train, &proj, &test);
    assert_eq!(fit.selection.as_ref().unwrap().folds, Folds::Blocks(5));
    let (mut hand, mut how) = best_by_hand(&train, &proj, &test, method);
    // the toolbox's own configurations: 100 RBFs on a 10 × 10 grid over the range ± 0.1 with
    // var 0.5 (the global model, given centres), and local models on that grid with var 0.005
    let centres = grid(10, -1.1, 1.1);
    for ridge in nullspace::policy::select::RIDGES {
        let spec = PolicySpec {
            model: Some(ModelChoice::Named("rbf:100".parse().unwrap())),
            fields: Some((centres.clone(), 0.5)),
            ridge: Some(ridge),
            ..PolicySpec::new(method)
        };
        let e = nupe(&spec.fit(&train, None, &|_| {}).unwrap().policy, &test);
        if e < hand {
            (hand, how) = (e, format!("the toolbox's grid rbf:100 var 0.5 ridge {ridge:e}"));
        }
    }
    let toolbox_local = ReceptiveFields::new(2, centres, 0.005, Weighting::Gaussian).unwrap();
    for rtol in [1e-12, 1e-3] {
        let l = PolicyLearner::new(method).fields(toolbox_local.clone()).solver(Solver::Pinv { rtol });
        let e = nupe(&Policy::LocalLinear(l.fit(&train, None).unwrap()), &test);
        if e < hand {
            (hand, how) = (e, format!("the toolbox's grid local var 0.005 rtol {rtol:e}"));
        }
    }
    let (local, local_which, _) = by_default(local_default(method), &train, &proj, &test);
    let (local_hand, local_how) = best_local_by_hand(&train, &proj, &test, method);
    // `--model rbf`: the class alone, its number of centres and width chosen
    let class: ModelChoice = "rbf".parse().unwrap();
    assert_eq!(class.to_string(), "rbf");
    let (rbf, rbf_which, _) =
        by_default(PolicySpec { model: Some(class.clone()), ..PolicySpec::new(method) }, &train, &proj, &test);
    assert!(rbf_which.starts_with("rbf:") && rbf <= 4.0 * hand, "{rbf:.3e} {rbf_which}");
    let e = PolicySpec { model: Some(class), ridge: Some(1e-3), ..PolicySpec::new(method) }.check().unwrap_err();
    assert!(e.to_string().contains("--ridge"), "{e}");
    println!("toolbox limit cycle, NUPE on 500 fresh samples:");
    println!("  defaults (auto)        {ours:.3e}  {which}");
    println!("  best by hand           {hand:.3e}  {how}");
    println!("  --model rbf            {rbf:.3e}  {rbf_which}");
    println!("  --model local          {local:.3e}  {local_which}");
    println!("  best local by hand     {local_hand:.3e}  {local_how}");
    // measured: auto 3.1e-6 (rbf:100,w=16), by hand 9.2e-7 (rbf:200,w=16, not in auto's family:
    // 200 centres cost too much on the wiping data) and 1.7e-6 (the toolbox's grid RBF); local
    // 4.9e-4 (s = 64, exact solve) = the best local by hand; before the RBF widths and the
    // narrower fields were chosen: auto 3.7e-3, --model local 0.125
    assert!(ours <= 4.0 * hand && ours < 1e-4, "auto {ours:.3e} ({which}); by hand {hand:.3e} ({how})");
    assert!(local <= 2.0 * local_hand, "local {local:.3e} ({local_which}); by hand {local_hand:.3e} ({local_how})");
}

#[test]
fn a_nonlinear_limit_cycle_is_learnt_as_well_as_the_best_hand_chosen_model() {
    let (train, proj) = limit_cycle_data(40, 25, 7);
    let (test, _) = limit_cycle_data(10, 25, 99);
    let (ours, which, fit) = by_default(PolicySpec::new(Method::Lwcp), &train, &proj, &test);
    assert_eq!(fit.selection.as_ref().unwrap().folds, Folds::Constraints(40));
    let (hand, how) = best_by_hand(&train, &proj, &test, Method::Lwcp);
    // the defaults' own field width (s = 1) alone is far off
    let wide = FieldOptions::default().fit(&train.x, 2).unwrap();
    let default_local = PolicyLearner::new(Method::Lwcp).fields(wide).fit(&train, Some(&proj)).unwrap();
    let plain = nupe(&Policy::LocalLinear(default_local), &test);
    println!("trajectory limit cycle, NUPE on 10 fresh trajectories:");
    println!("  defaults (auto)        {ours:.3e}  {which}");
    println!("  best by hand           {hand:.3e}  {how}");
    println!("  local s = 1            {plain:.3e}");
    // measured: auto 1.1e-4 (rbf:100,w=16); before the RBF widths were chosen auto reached
    // 9.1e-2 (local s = 4) against 9.9e-3 by hand (local s = 16)
    assert!(ours <= 3.0 * hand.max(1e-6), "auto {ours:.3e} ({which}); by hand {hand:.3e} ({how})");
    assert!(ours < 0.01 * plain, "auto {ours:.3e} against the default width's {plain:.3e}");
}

/// A planar 2-link arm (unit links): every sample at a random pose under its own random
/// constraint on the joint velocities, `π(q) = −0.5 (q − q*)`; no labels at all.
#[test]
fn per_sample_constraints_without_labels_give_rounding_level_errors() {
    let mut g = Draw(3);
    let n = 300;
    let target = [0.4, -0.8];
    let (mut x, mut pi, mut proj) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let q = [std::f64::consts::PI * g.next(), std::f64::consts::PI * g.next()];
        x.extend(q);
        pi.extend([-0.5 * (q[0] - target[0]), -0.5 * (q[1] - target[1])]);
        proj.push(null_of(&[g.next(), g.next()]));
    }
    let data = dataset(x, pi, &proj, Labels::single_group(n));
    let (_, how) = folds(&data).unwrap();
    assert_eq!(how, Folds::Blocks(5));
    assert!(how.to_string().contains("contiguous blocks"), "{how}");
    for method in [Method::Lwcp, Method::Lwcc] {
        let pr = (method == Method::Lwcp).then_some(&proj[..]);
        let auto = select_auto(&data, pr, method, &Robot::lwr3(), &FieldOptions::default(), 0).unwrap();
        assert_eq!(auto.folds, Folds::Blocks(5));
        let e = nupe(&auto.policy, &data);
        let c = &auto.candidates[auto.chosen];
        assert!(e < 1e-20, "{method:?}: auto chose {} {}: NUPE {e:.3e}", c.model, c.regulariser);
    }
}

/// One constraint group but several trajectories: one fold per trajectory, said so.
#[test]
fn one_group_folds_by_trajectory() {
    let (mut data, _) = limit_cycle_data(4, 10, 5);
    data.labels.constraint.fill(0);
    let (relabelled, how) = folds(&data).unwrap();
    assert_eq!(how, Folds::Trajectories(4));
    assert!(how.to_string().contains("trajectory"), "{how}");
    assert_eq!(relabelled.groups().len(), 4);
    assert!(folds(&data.subset(&[0])).is_err());
}

/// The toolbox's 2-link arm (`demo_2_link_arm`, unit links): 40 trajectories of 40 steps
/// (`dt = 0.1`) from `q ∈ [0°, 10°] × [90°, 100°]`, `π(q) = q* − q` with `q* = (10°, −10°)`,
/// every sample under its own constraint `a_nᵀ J(q_n)` on the tool's velocity (`a_n` a random
/// direction of the first quadrant); no labels, `u = Nπ` exactly.
fn toolbox_arm(seed: u64) -> (Dataset, Vec<DMatrix<f64>>) {
    let mut g = Draw(seed);
    let deg = std::f64::consts::PI / 180.0;
    let target = [10.0 * deg, -10.0 * deg];
    let (mut x, mut pi, mut proj) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..40 {
        let mut q = [10.0 * deg * g.unit(), (90.0 + 10.0 * g.unit()) * deg];
        for _ in 0..40 {
            let f = [target[0] - q[0], target[1] - q[1]];
            let (s1, c1, s12, c12) = (q[0].sin(), q[0].cos(), (q[0] + q[1]).sin(), (q[0] + q[1]).cos());
            let a = [g.unit(), g.unit()];
            let n = null_of(&[a[0] * (-s1 - s12) + a[1] * (c1 + c12), -a[0] * s12 + a[1] * c12]);
            let u = &n * DVector::from_column_slice(&f);
            x.extend(q);
            pi.extend(f);
            proj.push(n);
            q = [q[0] + 0.1 * u[0], q[1] + 0.1 * u[1]];
        }
    }
    let n = proj.len();
    (dataset(x, pi, &proj, Labels::single_group(n)), proj)
}

#[test]
fn the_toolbox_arm_without_labels_is_learnt_to_rounding_by_default() {
    let (train, proj) = toolbox_arm(5);
    let (test, _) = toolbox_arm(6);
    println!("toolbox 2-link arm, per-sample constraints, no labels; NUPE on 1 600 fresh samples:");
    for method in [Method::Lwcp, Method::Lwcc] {
        let (ours, which, fit) = by_default(PolicySpec::new(method), &train, &proj, &test);
        assert_eq!(fit.selection.as_ref().unwrap().folds, Folds::Blocks(5));
        let (local, local_which, _) = by_default(local_default(method), &train, &proj, &test);
        println!("  {method:?} defaults (auto)  {ours:.3e}  {which}");
        println!("  {method:?} --model local    {local:.3e}  {local_which}");
        assert!(
            ours < 1e-20 && local < 1e-20,
            "{method:?}: auto {ours:.3e} ({which}), local {local:.3e} ({local_which})"
        );
    }
    // the thesis' cut-off given by hand at a narrower width drops well-determined slopes
    let pr = Some(&proj[..]);
    let narrow = FieldOptions { scale: 16.0, ..Default::default() }.fit(&train.x, 2).unwrap();
    let at = |rtol: f64| {
        let l = PolicyLearner::new(Method::Lwcp).fields(narrow.clone()).solver(Solver::Pinv { rtol });
        nupe(&Policy::LocalLinear(l.fit(&train, pr).unwrap()), &test)
    };
    let (thesis, exact) = (at(1e-3), at(1e-12));
    println!("  local s = 16 by hand: rtol 1e-3 {thesis:.3e}, rtol 1e-12 {exact:.3e}");
    // measured: 6.1e-3 and 1.4e-29
    assert!(thesis > 1e-4 && exact < 1e-20, "{thesis:.3e} {exact:.3e}");
}

/// `rbf:K` on given centres is the global RBF model on those centres and variance: the same
/// parameters as the model set up by hand, and a count that does not match, or a class that
/// places its own bases, one line each.
#[test]
fn given_centres_set_up_the_global_rbf_model() {
    let (train, _) = toolbox_limit_cycle(200, 3);
    let centres = grid(4, -1.0, 1.0);
    let spec = |model: &str, ridge| PolicySpec {
        model: Some(ModelChoice::Named(model.parse().unwrap())),
        fields: Some((centres.clone(), 0.3)),
        ridge,
        ..PolicySpec::new(Method::Lwcc)
    };
    let Policy::Parametric(fitted) = spec("rbf:16", Some(1e-6)).fit(&train, None, &|_| {}).unwrap().policy else {
        panic!("a global RBF model")
    };
    let rbf = nullspace::cluster::Rbf::new(2, centres.clone(), 0.3).unwrap();
    let by_hand: Box<dyn nullspace::policy::model_class::SetUp> =
        Box::new(nullspace::policy::global_rbf::GlobalRbfModel { q: 2, rbf, width: 1.0 });
    let direct = ParametricPolicy::fit(by_hand.into(), Method::Lwcc, 1e-6, &train, None).unwrap();
    assert_eq!(fitted.model, direct.model);
    let worst = fitted.theta.iter().zip(&direct.theta).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst == 0.0, "{worst:e}");
    let e = spec("rbf:9", None).fit(&train, None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("rbf:16") && !e.contains('\n'), "{e}");
    let e = spec("additive:8", None).fit(&train, None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("--centres") && !e.contains('\n'), "{e}");
    // rbf:K,w=W multiplies the nearest-centre variance by W
    let set_up = |s: &str| {
        let spec: ParametricSpec = s.parse().unwrap();
        let m = spec.build(&train, &Robot::lwr3(), 0).unwrap();
        (spec.to_string(), m.downcast_ref::<nullspace::policy::global_rbf::GlobalRbfModel>().unwrap().rbf.var)
    };
    let ((one, v1), (four, v4)) = (set_up("rbf:20"), set_up("rbf:20, w=4"));
    assert_eq!((one.as_str(), four.as_str()), ("rbf:20", "rbf:20,w=4"));
    assert!((v4 / v1 - 4.0).abs() < 1e-12, "{v1} {v4}");
    assert!("rbf:20,w=0".parse::<ParametricSpec>().is_err() && "rbf:20,x=2".parse::<ParametricSpec>().is_err());
}

/// Supplied features with more rows than action dimensions: `Φ_A(x) = φ(x) ⊗ I_2` with nine
/// normalised Gaussians `φ` on a 3 × 3 grid (18 rows for 2-D actions), one constraint
/// `A(x) = Λ Φ_A(x)` of one row; the automatic `S` is 1 (never above `Q − 1` = 1 nor the
/// features' rank − 1), the learnt `Ñ` exact; a given `S` of 2 or more is one line.
#[test]
fn supplied_features_with_more_rows_than_actions_keep_s_below_q() {
    use nullspace::constraint::{ConstraintSpec, PhiSpec};
    let mut g = Draw(17);
    let n = 400;
    let (t, q) = (18, 2);
    let centres = grid(3, -1.0, 1.0);
    let lambda: Vec<f64> = (0..t).map(|_| g.next()).collect();
    let (mut x, mut u, mut pi, mut nn, mut phi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let s = [g.next(), g.next()];
        let w: Vec<f64> =
            centres.chunks(2).map(|c| (-((s[0] - c[0]).powi(2) + (s[1] - c[1]).powi(2)) / 0.5).exp()).collect();
        let total: f64 = w.iter().sum();
        // Φ_A = φ ⊗ I_2: row 2k + a holds φ_k in column a (T×Q row-major)
        let mut f = vec![0.0; t * q];
        for (k, wk) in w.iter().enumerate() {
            f[(2 * k) * q] = wk / total;
            f[(2 * k + 1) * q + 1] = wk / total;
        }
        let a: Vec<f64> = (0..q).map(|c| (0..t).map(|r| lambda[r] * f[r * q + c]).sum()).collect();
        let proj = null_of(&a);
        let p = [g.next(), g.next()];
        let ui = &proj * DVector::from_column_slice(&p);
        x.extend(s);
        u.extend(ui.iter());
        pi.extend(p);
        nn.extend(proj.transpose().iter());
        phi.extend(f);
    }
    let mut d = Dataset::from_states_actions(2, q, x, u).unwrap();
    d.pi = Some(pi);
    d.n = Some(nn);
    d.phi_a = Some((t, phi));
    let spec = |dim| ConstraintSpec { phi: Some(PhiSpec::Data), dim, ..Default::default() };
    let auto = spec(None).fit(&d, None, &|| {}).unwrap();
    let group = &auto.model.groups[0];
    let npoe = auto.model.errors(&d).unwrap().npoe;
    println!(
        "supplied Φ_A (T = 18, Q = 2): automatic S = {}, feature rank {:?}, NPOE {npoe:.3e}",
        group.dim, group.feature_rank
    );
    assert_eq!(group.dim, 1);
    assert!(npoe < 1e-20, "{npoe:e}");
    for s in [2, 4] {
        let e = spec(Some(s)).fit(&d, None, &|| {}).unwrap_err().to_string();
        println!("  S = {s} given: {e}");
        assert!(e.contains("S must be below 2") && !e.contains('\n'), "{e}");
    }
}
