//! RBF features for a state-dependent constraint without a Jacobian (docs/methods.md §3.1): points moving on
//! a curved surface in 3-D, velocities tangent to it. The true projection is known in closed form
//! (`N(x) = I − n(x) n(x)ᵀ`), so held-out NPOE and NPPE are checked against it.

use nalgebra::Vector3;
use nullspace::constraint::{
    ConstraintEstimator, ConstraintOptions, GroupEstimate, PhiSpec, RbfFeatures, StateDependent,
};
use nullspace::data::Dataset;
use nullspace::metrics::projection::projection_errors;
use rand::Rng;

#[path = "common/surfaces.rs"]
#[allow(dead_code)]
mod common;

/// Surface normal of the sphere cap (radius 1, polar angle ≤ 60°) or the paraboloid `z = x² + y²`.
#[derive(Clone, Copy)]
enum Surface {
    SphereCap,
    Paraboloid,
}

impl Surface {
    fn point(&self, a: f64, b: f64) -> Vector3<f64> {
        match self {
            // a ∈ [0,1] → polar angle up to 60°, b → azimuth
            Surface::SphereCap => {
                let th = (a.sqrt()) * 60f64.to_radians();
                Vector3::new(th.sin() * b.cos(), th.sin() * b.sin(), th.cos())
            }
            Surface::Paraboloid => {
                let r = a.sqrt() * 0.8;
                let (x, y) = (r * b.cos(), r * b.sin());
                Vector3::new(x, y, x * x + y * y)
            }
        }
    }
    fn normal(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Surface::SphereCap => p.normalize(),
            Surface::Paraboloid => Vector3::new(-2.0 * p.x, -2.0 * p.y, 1.0).normalize(),
        }
    }
}

/// `n` samples on `surface`: `x` a surface point, `π` a random smooth-plus-random field,
/// `u = N π` (+ observation noise of level `nu`).
fn surface_data(surface: Surface, n: usize, nu: f64, seed: u64) -> Dataset {
    let mut rng = nullspace::rng::stream(seed, &[]);
    let mut samples = common::Samples::default();
    for _ in 0..n {
        let p = surface.point(rng.random::<f64>(), rng.random::<f64>() * std::f64::consts::TAU);
        samples.push(&mut rng, &p, &surface.normal(&p), nu);
    }
    samples.dataset()
}

fn held_out_errors(surface: Surface, nu: f64, phi: PhiSpec) -> (f64, f64, usize) {
    let train = surface_data(surface, 2000, nu, 1);
    let test = surface_data(surface, 1000, nu, 2);
    let model = StateDependent::new(ConstraintOptions::with_phi(phi)).fit(&train).unwrap();
    let g = &model.groups[0];
    let GroupEstimate::Rbf { rbf, ridge } = &g.estimate else { panic!("an RBF group") };
    let e = projection_errors(&test, &model.projections(&test).unwrap()).unwrap();
    eprintln!(
        "{:?} nu={nu}: K={} ridge={:?} S={} spectrum {:?}: NPOE {:.3e} NPPE {:.3e}",
        phi_name(&g.phi),
        rbf.len(),
        ridge,
        g.dim,
        g.dim_spectrum,
        e.npoe,
        e.nppe.unwrap()
    );
    (e.npoe, e.nppe.unwrap(), g.dim)
}

fn phi_name(p: &nullspace::constraint::PhiSpec) -> String {
    p.to_string()
}

#[test]
fn rbf_auto_learns_a_sphere_cap_and_a_paraboloid() {
    for surface in [Surface::SphereCap, Surface::Paraboloid] {
        let (npoe, _, s) = held_out_errors(surface, 0.0, PhiSpec::Rbf(RbfFeatures::Auto));
        assert_eq!(s, 1, "one constraint: the surface normal");
        assert!(npoe < 1e-3, "noise-free held-out NPOE {npoe}");
        let (npoe, _, s) = held_out_errors(surface, 0.05, PhiSpec::Rbf(RbfFeatures::Auto));
        assert_eq!(s, 1);
        assert!(npoe < 1e-2, "5% observation noise: held-out NPOE {npoe}");
    }
}

#[test]
fn a_single_feature_cannot_follow_the_curvature() {
    // K = 1 is the state-independent estimate: a plane cannot fit a sphere cap, which shows the
    // held-out check above has teeth.
    let (npoe, _, _) = held_out_errors(Surface::SphereCap, 0.0, PhiSpec::Rbf(RbfFeatures::Fixed(1)));
    assert!(npoe > 1e-2, "state-independent NPOE {npoe}");
}
