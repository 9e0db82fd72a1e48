//! The wiping rollout (thesis §3.2, docs/methods.md §2.2–2.4) reaches its surface and wipes along it.

use nalgebra::Vector3;
use nullspace::robot::Robot;
use nullspace::sim::recipe::{random_surface, Q0};
use nullspace::sim::{Kinematics, Rollout, RolloutLabels, SurfaceConstraint, Wiping};

#[test]
fn wiping_from_q0_reaches_its_surface_and_keeps_wiping_along_it() {
    let robot = Robot::lwr3();
    let policy = Wiping::default();
    let mut reached = 0;
    let mut report = Vec::new();
    for k in 0..8 {
        let surface: SurfaceConstraint = random_surface(11, k);
        let d = Rollout::new(&robot, &policy, &surface)
            .steps(150)
            .run(&Q0, RolloutLabels::default(), &mut nullspace::rng::stream(0, &[]))
            .unwrap();
        let n = surface.n();
        let mut first_ok = None;
        let mut stays = true;
        let mut along = Vec::new();
        for s in 0..d.len() {
            let kin = Kinematics::at(&robot, &d.x(s)[..7]);
            let [dist, ax, ay] = surface.residual(&kin);
            let ok = dist.abs() < 1e-3 && ax.abs() < 1e-3 && ay.abs() < 1e-3;
            match first_ok {
                None if ok => first_ok = Some(s),
                Some(_) if !ok => stays = false,
                _ => {}
            }
            if first_ok.is_some() {
                along.push(kin.frames.pose.translation);
            }
        }
        // "Keeps moving along the surface": after contact the tool keeps travelling (at least 5 cm
        // over the remaining ~90 steps, i.e. it is not stuck) with every step inside the plane.
        let travelled: f64 = along.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let off_plane: f64 = along.windows(2).map(|w| n.dot(&(w[1] - w[0])).abs()).fold(0.0, f64::max);
        report.push(format!("constraint {k}: contact at step {first_ok:?}, stays {stays}, travelled {travelled:.3} m, max off-plane step {off_plane:.1e}"));
        if matches!(first_ok, Some(s) if s <= 100) && stays && travelled > 0.05 && off_plane < 1e-3 {
            reached += 1;
        }
    }
    assert!(reached >= 7, "only {reached} of 8 constraints met:\n{}", report.join("\n"));
}

#[test]
fn the_wiping_motion_circles_the_target() {
    // Once on the surface the tool circles about the wiping target: its distance to p_s settles
    // and its direction around p_s keeps turning.
    let robot = Robot::lwr3();
    let policy = Wiping::default();
    let surface = SurfaceConstraint::tilted(0.1, -0.15, [0.05, 0.1]);
    let d = Rollout::new(&robot, &policy, &surface)
        .steps(400)
        .run(&Q0, RolloutLabels::default(), &mut nullspace::rng::stream(0, &[]))
        .unwrap();
    let ps = surface.target();
    let n = surface.n();
    let e1 = n.cross(&Vector3::x()).normalize();
    let e2 = n.cross(&e1);
    let mut angle = 0.0;
    let mut prev: Option<f64> = None;
    for s in 200..d.len() {
        let t = robot.fk(&d.x(s)[..7]).translation - ps;
        let a = t.dot(&e2).atan2(t.dot(&e1));
        if let Some(p) = prev {
            let mut da = a - p;
            if da > std::f64::consts::PI {
                da -= 2.0 * std::f64::consts::PI;
            }
            if da < -std::f64::consts::PI {
                da += 2.0 * std::f64::consts::PI;
            }
            angle += da;
        }
        prev = Some(a);
    }
    // 200 steps of 0.05 s at ω = 2π/3 rad/s is 10 s, 3.3 turns of the unconstrained circle; the
    // projection onto the surface and the joint terms (3.5–3.7) slow the constrained circle
    // down, but it must keep turning one way: more than one full turn.
    assert!(angle.abs() > 2.0 * std::f64::consts::PI, "turned by {angle} rad");
}
