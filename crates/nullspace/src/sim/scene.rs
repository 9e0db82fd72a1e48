//! Wiping scenes as data (docs/robots.md): where an arm starts and where its wiping surfaces lie.
//!
//! A scene holds the ready pose `q0` (the start of table-3.2 and the centre of the ready start
//! draws), the origin of the surfaces' nominal frame, given in the base frame or relative to the
//! tool at `q0`, the random surfaces' largest tilt and the half-width of the square their wiping
//! centres are drawn from, and the wiping radius. The LWR-III's scene is the thesis' (§3.5.3); the
//! Panda has one of its own; any other arm of six or more joints gets a derived one
//! ([`Scene::derived`]).

use super::closed_loop::{path_metrics, ClosedLoop};
use super::constraint::SurfaceConstraint;
use super::policy::Wiping;
use super::DT;
use crate::error::{Error, Result};
use crate::rng::stream;
use crate::robot::Robot;
use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Stream tag of a derived scene's candidate ready poses: `stream(0, [SCENE, k])`.
const TAG_SCENE: u64 = 4;
/// Candidate ready poses a derived scene draws.
const CANDIDATES: usize = 512;
/// The best-conditioned candidates a derived scene tries in closed loop.
pub const TRIED: usize = 8;
/// Heights of a derived scene's nominal surface below the tool at the ready pose, m, for an arm
/// of the LWR-III's reach (scaled by the ratio of the reaches).
pub const DROPS: [f64; 3] = [0.05, 0.15, 0.25];
/// Random surfaces each derived-scene candidate is tried under.
pub const TRIAL_SURFACES: usize = 6;
/// Seed of those surfaces.
const TRIAL_SEED: u64 = 0x5CE4E;

/// A wiping scene (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The ready pose `q0`, one angle per joint (rad).
    pub start: Vec<f64>,
    /// Origin `o` of the surfaces' nominal frame in the base frame (m).
    pub origin: [f64; 3],
    /// Largest tilt of a random surface about the base `x` and `y` axes (degrees).
    pub max_tilt_deg: f64,
    /// Half-width of the square the wiping centre `(c_x, c_y)` is drawn from (m).
    pub centre_range: f64,
    /// Wiping radius `r` (m).
    pub radius: f64,
}

const KEYS: &[&str] =
    &["start", "start_deg", "surface_origin", "surface_from_tool", "max_tilt_deg", "centre_range", "radius"];

impl Scene {
    /// The thesis' scene of the LWR-III: `q0 = (0, 0, 0, π/2, 0, −π/2, 0)`, surfaces through
    /// `(0.40, 0, 0.20)` m tilted up to 20°, centres within ±0.3 m, radius 0.1 m.
    pub fn lwr3() -> Scene {
        Scene::from_toml_str(include_str!("../../presets/lwr3.scene.toml"), &Robot::lwr3(), "lwr3.scene.toml")
            .expect("the LWR-III scene parses")
    }

    /// The default scene of `robot`: the LWR-III's for the LWR-III (from any of its files), the
    /// Panda preset's for the Panda, else [`Scene::derived`].
    pub fn for_robot(robot: &Robot) -> Result<Scene> {
        if robot.same_arm(&Robot::lwr3()) {
            return Ok(Scene::lwr3());
        }
        let panda = Robot::preset("panda")?;
        if robot.same_arm(&panda) {
            return Scene::from_toml_str(include_str!("../../presets/panda.scene.toml"), robot, "panda.scene.toml");
        }
        Scene::derived(robot)
    }

    /// A reachable scene for any arm of six or more joints, the thesis' scene carried over and
    /// checked in closed loop. Ready-pose candidates are the mid-range pose and 512 fixed draws
    /// within half each joint's range around it whose tool `z` axis is within 25° of vertical
    /// and whose tool is in front of the base (at least a quarter of the reach from its vertical
    /// axis); the [`TRIED`] best-conditioned of them (largest smallest singular value of the 6×Q
    /// Jacobian) are each tried with the surfaces' nominal plane [`DROPS`] below the tool (scaled
    /// by the ratio of the arm's reach to the LWR-III's, as are the centre range and the radius):
    /// the true wiping policy is driven from the candidate under [`TRIAL_SURFACES`] random
    /// surfaces of the scene, and the candidate under which it wipes most of them (on the
    /// surface, circling at the radius, at least a quarter turn in the wiping phase) is chosen,
    /// the one closest to the radius on ties. (The wiping policy's joint terms are the thesis'
    /// for a 7-joint arm; on 6-joint arms it wipes fewer surfaces: docs/robots.md.)
    pub fn derived(robot: &Robot) -> Result<Scene> {
        use rayon::prelude::*;
        if robot.dof() < 6 {
            return Err(Error::Invalid(format!(
                "a wiping scene needs an arm of at least 6 joints to hold the tool on a tilted surface; robot '{}' has {}",
                robot.name,
                robot.dof()
            )));
        }
        let lwr = Scene::lwr3();
        let (lwr_reach, _) = reach_and_ranked(&Robot::lwr3())?;
        let (reach, ranked) = reach_and_ranked(robot)?;
        if ranked.is_empty() {
            return Err(Error::Invalid(format!(
                "no pose of robot '{}' among {CANDIDATES} tried holds its tool vertical in front of the base; \
                 give a scene file (--scene)",
                robot.name
            )));
        }
        let scale = reach / lwr_reach;
        let mut scenes: Vec<Scene> = ranked
            .into_iter()
            .take(TRIED)
            .flat_map(|start| {
                let tool = robot.fk(&start).translation;
                DROPS.iter().map(move |&d| Scene {
                    start: start.clone(),
                    origin: [tool.x, tool.y, tool.z - d * scale],
                    max_tilt_deg: lwr.max_tilt_deg,
                    centre_range: lwr.centre_range * scale,
                    radius: lwr.radius * scale,
                })
            })
            .collect();
        let scores: Vec<(usize, f64)> = scenes.par_iter().map(|s| s.trial(robot)).collect();
        let best = (0..scenes.len())
            .max_by(|&a, &b| scores[a].0.cmp(&scores[b].0).then(scores[b].1.total_cmp(&scores[a].1)).then(b.cmp(&a)))
            .expect("at least one candidate");
        Ok(scenes.swap_remove(best))
    }

    /// How the true wiping policy does in this scene: under how many of [`TRIAL_SURFACES`] random
    /// surfaces it wipes from the ready pose, and its mean relative radius error over them.
    fn trial(&self, robot: &Robot) -> (usize, f64) {
        let policy = self.wiping();
        let (mut wipes, mut err) = (0, 0.0);
        for k in 0..TRIAL_SURFACES {
            let surface = self.random_surface(TRIAL_SEED, k);
            let cl = ClosedLoop { robot, surface: &surface, truth: &policy, radius: self.radius, steps: 150, dt: DT };
            match cl.drive(&policy, &self.start) {
                Ok(path) => {
                    let m = path_metrics(&path, &path, self.radius);
                    let e = (m.radius_mm - self.radius * 1e3).abs() / (self.radius * 1e3);
                    wipes += usize::from(m.wipes && m.turns.abs() >= 0.25);
                    err += if e.is_finite() { e } else { 1.0 };
                }
                Err(_) => err += 1.0,
            }
        }
        (wipes, err / TRIAL_SURFACES as f64)
    }

    /// Reads a scene file (TOML, docs/robots.md) for `robot`; `src` names it in errors.
    pub fn from_toml_str(text: &str, robot: &Robot, src: &str) -> Result<Scene> {
        let bad = |why: String| Error::parse(src, None, why);
        let t: toml::Table = text.parse().map_err(|e: toml::de::Error| bad(one_line(&e.to_string())))?;
        if let Some(k) = t.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(bad(format!("unknown key '{k}' (valid: {})", KEYS.join(", "))));
        }
        let numbers = |key: &str| -> Result<Option<Vec<f64>>> {
            let Some(v) = t.get(key) else { return Ok(None) };
            let arr = v.as_array().ok_or_else(|| bad(format!("'{key}' must be an array of numbers")))?;
            if arr.len() > crate::robot::MAX_JOINTS {
                return Err(bad(format!("'{key}' has {} entries", arr.len())));
            }
            let xs: Option<Vec<f64>> =
                arr.iter().map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64))).collect();
            let xs = xs.filter(|xs| xs.iter().all(|x| x.is_finite()));
            xs.map(Some).ok_or_else(|| bad(format!("'{key}' must hold finite numbers")))
        };
        let number = |key: &str| -> Result<f64> {
            let v = t.get(key).ok_or_else(|| bad(format!("missing key '{key}'")))?;
            let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
            x.filter(|x| x.is_finite() && *x > 0.0).ok_or_else(|| bad(format!("'{key}' must be a positive number")))
        };
        let start = match (numbers("start")?, numbers("start_deg")?) {
            (Some(q), None) => q,
            (None, Some(q)) => q.iter().map(|x| x.to_radians()).collect(),
            (None, None) => return Err(bad("missing key 'start' (or 'start_deg', degrees)".into())),
            (Some(_), Some(_)) => return Err(bad("give 'start' or 'start_deg', not both".into())),
        };
        robot.check_q(&start).map_err(|e| bad(format!("start: {e}")))?;
        if let Some(k) = robot.joints.iter().zip(&start).position(|(j, &q)| q < j.lower || q > j.upper) {
            return Err(bad(format!("start: joint {} ({}) is outside its limits", k + 1, robot.joint_names()[k])));
        }
        let three = |key: &str| -> Result<Option<[f64; 3]>> {
            match numbers(key)? {
                Some(v) => <[f64; 3]>::try_from(v).map(Some).map_err(|_| bad(format!("'{key}' must have 3 entries"))),
                None => Ok(None),
            }
        };
        let origin = match (three("surface_origin")?, three("surface_from_tool")?) {
            (Some(o), None) => o,
            (None, Some(d)) => (robot.fk(&start).translation + Vector3::from(d)).into(),
            (None, None) => return Err(bad("missing key 'surface_origin' (or 'surface_from_tool')".into())),
            (Some(_), Some(_)) => return Err(bad("give 'surface_origin' or 'surface_from_tool', not both".into())),
        };
        let scene = Scene {
            start,
            origin,
            max_tilt_deg: number("max_tilt_deg")?,
            centre_range: number("centre_range")?,
            radius: number("radius")?,
        };
        if scene.max_tilt_deg >= 90.0 {
            return Err(bad(format!("max_tilt_deg must be below 90, got {}", scene.max_tilt_deg)));
        }
        Ok(scene)
    }

    /// Reads a scene file for `robot`.
    pub fn from_toml_file(path: &std::path::Path, robot: &Robot) -> Result<Scene> {
        let text = crate::data::read_text(path, "a scene TOML file")?;
        Scene::from_toml_str(&text, robot, &path.display().to_string())
    }

    /// The `index`-th random surface of wiping data simulated with `seed` in this scene.
    pub fn random_surface(&self, seed: u64, index: usize) -> SurfaceConstraint {
        let mut rng = stream(seed, &[super::recipe::TAG_SURFACE, index as u64]);
        SurfaceConstraint::random_in(&mut rng, self.origin, self.max_tilt_deg, self.centre_range)
    }

    /// The surface tilted by `alpha` about `x` then `beta` about `y` through this scene's origin,
    /// with the wiping centre `centre` (m, in the nominal frame).
    pub fn tilted(&self, alpha: f64, beta: f64, centre: [f64; 2]) -> SurfaceConstraint {
        SurfaceConstraint::tilted_at(self.origin, alpha, beta, centre)
    }

    /// The thesis' wiping policy in this scene: its radius and origin, and joint terms pulling
    /// towards the ready pose (the LWR-III's `q0` has zeros there, the thesis' (3.5)–(3.7)).
    pub fn wiping(&self) -> Wiping {
        let n = self.start.len();
        Wiping {
            radius: self.radius,
            origin: self.origin,
            rest: [self.start[0], self.start[2.min(n - 1)], self.start[n - 1]],
            ..Wiping::default()
        }
    }
}

/// The largest tool distance from the base over the candidate poses, and the candidates whose
/// tool is vertical and in front of the base, best-conditioned first.
fn reach_and_ranked(robot: &Robot) -> Result<(f64, Vec<Vec<f64>>)> {
    let mid: Vec<f64> = robot.joints.iter().map(|j| j.centre()).collect();
    let mut rng = stream(0, &[TAG_SCENE]);
    let candidates = std::iter::once(mid.clone())
        .chain((0..CANDIDATES).map(|_| {
            robot.joints.iter().map(|j| j.centre() + rng.random_range(-0.5..=0.5) * j.half_range()).collect()
        }));
    let (mut reach, mut scored) = (0.0f64, Vec::new());
    for q in candidates {
        let f = robot.frames(&q);
        let t = f.pose.translation;
        reach = reach.max(t.norm());
        let sigma = crate::linalg::singular_values(&f.jacobian()).map_or(f64::NAN, |s| s.min());
        scored.push((q, t, f.pose.z_axis().z.abs(), sigma));
    }
    if !(reach.is_finite() && reach > 0.0) {
        return Err(Error::Invalid(format!("robot '{}' does not move its tool away from the base", robot.name)));
    }
    let vertical = 25f64.to_radians().cos();
    let mut kept: Vec<(Vec<f64>, f64)> = scored
        .into_iter()
        .filter(|(_, t, z, s)| *z >= vertical && t.xy().norm() >= reach / 4.0 && s.is_finite())
        .map(|(q, _, _, s)| (q, s))
        .collect();
    kept.sort_by(|a, b| b.1.total_cmp(&a.1));
    Ok((reach, kept.into_iter().map(|(q, _)| q).collect()))
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::recipe::Q0;

    #[test]
    fn the_lwr_scene_is_the_thesis_constants() {
        let s = Scene::lwr3();
        assert_eq!(s.start, Q0.to_vec());
        assert_eq!(s.origin, crate::sim::constraint::SURFACE_ORIGIN);
        assert_eq!(s.wiping(), Wiping::default());
        assert_eq!(s.random_surface(7, 3), crate::sim::recipe::random_surface(7, 3));
        assert_eq!(Scene::for_robot(&Robot::preset("lwr3").unwrap()).unwrap(), s);
    }

    #[test]
    fn a_derived_scene_is_one_the_true_policy_wipes_in() {
        // the LWR-III's kinematics given no scene of its own: the derived scene's ready pose and
        // surfaces are ones the true policy wipes under, on surfaces other than those it was
        // chosen on (another seed)
        let lwr = Robot::lwr3();
        let fresh = 10;
        let wiped = |scene: &Scene| {
            let policy = scene.wiping();
            (0..fresh)
                .filter(|&k| {
                    let surface = scene.random_surface(1, k);
                    let cl = ClosedLoop {
                        robot: &lwr,
                        surface: &surface,
                        truth: &policy,
                        radius: scene.radius,
                        steps: 150,
                        dt: DT,
                    };
                    let path = cl.drive(&policy, &scene.start).unwrap();
                    let m = path_metrics(&path, &path, scene.radius);
                    m.wipes && m.turns.abs() >= 0.25
                })
                .count()
        };
        let scene = Scene::derived(&lwr).unwrap();
        lwr.check_q(&scene.start).unwrap();
        let (derived, thesis) = (wiped(&scene), wiped(&Scene::lwr3()));
        eprintln!("the true policy wipes {derived} of {fresh} fresh surfaces in the derived LWR-III scene, {thesis} in the thesis'");
        assert!(derived >= 6 && derived + 2 >= thesis, "{derived}, {thesis}");
        assert!(2 * scene.trial(&lwr).0 >= TRIAL_SURFACES);
    }

    #[test]
    fn derived_scenes_are_reachable_and_bad_scene_files_are_errors() {
        let ur5 = Robot::preset("ur5").unwrap();
        let s = Scene::derived(&ur5).unwrap();
        assert_eq!(s.start.len(), 6);
        assert!(s.radius > 0.0 && s.centre_range > 0.0);
        let planar = Robot::from_toml_str("[[joint]]\nd = 0\na = 1\nalpha = 0\nlimit = 1\n").unwrap();
        assert!(Scene::derived(&planar).unwrap_err().to_string().contains("6 joints"));
        let lwr = Robot::lwr3();
        let ok = "start = [0, 0, 0, 1.5, 0, -1.5, 0]\nsurface_from_tool = [0, 0, -0.4]\nmax_tilt_deg = 10\ncentre_range = 0.2\nradius = 0.05\n";
        let s = Scene::from_toml_str(ok, &lwr, "s.toml").unwrap();
        assert!((s.origin[2] - (lwr.fk(&s.start).translation.z - 0.4)).abs() < 1e-15);
        for (bad, want) in [
            (ok.replace("start = [0, 0, 0, 1.5, 0, -1.5, 0]", "start = [0, 0]"), "2 entries"),
            (ok.replace("start = [0, 0, 0, 1.5, 0, -1.5, 0]", "start = [0, 0, 0, 9, 0, 0, 0]"), "outside"),
            (ok.replace("radius = 0.05", "radius = -1"), "positive"),
            (ok.replace("radius", "radios"), "unknown key"),
            (format!("{ok}surface_origin = [0, 0, 0]\n"), "not both"),
        ] {
            let e = Scene::from_toml_str(&bad, &lwr, "s.toml").unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("s.toml"), "{want}: {e}");
        }
    }
}
