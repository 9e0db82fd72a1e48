//! Curved constraints with known truth for the refinement and selection checks (a sphere cap, a
//! cylinder, a tilted plane; points in 3-D moving on the surface, `u = N(x)π(x)` plus observation
//! noise), shared by `tests/constraint_refine.rs`, `tests/constraint_rbf.rs` (its samples) and
//! `examples/refine_probe.rs`.

use nalgebra::{DMatrix, Vector3};
use nullspace::constraint::ConstraintModel;
use nullspace::data::Dataset;
use nullspace::metrics::projection::projection_errors;
use rand::Rng;
use rand_distr::StandardNormal;

/// A surface with its normal.
#[derive(Clone, Copy, Debug)]
pub enum Surface {
    Sphere,
    Cylinder,
    TiltedPlane,
}

impl Surface {
    /// A point of the surface from two uniform numbers and its unit normal.
    pub fn sample(&self, a: f64, b: f64) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Surface::Sphere => {
                let th = a.sqrt() * 70f64.to_radians();
                let p = Vector3::new(
                    th.sin() * (b * std::f64::consts::TAU).cos(),
                    th.sin() * (b * std::f64::consts::TAU).sin(),
                    th.cos(),
                );
                (p, p)
            }
            Surface::Cylinder => {
                let phi = (a - 0.5) * 3.0;
                let p = Vector3::new(phi.cos(), phi.sin(), b - 0.5);
                (p, Vector3::new(phi.cos(), phi.sin(), 0.0))
            }
            Surface::TiltedPlane => {
                let n = Vector3::new(0.3, -0.2, 1.0).normalize();
                let e1 = Vector3::new(1.0, 0.0, -0.3).normalize();
                let e2 = n.cross(&e1);
                (e1 * (a - 0.5) + e2 * (b - 0.5), n)
            }
        }
    }
}

/// Samples built point by point on a surface with known truth: `x` the point, `π` a smooth field
/// plus noise, `u = Nπ` plus observation noise of level `nu` (docs/methods.md §2.4), and the true
/// `Pi` and `N`.
#[derive(Default)]
pub struct Samples {
    x: Vec<f64>,
    u: Vec<f64>,
    pi: Vec<f64>,
    nn: Vec<f64>,
}

impl Samples {
    /// Adds the sample at point `p` with unit normal `normal` (so `N = I − n nᵀ`).
    pub fn push(&mut self, rng: &mut impl Rng, p: &Vector3<f64>, normal: &Vector3<f64>, nu: f64) {
        let n_true = DMatrix::<f64>::identity(3, 3)
            - DMatrix::from_column_slice(3, 1, normal.as_slice()) * DMatrix::from_row_slice(1, 3, normal.as_slice());
        let pol =
            DMatrix::from_fn(3, 1, |i, _| (2.0 * p[(i + 1) % 3]).sin() + 0.5 * rng.sample::<f64, _>(StandardNormal));
        let clean = &n_true * &pol;
        let e = DMatrix::from_fn(3, 1, |_, _| rng.sample::<f64, _>(StandardNormal)) * (nu * clean.norm() / 3f64.sqrt());
        self.x.extend(p.iter());
        self.u.extend((clean + e).iter());
        self.pi.extend(pol.iter());
        self.nn.extend(n_true.transpose().iter());
    }

    /// The samples as a Dataset with `Pi` and `N`.
    pub fn dataset(self) -> Dataset {
        let mut d = Dataset::from_states_actions(3, 3, self.x, self.u).unwrap();
        d.pi = Some(self.pi);
        d.n = Some(self.nn);
        d
    }
}

/// `n` samples on `surface`, observation noise of level `nu` (docs/methods.md §2.4).
pub fn surface_data(surface: Surface, n: usize, nu: f64, seed: u64) -> Dataset {
    let mut rng = nullspace::rng::stream(seed, &[7]);
    let mut samples = Samples::default();
    for _ in 0..n {
        let (p, normal) = surface.sample(rng.random::<f64>(), rng.random::<f64>());
        samples.push(&mut rng, &p, &normal, nu);
    }
    samples.dataset()
}

/// Held-out NPOE of `model` and of the true projection (the noise floor) on `test`.
pub fn npoe(model: &ConstraintModel, test: &Dataset) -> (f64, f64) {
    let learnt = projection_errors(test, &model.projections(test).unwrap()).unwrap().npoe;
    let truth: Vec<DMatrix<f64>> = (0..test.len()).map(|i| test.projection(i).unwrap()).collect();
    (learnt, projection_errors(test, &truth).unwrap().npoe)
}

/// The surfaces the checks run on.
pub const SURFACES: [Surface; 3] = [Surface::Sphere, Surface::Cylinder, Surface::TiltedPlane];
