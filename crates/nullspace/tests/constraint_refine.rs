//! Refinement on the projection error and `rbf:auto`'s model selection on curved constraints
//! with known truth (a sphere, a cylinder, a tilted plane; points in 3-D moving on the surface,
//! `u = N(x)π(x)` plus observation noise): held-out NPOE against the noise floor, the NPOE of
//! the true projection on the same samples (3 000 training samples, as the recordings of issue 12).

#[path = "common/surfaces.rs"]
mod surfaces;

use nullspace::constraint::{
    ConstraintEstimator, ConstraintModel, ConstraintOptions, PhiSpec, RbfFeatures, RefineOptions, StateDependent,
};
use nullspace::data::Dataset;
use surfaces::{npoe, surface_data, Surface, SURFACES};

fn fit(train: &Dataset, refine: bool, seed: u64) -> ConstraintModel {
    let mut o =
        ConstraintOptions::with_phi(PhiSpec::Rbf(RbfFeatures::Auto)).refine(refine.then(RefineOptions::default));
    o.rbf.seed = seed;
    StateDependent::new(o).fit(train).unwrap()
}

#[test]
fn refined_rbf_auto_reaches_the_noise_floor() {
    for surface in SURFACES {
        for nu in [0.0, 0.05, 0.1, 0.2] {
            let train = surface_data(surface, 3000, nu, 1);
            let test = surface_data(surface, 1000, nu, 2);
            let t0 = std::time::Instant::now();
            let plain = fit(&train, false, 0);
            let t1 = t0.elapsed().as_secs_f64();
            let refined = fit(&train, true, 0);
            let t2 = t0.elapsed().as_secs_f64() - t1;
            let (e_cf, floor) = npoe(&plain, &test);
            let (e_ref, _) = npoe(&refined, &test);
            let g = &refined.groups[0];
            let sel = g.selection.as_ref().unwrap();
            // Seed robustness: k-means seeds 1–4 beside seed 0.
            let mut by_seed = vec![e_ref];
            for seed in (1..5).filter(|_| nu > 0.0) {
                by_seed.push(npoe(&fit(&train, true, seed), &test).0);
            }
            let (lo, hi) = by_seed.iter().fold((f64::INFINITY, 0f64), |(a, b), &v| (a.min(v), b.max(v)));
            eprintln!(
                "{surface:?} nu={nu}: floor {floor:.4e}  closed form {e_cf:.4e} ({}; {t1:.2} s)  refined {e_ref:.4e} ({}; {t2:.2} s) {:?}; seeds 0-4: {lo:.4e} – {hi:.4e}",
                plain.groups[0].selection.as_ref().map(|s| s.candidates[s.chosen].name()).unwrap_or_default(),
                sel.candidates[sel.chosen].name(),
                g.objectives
            );
            // Seed robustness (issue 12): under 20 % on every noisy case (noise-free, the
            // errors are at 1e-7 and below, where relative spreads mean nothing).
            if nu > 0.0 {
                assert!(hi <= 1.2 * lo, "{surface:?} {nu}: test NPOE over seeds {by_seed:?} varies by more than 20 %");
            }
            assert!(e_ref <= e_cf * (1.0 + 1e-9) + 1e-12, "{surface:?} {nu}: refined {e_ref} above closed form {e_cf}");
            if nu > 0.0 {
                assert!(e_ref <= 1.1 * floor, "{surface:?} {nu}: refined {e_ref} not within 10 % of the floor {floor}");
            } else {
                assert!(e_ref < 1e-3, "{surface:?} noise-free: {e_ref}");
            }
            if matches!(surface, Surface::TiltedPlane) {
                assert_eq!(
                    g.phi,
                    PhiSpec::Identity,
                    "the plane is a constant constraint, chosen {}",
                    sel.candidates[sel.chosen].name()
                );
            }
        }
    }
}
