//! The data sets of the thesis' experiments (docs/methods.md §5, "data" column) as recipes.
//!
//! A recipe resolves its options into a [`Plan`]: the robot, the policy, the list of constraints
//! (indexed by their `constraint` label), the start poses and the number of trajectories and
//! steps. Every unit of work — one rollout `(constraint, pose, trajectory)` — draws from its own
//! random stream, so the data are the same bit for bit whatever the thread count, and a start
//! pose (label `pose`) is the same configuration under every constraint.

use super::constraint::{Constraint, CoordinateConstraint, SurfaceConstraint};
use super::policy::{JointLimitAvoidance, NullSpacePolicy};
use super::rollout::{Rollout, RolloutLabels};
use super::scene::Scene;
use super::Noise;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::rng::stream;
use crate::robot::Robot;
use nalgebra::DMatrix;
use rand::Rng;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;

/// Stream tag of start pose draws: `stream(seed, [POSE, pose])`.
const TAG_POSE: u64 = 1;
/// Stream tag of surface-constraint draws: `stream(seed, [SURFACE, constraint])`.
pub(crate) const TAG_SURFACE: u64 = 2;
/// Stream tag of noise draws: `stream(seed, [NOISE, constraint, pose, trajectory])`.
const TAG_NOISE: u64 = 3;

/// The fixed start pose of Table 3.2, `q0 = (0, 0, 0, π/2, 0, −π/2, 0)` (docs/methods.md §5).
pub const Q0: [f64; 7] = [0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, -std::f64::consts::FRAC_PI_2, 0.0];

/// Constraint sets of Fig. 3.6 (§3.5.1), labels 0–4 in this order.
pub const FIG_3_6_SETS: [&str; 5] = ["x", "x,y", "x,y,z", "x,y,z,rx", "x,y,z,rx,ry"];
/// Constraint sets of Fig. 3.8 (§3.5.2), labels 0–3 in this order.
pub const FIG_3_8_SETS: [&str; 4] = ["x,y,z", "rx,ry,rz", "x,z,ry", "y,rx,rz"];

/// One of the thesis' data sets (docs/methods.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Recipe {
    /// Joint-limit avoidance under 5 coordinate sets, 20 poses × 20 trajectories × 60 steps each.
    Fig36,
    /// Joint-limit avoidance under 4 coordinate sets, 10 poses × 10 trajectories × 60 steps each.
    Fig38,
    /// Wiping, one step from each of 7500 random poses under each of 8 surfaces.
    Table31,
    /// Wiping from the fixed pose `q0`, 150 steps under each of 8 surfaces.
    Table32,
    /// Wiping from 50 random poses, 150 steps under each of 8 surfaces.
    Table33,
}

impl Recipe {
    /// Every recipe, in the thesis' order.
    pub const ALL: [Recipe; 5] = [Recipe::Fig36, Recipe::Fig38, Recipe::Table31, Recipe::Table32, Recipe::Table33];

    /// Every recipe's [`Recipe::name`], in the same order (for help texts and value parsers).
    pub const NAMES: [&'static str; 5] = ["fig-3.6", "fig-3.8", "table-3.1", "table-3.2", "table-3.3"];

    /// The recipe's name on the command line, e.g. "fig-3.6".
    pub fn name(self) -> &'static str {
        match self {
            Recipe::Fig36 => "fig-3.6",
            Recipe::Fig38 => "fig-3.8",
            Recipe::Table31 => "table-3.1",
            Recipe::Table32 => "table-3.2",
            Recipe::Table33 => "table-3.3",
        }
    }

    /// The coordinate sets of a joint-limit-avoidance recipe (`None` for the wiping recipes).
    pub fn coordinate_sets(self) -> Option<&'static [&'static str]> {
        match self {
            Recipe::Fig36 => Some(&FIG_3_6_SETS),
            Recipe::Fig38 => Some(&FIG_3_8_SETS),
            _ => None,
        }
    }

    /// True for the surface-wiping recipes (tables 3.1–3.3).
    pub fn is_wiping(self) -> bool {
        self.coordinate_sets().is_none()
    }

    /// Default (start poses, trajectories per pose and constraint, steps per trajectory).
    pub fn defaults(self) -> (usize, usize, usize) {
        match self {
            Recipe::Fig36 => (20, 20, 60),
            Recipe::Fig38 => (10, 10, 60),
            Recipe::Table31 => (7500, 1, 1),
            Recipe::Table32 => (1, 1, 150),
            Recipe::Table33 => (50, 1, 150),
        }
    }

    /// Resolves `opts` into a plan, checking every option against this recipe.
    pub fn plan(self, opts: &RecipeOptions) -> Result<Plan> {
        Plan::new(self, opts)
    }
}

impl FromStr for Recipe {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        Recipe::ALL.into_iter().find(|r| r.name() == t).ok_or_else(|| {
            let names: Vec<&str> = Recipe::ALL.iter().map(|r| r.name()).collect();
            Error::Invalid(format!("unknown recipe '{s}'; valid recipes: {}", names.join(", ")))
        })
    }
}

impl fmt::Display for Recipe {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Options of a recipe; `None` means the recipe's default (docs/methods.md §5).
#[derive(Debug, Clone, Default)]
pub struct RecipeOptions {
    /// Master seed of every random draw.
    pub seed: u64,
    /// Noise level and kind (default none, policy kind).
    pub noise: Noise,
    /// One coordinate set only (fig-3.6 / fig-3.8), e.g. "x,y,z"; a set of the recipe keeps its
    /// label, any other set gets the label after the recipe's last.
    pub set: Option<String>,
    /// Number of start poses (must be 1 for table-3.2, which starts from `q0`).
    pub poses: Option<usize>,
    /// Trajectories per (constraint, pose); they differ only through policy noise.
    pub trajectories: Option<usize>,
    /// Steps per trajectory.
    pub steps: Option<usize>,
    /// Number of random surfaces of a wiping recipe (default 8).
    pub constraints: Option<usize>,
    /// The arm (default the LWR-III).
    pub robot: Option<Robot>,
    /// The wiping scene of a wiping recipe (default: the arm's, [`Scene::for_robot`]).
    pub scene: Option<Scene>,
    /// How random start poses are drawn (default: [`StartPoses::Ready`] for the wiping recipes,
    /// [`StartPoses::Uniform`] for the joint-limit ones; docs/methods.md §2.4).
    pub start_poses: Option<StartPoses>,
}

/// The distribution of random start poses (docs/methods.md §2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StartPoses {
    /// `q_i ~ U[−q_max,i / 2, +q_max,i / 2]` (thesis §3.5.1; v1's wiping draw).
    Uniform,
    /// Around the ready pose `q0` ([`Q0`]): `q_i ~ q0_i + U[−q_max,i / 4, +q_max,i / 4]`, clamped
    /// to the limits (v2's wiping draw: a wiping robot starts near a ready posture).
    Ready,
}

impl StartPoses {
    /// The names [`StartPoses::from_str`] accepts.
    pub const NAMES: [&'static str; 2] = ["uniform", "ready"];
}

impl FromStr for StartPoses {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "uniform" => Ok(StartPoses::Uniform),
            "ready" => Ok(StartPoses::Ready),
            other => Err(Error::Invalid(format!("unknown start-pose draw '{other}' (expected uniform or ready)"))),
        }
    }
}

impl fmt::Display for StartPoses {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            StartPoses::Uniform => "uniform",
            StartPoses::Ready => "ready",
        })
    }
}

/// Constraints with their `constraint` labels, in sample order.
pub type LabelledConstraints = Vec<(i64, Box<dyn Constraint>)>;

/// What a recipe will simulate, resolved from its options.
pub struct Plan {
    /// The recipe.
    pub recipe: Recipe,
    /// The arm.
    pub robot: Robot,
    /// The constraints as `(label, constraint)`, in sample order.
    pub constraints: LabelledConstraints,
    /// Start poses, indexed by the `pose` label.
    pub start_poses: Vec<Vec<f64>>,
    /// Trajectories per (constraint, pose).
    pub trajectories: usize,
    /// Steps per trajectory.
    pub steps: usize,
    /// Noise.
    pub noise: Noise,
    /// Master seed.
    pub seed: u64,
    policy: Box<dyn NullSpacePolicy>,
}

fn positive(name: &str, v: Option<usize>, default: usize) -> Result<usize> {
    match v {
        Some(0) => Err(Error::Invalid(format!("--{name} must be at least 1, got 0"))),
        Some(n) => Ok(n),
        None => Ok(default),
    }
}

/// Most samples one plan may make: at about 1 kB per sample (states, actions, N, Φ_A) more would
/// not fit in memory, and counts near `usize::MAX` would overflow.
pub const MAX_SAMPLES: usize = 10_000_000;

/// Checks that `constraints × poses × trajectories × steps` samples stay within [`MAX_SAMPLES`],
/// before anything is allocated.
fn check_size(constraints: usize, poses: usize, trajectories: usize, steps: usize) -> Result<()> {
    let n = [constraints, poses, trajectories, steps].iter().try_fold(1usize, |a, &b| a.checked_mul(b));
    match n {
        Some(n) if n <= MAX_SAMPLES => Ok(()),
        _ => Err(Error::Invalid(format!(
            "{constraints} constraint(s) × {poses} start pose(s) × {trajectories} trajectories × {steps} steps \
             is more than {MAX_SAMPLES} samples; ask for fewer"
        ))),
    }
}

/// A uniform random start pose `q_i ~ U[m_i − h_i / 2, m_i + h_i / 2]` around each joint's mid-range
/// `m_i` with its half range `h_i` (docs/methods.md §2.4; for symmetric limits `±q_max,i / 2`),
/// for pose `index`.
pub fn random_start_pose(robot: &Robot, seed: u64, index: usize) -> Vec<f64> {
    let mut rng = stream(seed, &[TAG_POSE, index as u64]);
    robot
        .joints
        .iter()
        .map(|j| (j.centre(), j.half_range()))
        .map(|(m, h)| rng.random_range(m - h / 2.0..=m + h / 2.0))
        .collect()
}

/// A start pose around the ready pose, `q0_i + U[−h_i / 4, +h_i / 4]` (`h_i` the joint's half
/// range, `q_max,i` for symmetric limits) clamped to the limits (docs/methods.md §2.4, v2), for
/// pose `index`; `q0` must have one entry per joint.
pub fn ready_start_pose(robot: &Robot, q0: &[f64], seed: u64, index: usize) -> Vec<f64> {
    let mut rng = stream(seed, &[TAG_POSE, index as u64]);
    robot
        .joints
        .iter()
        .zip(q0)
        .map(|(j, &c)| {
            let h = j.half_range();
            (c + rng.random_range(-h / 4.0..=h / 4.0)).clamp(j.lower, j.upper)
        })
        .collect()
}

/// The `index`-th random surface constraint of a wiping data set of the LWR-III under `seed`
/// (another arm's: [`Scene::random_surface`]).
pub fn random_surface(seed: u64, index: usize) -> SurfaceConstraint {
    SurfaceConstraint::random(&mut stream(seed, &[TAG_SURFACE, index as u64]))
}

/// A wiping surface named on the command line: `ALPHA,BETA,CX,CY` (the tilts about base `x`
/// then `y` in degrees, at most 90 in size, and the wiping centre in the nominal frame in m, as
/// [`SurfaceConstraint::tilted`]) or `random:SEED:LABEL` (the surface labelled `LABEL` of the
/// wiping data simulated with `SEED`, [`random_surface`]).
pub fn parse_surface(s: &str) -> Result<SurfaceConstraint> {
    parse_surface_in(s, &Scene::lwr3())
}

/// [`parse_surface`] in `scene`: tilts about its origin, `random:SEED:LABEL` its random surfaces.
pub fn parse_surface_in(s: &str, scene: &Scene) -> Result<SurfaceConstraint> {
    let t = s.trim();
    let bad = |why: &str| {
        Error::Invalid(format!(
            "surface '{s}': {why} (expected ALPHA,BETA,CX,CY in degrees and metres, or random:SEED:LABEL)"
        ))
    };
    if let Some(rest) = t.strip_prefix("random:") {
        let (seed, label) = rest.split_once(':').ok_or_else(|| bad("no LABEL after the seed"))?;
        let seed: u64 = seed.trim().parse().map_err(|_| bad("the seed is not a whole number"))?;
        let label: usize = label.trim().parse().map_err(|_| bad("the label is not a whole number"))?;
        return Ok(scene.random_surface(seed, label));
    }
    let v: Vec<f64> = t
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|_| bad(&format!("'{}' is not a number", x.trim()))))
        .collect::<Result<_>>()?;
    if v.len() != 4 {
        return Err(bad(&format!("{} numbers given", v.len())));
    }
    // `!(|c| ≤ …)` also refuses NaN; a centre of 1e308 m would overflow every distance.
    if v.iter().any(|x| !x.is_finite()) || v[0].abs() >= 90.0 || v[1].abs() >= 90.0 || !(v[2].hypot(v[3]) <= 1e3) {
        return Err(bad("the tilts must be finite and below 90°, the centre finite and within 1000 m"));
    }
    Ok(scene.tilted(v[0].to_radians(), v[1].to_radians(), [v[2], v[3]]))
}

fn same_coordinates(a: &CoordinateConstraint, b: &CoordinateConstraint) -> bool {
    let (mut x, mut y) = (a.coordinates.clone(), b.coordinates.clone());
    x.sort();
    y.sort();
    x == y
}

impl Plan {
    fn new(recipe: Recipe, o: &RecipeOptions) -> Result<Plan> {
        o.noise.validate()?;
        let (dp, dt, ds) = recipe.defaults();
        let poses = positive("poses", o.poses, dp)?;
        let trajectories = positive("trajectories", o.trajectories, dt)?;
        let steps = positive("steps", o.steps, ds)?;
        let max_constraints = match recipe.coordinate_sets() {
            Some(_) if o.set.is_some() => 1,
            Some(sets) => sets.len(),
            None => o.constraints.unwrap_or(8),
        };
        let start_poses = if recipe == Recipe::Table32 { 1 } else { poses };
        check_size(max_constraints, start_poses, trajectories, steps)?;
        let mut ready: Option<Vec<f64>> = None;
        let (robot, policy, constraints): (Robot, Box<dyn NullSpacePolicy>, LabelledConstraints) = if let Some(sets) =
            recipe.coordinate_sets()
        {
            if o.constraints.is_some() {
                return Err(Error::Invalid(format!(
                    "{recipe} uses fixed coordinate sets; pick one with --set instead of --constraints"
                )));
            }
            let parsed: Vec<CoordinateConstraint> = sets.iter().map(|s| s.parse()).collect::<Result<_>>()?;
            let chosen: Vec<(i64, CoordinateConstraint)> = match &o.set {
                None => parsed.into_iter().enumerate().map(|(i, c)| (i as i64, c)).collect(),
                Some(name) => {
                    let c: CoordinateConstraint = name.parse()?;
                    let label = parsed.iter().position(|p| same_coordinates(p, &c)).unwrap_or(parsed.len());
                    let c = parsed.get(label).cloned().unwrap_or(c);
                    vec![(label as i64, c)]
                }
            };
            let robot = o.robot.clone().unwrap_or_else(Robot::lwr3);
            let cs = chosen.into_iter().map(|(l, c)| (l, Box::new(c) as Box<dyn Constraint>)).collect();
            if o.scene.is_some() {
                return Err(Error::Invalid(format!(
                    "{recipe} holds tool coordinates, not a surface; --scene is for the wiping recipes"
                )));
            }
            let policy = JointLimitAvoidance::for_robot(&robot);
            (robot, Box::new(policy) as Box<dyn NullSpacePolicy>, cs)
        } else {
            if o.set.is_some() {
                return Err(Error::Invalid(format!(
                    "--set applies to fig-3.6 and fig-3.8; {recipe} draws random surfaces (use --constraints N)"
                )));
            }
            if recipe == Recipe::Table32 && poses != 1 {
                return Err(Error::Invalid(format!(
                    "table-3.2 starts every rollout from the fixed pose q0; --poses must be 1, got {poses}"
                )));
            }
            let robot = o.robot.clone().unwrap_or_else(Robot::lwr3);
            let scene = match &o.scene {
                Some(s) => s.clone(),
                None => Scene::for_robot(&robot)?,
            };
            robot.check_q(&scene.start).map_err(|e| Error::Invalid(format!("the scene's start pose: {e}")))?;
            let k = positive("constraints", o.constraints, 8)?;
            let cs =
                (0..k).map(|i| (i as i64, Box::new(scene.random_surface(o.seed, i)) as Box<dyn Constraint>)).collect();
            let wiping = scene.wiping();
            ready = Some(scene.start);
            (robot, Box::new(wiping) as Box<dyn NullSpacePolicy>, cs)
        };
        let start_poses = if recipe == Recipe::Table32 {
            vec![ready.clone().unwrap_or_else(|| Q0.to_vec())]
        } else {
            let draw =
                o.start_poses.unwrap_or(if recipe.is_wiping() { StartPoses::Ready } else { StartPoses::Uniform });
            match draw {
                StartPoses::Uniform => (0..poses).map(|p| random_start_pose(&robot, o.seed, p)).collect(),
                StartPoses::Ready => {
                    let q0 = match ready {
                        Some(q0) => q0,
                        None => Scene::for_robot(&robot)?.start,
                    };
                    (0..poses).map(|p| ready_start_pose(&robot, &q0, o.seed, p)).collect()
                }
            }
        };
        Ok(Plan { recipe, robot, constraints, start_poses, trajectories, steps, noise: o.noise, seed: o.seed, policy })
    }

    /// Number of rollouts (units of work).
    pub fn rollouts(&self) -> usize {
        self.constraints.len() * self.start_poses.len() * self.trajectories
    }

    /// Number of samples the plan makes.
    pub fn samples(&self) -> usize {
        self.rollouts() * self.steps
    }

    /// State dimension `P` (Q joints plus the policy's context).
    pub fn state_dim(&self) -> usize {
        self.robot.dof() + self.policy.context_dim()
    }

    /// Rows `T` of `Φ_A`.
    pub fn phi_rows(&self) -> usize {
        self.constraints.first().map(|(_, c)| c.phi_rows()).unwrap_or(0)
    }

    /// The unconstrained policy `π` the plan simulates.
    pub fn policy(&self) -> &dyn NullSpacePolicy {
        self.policy.as_ref()
    }

    /// The constraint carrying `label`, if the plan has it.
    pub fn constraint(&self, label: i64) -> Option<&dyn Constraint> {
        self.constraints.iter().find(|(l, _)| *l == label).map(|(_, c)| c.as_ref())
    }

    /// The true `Λ` of the constraint carrying `label` (so `A = ΛΦ_A` for its samples).
    pub fn lambda(&self, label: i64) -> Option<DMatrix<f64>> {
        self.constraint(label).map(|c| c.lambda())
    }

    /// Runs every rollout (in parallel) and concatenates them in (constraint, pose, trajectory,
    /// step) order. `progress` is called with 1 after each finished rollout.
    pub fn run(&self, progress: &(dyn Fn(u64) + Sync)) -> Result<Dataset> {
        let units: Vec<(usize, usize, usize)> = (0..self.constraints.len())
            .flat_map(|c| (0..self.start_poses.len()).flat_map(move |p| (0..self.trajectories).map(move |t| (c, p, t))))
            .collect();
        let parts = units
            .par_iter()
            .map(|&(c, p, t)| {
                let (label, constraint) = &self.constraints[c];
                let mut rng = stream(self.seed, &[TAG_NOISE, *label as u64, p as u64, t as u64]);
                let labels = RolloutLabels { constraint: *label, pose: p as i64, trajectory: t as i64 };
                let d = Rollout::new(&self.robot, self.policy.as_ref(), constraint.as_ref())
                    .noise(self.noise)
                    .steps(self.steps)
                    .run(&self.start_poses[p], labels, &mut rng);
                progress(1);
                d
            })
            .collect::<Result<Vec<Dataset>>>()?;
        Dataset::concat(&parts)
    }
}

/// Simulates the data of `recipe` (docs/methods.md §5) with `opts`.
pub fn simulate(recipe: Recipe, opts: &RecipeOptions) -> Result<Dataset> {
    recipe.plan(opts)?.run(&|_| {})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_valid_ones() {
        for r in Recipe::ALL {
            assert_eq!(r.name().parse::<Recipe>().unwrap(), r);
            assert_eq!(r.to_string(), r.name());
        }
        let e = "fig-3.7".parse::<Recipe>().unwrap_err().to_string();
        assert!(e.contains("fig-3.7") && e.contains("table-3.3"), "{e}");
    }

    #[test]
    fn plans_have_the_thesis_sizes() {
        let o = RecipeOptions::default();
        let size = |r: Recipe| {
            let p = r.plan(&o).unwrap();
            (p.samples(), p.state_dim(), p.phi_rows(), p.constraints.len())
        };
        assert_eq!(size(Recipe::Fig36), (5 * 24_000, 7, 6, 5));
        assert_eq!(size(Recipe::Fig38), (4 * 6_000, 7, 6, 4));
        assert_eq!(size(Recipe::Table31), (60_000, 9, 9, 8));
        assert_eq!(size(Recipe::Table32), (1_200, 9, 9, 8));
        assert_eq!(size(Recipe::Table33), (60_000, 9, 9, 8));
    }

    #[test]
    fn bad_options_are_errors() {
        let bad = |r: Recipe, o: RecipeOptions| matches!(r.plan(&o), Err(Error::Invalid(_)));
        assert!(bad(Recipe::Fig36, RecipeOptions { steps: Some(0), ..Default::default() }));
        assert!(bad(Recipe::Fig36, RecipeOptions { set: Some("x,w".into()), ..Default::default() }));
        assert!(bad(Recipe::Table33, RecipeOptions { set: Some("x".into()), ..Default::default() }));
        assert!(bad(Recipe::Table32, RecipeOptions { poses: Some(3), ..Default::default() }));
        assert!(bad(Recipe::Fig38, RecipeOptions { constraints: Some(3), ..Default::default() }));
        let planar = Robot::from_toml_str("[[joint]]\nd = 0\na = 1\nalpha = 0\nlimit = 1\n").unwrap();
        assert!(bad(Recipe::Table31, RecipeOptions { robot: Some(planar), ..Default::default() }));
        let ur5 = RecipeOptions { robot: Some(Robot::preset("ur5").unwrap()), ..Default::default() };
        assert_eq!(Recipe::Table32.plan(&ur5).unwrap().start_poses[0].len(), 6);
        let lwr_file = Robot::from_toml_str(include_str!("../../presets/lwr3.toml")).unwrap();
        assert!(Recipe::Table32.plan(&RecipeOptions { robot: Some(lwr_file), ..Default::default() }).is_ok());
        assert!(bad(
            Recipe::Fig36,
            RecipeOptions { noise: Noise::new(-0.1, Default::default()), ..Default::default() }
        ));
    }

    #[test]
    fn surfaces_parse_from_tilts_or_the_data_they_belong_to() {
        let s = parse_surface("10, -5, 0.1, 0.2").unwrap();
        assert_eq!(s, SurfaceConstraint::tilted(10f64.to_radians(), (-5f64).to_radians(), [0.1, 0.2]));
        assert_eq!(parse_surface("random:7:3").unwrap(), random_surface(7, 3));
        // the surface a recipe simulates under the same seed and label
        let plan = Recipe::Table32.plan(&RecipeOptions { seed: 7, ..Default::default() }).unwrap();
        assert_eq!(plan.lambda(3).unwrap(), parse_surface("random:7:3").unwrap().lambda());
        for bad in ["1,2,3", "a,0,0,0", "95,0,0,0", "random:1", "random:x:1", "nan,0,0,0"] {
            let e = parse_surface(bad).unwrap_err().to_string();
            assert!(e.contains("expected ALPHA,BETA,CX,CY"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_chosen_set_keeps_its_label() {
        let o = RecipeOptions { set: Some("z, x ,y".into()), ..Default::default() };
        let p = Recipe::Fig36.plan(&o).unwrap();
        assert_eq!(p.constraints.len(), 1);
        assert_eq!(p.constraints[0].0, 2);
        let o = RecipeOptions { set: Some("rz".into()), ..Default::default() };
        assert_eq!(Recipe::Fig36.plan(&o).unwrap().constraints[0].0, 5);
    }
}
