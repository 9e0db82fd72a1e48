//! Jacobian features whose rows are zero over the data (a planar arm's geometric Jacobian has
//! three), and full ones (the 6-joint UR5, the 7-joint LWR-III): the learnt `Ñ` against the true
//! `N`, a `S` above the features' rank refused with one line naming it, and the one projection
//! path (`errors`, `projections`, `projection`) giving one NPOE.

use nalgebra::{DMatrix, DVector};
use nullspace::constraint::{ConstraintSpec, PhiSpec};
use nullspace::linalg::null_space_projection;
use nullspace::metrics::projection::projection_errors;
use nullspace::robot::Robot;
use nullspace::Dataset;

/// A planar three-joint arm (standard DH, every `alpha` 0): its geometric Jacobian's rows z,
/// ω_x and ω_y are zero at every pose.
const PLANAR3: &str = r#"
name = "planar3"
[[joint]]
d = 0.0
a = 0.5
alpha = 0.0
limit_deg = 170
[[joint]]
d = 0.0
a = 0.4
alpha = 0.0
limit_deg = 170
[[joint]]
d = 0.0
a = 0.3
alpha = 0.0
limit_deg = 170
"#;

/// Uniform numbers in [-1, 1) from a fixed linear congruential stream.
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `n` samples at random poses of `robot` (states = joint angles) under the task-space constraint
/// `Λ J(q)` (`Λ` S×6), actions `u = N(q) π` for random `π`; the true `N` and `π` are kept.
fn constrained(robot: &Robot, lambda: &DMatrix<f64>, n: usize, seed: u64) -> Dataset {
    let q = robot.dof();
    let mut r = Stream(seed);
    let (mut x, mut u, mut pi, mut nn) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let qs: Vec<f64> = (0..q).map(|_| 1.2 * r.next()).collect();
        let a = lambda * robot.jacobian(&qs);
        let proj = null_space_projection(&a);
        let p = DVector::from_fn(q, |_, _| r.next());
        let ui = &proj * &p;
        x.extend(&qs);
        u.extend(ui.iter());
        pi.extend(p.iter());
        nn.extend((0..q).flat_map(|i| (0..q).map(move |j| (i, j))).map(|(i, j)| proj[(i, j)]));
    }
    let mut d = Dataset::from_states_actions(q, q, x, u).unwrap();
    d.pi = Some(pi);
    d.n = Some(nn);
    d
}

/// Largest ‖Ñ − N‖ over the samples.
fn worst(model: &nullspace::constraint::ConstraintModel, d: &Dataset) -> f64 {
    let learnt = model.projections(d).unwrap();
    (0..d.len()).map(|i| (&learnt[i] - d.projection(i).unwrap()).norm()).fold(0.0, f64::max)
}

/// NPOE through `errors` (no Q×Q matrix), through `projections` and through `projection` one
/// state at a time agree to 1e-9 relative (or to rounding, 1e-20, where the NPOE is rounding);
/// returns it.
fn one_npoe(model: &nullspace::constraint::ConstraintModel, d: &Dataset) -> f64 {
    let a = model.errors(d).unwrap().npoe;
    let b = projection_errors(d, &model.projections(d).unwrap()).unwrap().npoe;
    let one: Vec<DMatrix<f64>> = (0..d.len()).map(|i| model.projection(0, d.x(i), None).unwrap()).collect();
    let c = projection_errors(d, &one).unwrap().npoe;
    let tol = 1e-9 * a.abs().max(b.abs()) + 1e-20;
    assert!((a - b).abs() <= tol && (a - c).abs() <= tol, "{a} {b} {c}");
    a
}

fn jacobian_spec(robot: &Robot, dim: Option<usize>) -> ConstraintSpec {
    ConstraintSpec { phi: Some(PhiSpec::Jacobian), robot: Some(robot.clone()), dim, ..Default::default() }
}

#[test]
fn a_planar_arm_learns_its_constraint_in_the_rows_its_jacobian_has() {
    let robot = Robot::from_toml_str(PLANAR3).unwrap();
    // x + 0.5 y of the tool held: a 1-D constraint in the plane
    let mut lambda = DMatrix::zeros(1, 6);
    lambda[(0, 0)] = 1.0;
    lambda[(0, 1)] = 0.5;
    let d = constrained(&robot, &lambda, 200, 7);
    let fit = jacobian_spec(&robot, Some(1)).fit(&d, None, &|| {}).unwrap();
    let g = &fit.model.groups[0];
    assert_eq!(g.feature_rank, Some(3), "three of the six rows are zero");
    assert!(g.feature_note().unwrap().contains("3 of the T = 6 rows"), "{:?}", g.feature_note());
    assert!(worst(&fit.model, &d) < 1e-8, "{}", worst(&fit.model, &d));
    one_npoe(&fit.model, &d);
    // on data of another constraint (y held) the NPOE is large, and still one number
    let mut other = DMatrix::zeros(1, 6);
    other[(0, 1)] = 1.0;
    assert!(one_npoe(&fit.model, &constrained(&robot, &other, 100, 3)) > 1e-3);
    // S chosen from the spectrum: never above the rank − 1 nor Q − 1
    let auto = jacobian_spec(&robot, None).fit(&d, None, &|| {}).unwrap();
    assert_eq!(auto.model.groups[0].dim, 1);
    assert!(worst(&auto.model, &d) < 1e-8);
    one_npoe(&auto.model, &d);
    // S = 3 constrains every row the data reach: refused, naming the rank
    let e = jacobian_spec(&robot, Some(3)).fit(&d, None, &|| {}).unwrap_err().to_string();
    assert!(e.contains("rank 3") && e.contains("S must be below 3") && !e.contains('\n'), "{e}");
}

#[test]
fn six_and_seven_joint_arms_learn_the_true_projection() {
    for (robot, s) in [(Robot::preset("ur5").unwrap(), 2), (Robot::lwr3(), 3)] {
        let mut r = Stream(11);
        let lambda = DMatrix::from_fn(s, 6, |_, _| r.next());
        let d = constrained(&robot, &lambda, 300, 5);
        for dim in [Some(s), None] {
            let fit = jacobian_spec(&robot, dim).fit(&d, None, &|| {}).unwrap();
            let g = &fit.model.groups[0];
            assert_eq!((g.dim, g.feature_rank), (s, None), "{}", robot.name);
            assert!(worst(&fit.model, &d) < 1e-8, "{}: {}", robot.name, worst(&fit.model, &d));
            one_npoe(&fit.model, &d);
            let other = DMatrix::from_fn(s, 6, |_, _| r.next());
            assert!(one_npoe(&fit.model, &constrained(&robot, &other, 100, 3)) > 1e-3);
        }
    }
}
