//! The model bundle: constraints per demonstration group and one policy, learnt together from
//! demonstrations and stored as one directory that `predict` reads back.
//!
//! Layout of `MODEL_DIR/`:
//! - `bundle.json`: format tag, `P`, `Q`, where `Φ_A` comes from, the state column names and
//!   the source of every constraint group;
//! - `constraint.json`: the [`ConstraintModel`] (one `Λ̃` per group, and the arm's DH table
//!   when its Jacobian gives `Φ_A`);
//! - `policy.json`: the [`LocalLinearPolicy`] `π̃`;
//! - `report.json`, `report.txt`: per group samples, `S`, spectrum and NPOE; the policy's models
//!   and training errors; the glitches dropped from each file.
//!
//! The directory is built next to its target and swapped into place, so it appears complete or
//! not at all; an existing directory is replaced only when it is a bundle holding nothing else.

use super::{Demonstrations, FileReport, GroupSource};
use crate::constraint::{
    exact, ConstraintEstimator, ConstraintModel, ConstraintOptions, ForcedAction, PhiSpec, RbfFeatures, TaskFeatures,
};
use crate::data::atomic::{write_dir_atomic, write_string_atomic, DirFormat};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::format::fmt_num;
use crate::policy::{LocalLinearPolicy, Method, PolicyLearner};
use crate::robot::Robot;
use nalgebra::{DMatrix, DVectorView};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Tag written as `"format"` in `bundle.json`.
pub const FORMAT: &str = "nullspace-model-bundle";
/// Version of the bundle layout.
pub const VERSION: u32 = 1;

/// Hyper-parameters of [`learn`].
#[derive(Debug, Clone)]
pub struct LearnOptions {
    /// `Φ_A`; `None`: `Data` when the data hold `Phi_A`, else `Jacobian` when a robot is given,
    /// else `Identity`.
    pub phi: Option<PhiSpec>,
    /// The arm for `Jacobian` and `Axes`.
    pub robot: Option<Robot>,
    /// Constraint dimension `S` of every group; `None` chooses it from each group's spectrum.
    pub dim: Option<usize>,
    /// Policy objective: LWCP (with the learnt `Ñ`) or LWCC.
    pub method: Method,
    /// Receptive-field scale factor `s` (thesis eq. 3.28).
    pub scale: f64,
    /// Seed of k-means (receptive fields and RBF centres).
    pub seed: u64,
    /// Task features `Φ_b`: when given, the recorded actions are taken as full actions
    /// `u_full = A⁺b + Nπ`, each constraint is the forced-action estimate, and the policy is learnt
    /// from `Ñ(x_n) u_full,n`. `None`: the recorded actions are the null-space part `u = Nπ`.
    pub task_features: Option<TaskFeatures>,
}

impl Default for LearnOptions {
    fn default() -> Self {
        LearnOptions {
            phi: None,
            robot: None,
            dim: None,
            method: Method::Lwcp,
            scale: 1.0,
            seed: 0,
            task_features: None,
        }
    }
}

/// What `bundle.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BundleMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// Layout version, [`VERSION`].
    pub version: u32,
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// Where `Φ_A` comes from.
    pub phi: PhiSpec,
    /// Names of the state columns, when the demonstrations were ROS-bag CSV.
    pub state_names: Option<Vec<String>>,
    /// Source of every constraint group, in label order.
    pub groups: Vec<GroupSource>,
}

/// One constraint group in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupReport {
    /// Label of the group.
    pub label: i64,
    /// File the group came from.
    pub file: String,
    /// Training samples.
    pub samples: usize,
    /// Constraint dimension `S`.
    pub dim: usize,
    /// True when `S` was chosen from the spectrum.
    pub dim_auto: bool,
    /// Spectrum of the group's scatter matrix, ascending.
    pub spectrum: Vec<f64>,
    /// NPOE of the learnt `Ñ` on the group's own recorded actions (thesis eq. 3.25). With task
    /// features the recorded actions are full actions, and this is the share of them outside
    /// `Ñ`: the task-space part `A⁺b` as learnt, not an error.
    pub npoe: f64,
}

/// The policy in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyReport {
    /// Objective (`lwcp` or `lwcc`).
    pub method: String,
    /// Number of local models.
    pub models: usize,
    /// Receptive-field scale factor `s`.
    pub scale: f64,
    /// Relative eigenvalue cut-off of every model's solve, chosen by leave-one-group-out
    /// cross-validation among `policy::select::LOCAL_RTOLS` (1e-3 with a single group).
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    /// `Σ‖u − Ñπ̃‖² / (N σ²)` on the training samples, with the learnt `Ñ`.
    pub training_constrained_error: f64,
    /// `Σ‖u − ûûᵀπ̃‖² / (N σ²)` on the training samples (thesis eq. 3.23's NCCE).
    pub training_ncce: f64,
}

/// The cut-off of bundles written before it was chosen by cross-validation.
fn default_rtol() -> f64 {
    1e-3
}

/// What `learn` found, as written to `report.json` and `report.txt`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BundleReport {
    /// What normalises the errors: `"pi"` (`σ²_π` of the true policy, when the data hold it) or
    /// `"u"` (`σ²_u = Σ_d Var_d(u)` of the observed actions, for recordings).
    pub normalised_by: String,
    /// The variance the errors are divided by.
    pub variance: f64,
    /// One entry per input file.
    pub files: Vec<FileReport>,
    /// One entry per constraint group.
    pub groups: Vec<GroupReport>,
    /// The policy.
    pub policy: PolicyReport,
    /// Seconds spent learning the constraints and the policy.
    pub seconds: [f64; 2],
    /// The task features of the forced-action estimator, when the recorded actions were taken
    /// as full actions (absent: the closed form on null-space actions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_features: Option<TaskFeatures>,
}

/// A learnt model bundle: constraints per group, the policy, and what produced them.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// `bundle.json`.
    pub meta: BundleMeta,
    /// One `Λ̃` per group.
    pub constraint: ConstraintModel,
    /// `π̃`.
    pub policy: LocalLinearPolicy,
    /// The report (only for a bundle just learnt; `load` reads it back when present).
    pub report: Option<BundleReport>,
}

/// Checks that `robot` fits data with state dimension `p` and action dimension `q`.
fn check_robot(robot: &Robot, p: usize, q: usize) -> Result<()> {
    if robot.dof() != q {
        return Err(Error::Shape(format!(
            "robot '{}' has {} joints but the data have {q} action columns (one velocity per joint is needed)",
            robot.name,
            robot.dof()
        )));
    }
    if p < q {
        return Err(Error::Shape(format!(
            "robot '{}' has {q} joints but the states have only {p} entries (the first {q} must be the joint angles)",
            robot.name
        )));
    }
    Ok(())
}

/// Largest magnitude of `learn`'s data: beyond it squares overflow (`1e154²` is infinite).
const HUGE: f64 = 1e125;
/// Smallest non-zero magnitude: below it squares approach the subnormal range (`1e-154²`).
const TINY: f64 = 1e-125;

/// An error when the largest magnitude of `v` (the `what` of the data) is non-zero but below
/// [`TINY`] or above [`HUGE`]: distances and scatters of such values leave floating point's
/// normal range, and what is learnt from them is rounding.
fn check_magnitude(what: &str, v: &[f64]) -> Result<()> {
    let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if big > 0.0 && !(TINY..=HUGE).contains(&big) {
        let how = if big > HUGE { "overflow" } else { "underflow" };
        return Err(Error::Invalid(format!(
            "the {what} are of magnitude {big:.1e}, outside {TINY:.0e} to {HUGE:.0e}: its square {how}s floating \
             point; rescale them (e.g. to SI units)"
        )));
    }
    Ok(())
}

/// `Σ_d Var_d(v)` of `N×Q` rows, the normaliser of the reported errors.
fn variance(v: &[f64], q: usize) -> f64 {
    crate::metrics::policy_variance(v, q)
}

/// Learns constraints per group and then the policy from `demos` (docs/methods.md §3.1, §4).
///
/// The constraint of every group is the closed-form estimate; the policy is LWCP with the learnt
/// `Ñ` of each sample's group, or LWCC. With a robot, `Φ_A` is its Jacobian at the first `Q`
/// state entries, which must be the joint angles, and `Q` must equal its joint count.
pub fn learn(demos: &Demonstrations, opts: &LearnOptions) -> Result<Bundle> {
    let mut owned: Dataset = demos.dataset.clone();
    owned.validate()?;
    check_magnitude("states X", &owned.x)?;
    check_magnitude("actions U", &owned.u)?;
    for (label, idx) in owned.groups() {
        if idx.iter().all(|&i| owned.u(i).iter().all(|&v| v == 0.0)) {
            let file = demos.groups.iter().find(|g| g.label == label).map_or("the data", |g| g.file.as_str());
            return Err(Error::InsufficientData(format!(
                "{file}: every action of group {label} is zero: the demonstration never moves, there is nothing to \
                 learn a constraint from"
            )));
        }
    }
    let (p, q) = (owned.p, owned.q);
    if !(opts.scale > 0.0 && opts.scale.is_finite()) {
        return Err(Error::Invalid(format!("the receptive-field scale must be a positive number, got {}", opts.scale)));
    }
    if !matches!(opts.method, Method::Lwcp | Method::Lwcc) {
        return Err(Error::Invalid(format!(
            "a bundle's policy is learnt with lwcp or lwcc, not {}",
            opts.method.name()
        )));
    }
    let phi = match opts.phi {
        Some(phi) => phi,
        None if owned.phi_a.is_some() && opts.robot.is_none() => PhiSpec::Data,
        None if opts.robot.is_some() => PhiSpec::Jacobian,
        None => PhiSpec::Identity,
    };
    let robot = match phi {
        PhiSpec::Jacobian | PhiSpec::Axes => {
            let robot = opts
                .robot
                .clone()
                .ok_or_else(|| Error::Invalid(format!("{} features need a robot", phi.describe())))?;
            check_robot(&robot, p, q)?;
            Some(robot)
        }
        _ => {
            if opts.robot.is_some() {
                return Err(Error::Invalid(format!(
                    "a robot was given but the constraint features are {}",
                    phi.describe()
                )));
            }
            None
        }
    };
    if phi == PhiSpec::Data && owned.phi_a.is_none() {
        return Err(Error::Invalid(
            "Phi_A is to come from the data but the data hold no Phi_A (give a robot, or use rbf or identity features)"
                .into(),
        ));
    }
    if phi != PhiSpec::Data {
        // Features computed from the state or the robot: Φ_A in the files plays no part (and
        // its T need not match the features').
        owned.phi_a = None;
    }
    let data = &owned;
    // Every group needs at least T samples (the rows of Φ_A); say which file falls short.
    let t = match phi {
        PhiSpec::Data => data.phi_rows().unwrap_or(0),
        PhiSpec::Jacobian => 6,
        PhiSpec::Axes => 9,
        PhiSpec::Identity => q,
        PhiSpec::Rbf(RbfFeatures::Fixed(k)) => k.checked_mul(q).ok_or_else(|| {
            Error::Invalid(format!("rbf:{k}: T = K × Q overflows; K must be below the samples of every group"))
        })?,
        PhiSpec::Rbf(RbfFeatures::Auto) => {
            return Err(Error::Invalid("a bundle's RBF features need their number: rbf:K, not rbf:auto".into()))
        }
    };
    // The T×T scatter of every group is held in memory (one per thread while it is summed).
    let limit = crate::data::input::Limits::from_env()?.max_bytes;
    if t.checked_mul(t).and_then(|tt| tt.checked_mul(8)).is_none_or(|b| b as u64 > limit) {
        return Err(Error::Invalid(format!(
            "Φ_A ({phi}) has T = {t} rows: its T×T scatter would not fit the memory limit of {} MiB (raise it with \
             NULLSPACE_MAX_INPUT_MB); use fewer features",
            limit >> 20
        )));
    }
    let task = match opts.task_features {
        Some(f) => Some(task_features(f, data, phi, robot.as_ref())?),
        None => None,
    };
    // The forced action's rows h_n = [Φ_A u_full; −Φ_b] need T + R samples.
    let (need, rows) = match &task {
        Some((r, _)) => (t + r, format!("[Φ_A u_full; −Φ_b] (Φ_A {}) has T + R = {t} + {r} rows", phi.describe())),
        None => (t, format!("Φ_A ({}) has T = {t} rows", phi.describe())),
    };
    for (label, idx) in data.groups() {
        if idx.len() < need {
            let file = demos.groups.iter().find(|g| g.label == label).map_or("the data", |g| g.file.as_str());
            return Err(Error::InsufficientData(format!(
                "{file}: group {label} has {} samples but {rows}: a constraint needs at least that many samples",
                idx.len()
            )));
        }
    }
    let mut copts = ConstraintOptions::with_phi(phi).dim(opts.dim);
    copts.rbf.seed = opts.seed;
    copts.robot = robot;
    let t0 = std::time::Instant::now();
    let (constraint, projections) = match &task {
        None => {
            let constraint = exact(copts).fit(data)?;
            let projections = constraint.projections(data)?;
            (constraint, projections)
        }
        Some((r, phi_b)) => {
            // The recorded actions are full actions; N A⁺ = 0, so Ñ(x_n) u_full,n is the
            // null-space action the policy is learnt from (exact when Ñ = N).
            owned.u_full = Some(owned.u.clone());
            let constraint = ForcedAction::new(copts, phi_b.clone(), *r).fit(&owned)?;
            let projections = constraint.projections(&owned)?;
            (constraint, projections)
        }
    };
    let t_constraint = t0.elapsed().as_secs_f64();
    // The recorded actions, kept for the report; the policy learns from the null-space part.
    let recorded = owned.u.clone();
    if task.is_some() {
        for (i, n) in projections.iter().enumerate() {
            let u = n * DVectorView::from_slice(&recorded[i * q..(i + 1) * q], q);
            owned.u[i * q..(i + 1) * q].copy_from_slice(u.as_slice());
        }
        owned.u_full = None;
    }
    let data = &owned;
    let t1 = std::time::Instant::now();
    let mut learner = PolicyLearner::new(opts.method).scale(opts.scale);
    learner.options.fields.seed = opts.seed;
    let proj = (opts.method == Method::Lwcp).then_some(projections.as_slice());
    // The models' cut-off by leave-one-group-out cross-validation (docs/methods.md §4.4), when
    // there are groups to leave out: exact where the demonstrations determine the policy.
    let rtol = if constraint.groups.len() >= 2 {
        let placed = learner.clone().fields(learner.options.fields.fit(&data.x, data.p)?);
        let scores = crate::policy::select::score_local(data, proj, &placed, &crate::policy::select::LOCAL_RTOLS)?;
        learner = placed;
        crate::policy::select::choose_local(&scores)
    } else {
        1e-3
    };
    let policy = learner.solver(crate::policy::Solver::Pinv { rtol }).fit(data, proj)?;
    let t_policy = t1.elapsed().as_secs_f64();
    let pi_hat = policy.predict_all(&data.x)?;
    // σ²_π when the data hold a policy that varies, else σ²_u (Pi all zero normalises nothing).
    let (normalised_by, var) = match &data.pi {
        Some(pi) if variance(pi, q) > 0.0 => ("pi", variance(pi, q)),
        _ => ("u", variance(&recorded, q)),
    };
    if !(var > 0.0 && var.is_finite()) {
        return Err(Error::InsufficientData(format!(
            "the recorded actions do not vary (σ²_u = {var}): there is no motion to learn from"
        )));
    }
    let var_or_one = var;
    let mut groups = Vec::new();
    for g in &constraint.groups {
        let idx: Vec<usize> = (0..data.len()).filter(|&i| data.labels.constraint[i] == g.constraint).collect();
        let npoe = idx
            .iter()
            .map(|&i| {
                let u = DVectorView::from_slice(&recorded[i * q..(i + 1) * q], q);
                (u - &projections[i] * u).norm_squared()
            })
            .sum::<f64>()
            / (idx.len().max(1) as f64 * var_or_one);
        let file = demos.groups.iter().find(|s| s.label == g.constraint).map_or_else(String::new, |s| s.file.clone());
        groups.push(GroupReport {
            label: g.constraint,
            file,
            samples: idx.len(),
            dim: g.dim,
            dim_auto: g.dim_auto,
            spectrum: g.eigenvalues.clone(),
            npoe,
        });
    }
    let n = data.len() as f64;
    let mut constrained = 0.0;
    let mut ncce = 0.0;
    for i in 0..data.len() {
        let u = DVectorView::from_slice(data.u(i), q);
        let ph = DVectorView::from_slice(&pi_hat[i * q..(i + 1) * q], q);
        constrained += (u - &projections[i] * ph).norm_squared();
        let norm = u.norm();
        ncce += if norm > 0.0 {
            let uh = u / norm;
            (u - &uh * uh.dot(&ph)).norm_squared()
        } else {
            0.0
        };
    }
    let report = BundleReport {
        normalised_by: normalised_by.into(),
        variance: var,
        files: demos.files.clone(),
        groups,
        policy: PolicyReport {
            method: opts.method.name().into(),
            models: policy.models(),
            scale: opts.scale,
            rtol,
            training_constrained_error: constrained / (n * var_or_one),
            training_ncce: ncce / (n * var_or_one),
        },
        seconds: [t_constraint, t_policy],
        task_features: opts.task_features,
    };
    let meta = BundleMeta {
        format: FORMAT.into(),
        version: VERSION,
        p,
        q,
        phi,
        state_names: demos.state_names.clone(),
        groups: demos.groups.clone(),
    };
    Ok(Bundle { meta, constraint, policy, report: Some(report) })
}

/// The task features `(R, N×R)` of `data` for the forced-action estimator, checked against the
/// bundle's `Φ_A` and robot.
fn task_features(f: TaskFeatures, data: &Dataset, phi: PhiSpec, robot: Option<&Robot>) -> Result<(usize, Vec<f64>)> {
    if let PhiSpec::Rbf(_) = phi {
        return Err(Error::Invalid(
            "task features (the forced-action estimator) take Phi_A from a robot, the data or the identity, not RBF \
             features"
                .into(),
        ));
    }
    match f {
        TaskFeatures::Data => Err(Error::Invalid(
            "task features 'data' are read from a Dataset file's Phi_b by learn-constraint; learn takes constant, \
             state or fk"
                .into(),
        )),
        TaskFeatures::Fk if robot.is_none() => Err(Error::Invalid(
            "task features 'fk' need the robot's forward kinematics: give --robot (and --jacobian)".into(),
        )),
        _ => f.evaluate(&data.x, data.p, data.q, robot, None),
    }
}

impl BundleReport {
    /// The human-readable report (`report.txt`).
    pub fn to_text(&self, meta: &BundleMeta) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "nullspace model bundle: P = {}, Q = {}, Phi_A: {}\n",
            meta.p,
            meta.q,
            meta.phi.describe()
        ));
        if let Some(names) = &meta.state_names {
            s.push_str(&format!("state columns: {}\n", names.join(", ")));
        }
        s.push_str(&format!(
            "errors are normalised by {} = {}\n\n",
            if self.normalised_by == "pi" {
                "σ²_π (variance of the true policy)"
            } else {
                "σ²_u (variance of the observed actions)"
            },
            fmt_num(self.variance)
        ));
        s.push_str("files\n");
        for f in &self.files {
            let dt = f.dt.map_or(String::new(), |d| {
                format!(", dt {}–{} s (mean {})", fmt_num(d[0]), fmt_num(d[2]), fmt_num(d[1]))
            });
            s.push_str(&format!(
                "  {}: {} rows, {} samples kept, {} glitches dropped{dt}\n",
                f.path,
                f.rows,
                f.samples,
                f.dropped()
            ));
        }
        match self.task_features {
            None => s.push_str("\nconstraints (closed form, thesis §3.3.1)\n"),
            Some(f) => s.push_str(&format!(
                "\nconstraints (forced action on the recorded actions as full actions, task features {f}, docs/methods.md §3.1;\n  \
                 the policy is learnt from Ñ u_full; 'task part' = share of the recorded actions outside Ñ)\n"
            )),
        }
        s.push_str(&format!(
            "  {:>5}  {:>8}  {:>3}  {:>10}  spectrum (ascending)   file\n",
            "group",
            "samples",
            "S",
            if self.task_features.is_some() { "task part" } else { "NPOE" }
        ));
        for g in &self.groups {
            let spec: Vec<String> = g.spectrum.iter().map(|&v| fmt_num(v)).collect();
            s.push_str(&format!(
                "  {:>5}  {:>8}  {:>3}{}  {:>10}  [{}]   {}\n",
                g.label,
                g.samples,
                g.dim,
                if g.dim_auto { "*" } else { " " },
                fmt_num(g.npoe),
                spec.join(", "),
                g.file
            ));
        }
        s.push_str("  (* S chosen from the spectrum)\n\n");
        let p = &self.policy;
        s.push_str(&format!("policy ({}, scale s = {})\n", p.method, p.scale));
        s.push_str(&format!("  local models                      {}\n", p.models));
        s.push_str(&format!("  cut-off (by cross-validation)     {:e}\n", p.rtol));
        s.push_str(&format!("  training error ‖u − Ñπ̃‖²/(Nσ²)    {}\n", fmt_num(p.training_constrained_error)));
        s.push_str(&format!("  training NCCE ‖u − ûûᵀπ̃‖²/(Nσ²)  {}\n", fmt_num(p.training_ncce)));
        s.push_str(&format!("\ntime: constraints {:.3} s, policy {:.3} s\n", self.seconds[0], self.seconds[1]));
        s
    }
}

const META: &str = "bundle.json";
const CONSTRAINT: &str = "constraint.json";
const POLICY: &str = "policy.json";
const REPORT_JSON: &str = "report.json";
const REPORT_TXT: &str = "report.txt";

/// A bundle directory: recognised by [`FORMAT`] in `bundle.json`, holding only its five files.
pub const DIR_FORMAT: DirFormat = DirFormat {
    name: "model bundle",
    marker: META,
    tag: FORMAT,
    files: &[META, CONSTRAINT, POLICY, REPORT_JSON, REPORT_TXT],
};

fn to_json<T: Serialize>(v: &T, path: &Path) -> Result<String> {
    serde_json::to_string_pretty(v).map(|s| s + "\n").map_err(|e| Error::io(path, e))
}

impl Bundle {
    /// Writes the bundle to the directory `dir`, atomically: built in a temporary directory next
    /// to it, then swapped into place ([`write_dir_atomic`]). An existing bundle at `dir` is
    /// replaced; any other existing file or directory, or a bundle directory holding files of
    /// its own, is left alone and is an error.
    pub fn save(&self, dir: &Path) -> Result<()> {
        self.check()?;
        write_dir_atomic(dir, &DIR_FORMAT, |t| {
            write_string_atomic(&t.join(META), &to_json(&self.meta, dir)?)?;
            self.constraint.save(&t.join(CONSTRAINT))?;
            self.policy.save(&t.join(POLICY))?;
            if let Some(rep) = &self.report {
                write_string_atomic(&t.join(REPORT_JSON), &to_json(rep, dir)?)?;
                write_string_atomic(&t.join(REPORT_TXT), &rep.to_text(&self.meta))?;
            }
            Ok(())
        })
    }

    /// Reads a bundle written by [`Bundle::save`].
    pub fn load(dir: &Path) -> Result<Bundle> {
        if !dir.is_dir() {
            return Err(Error::io(dir, "is not a model bundle directory"));
        }
        let meta_path = dir.join(META);
        let text = crate::data::read_text(&meta_path, "the JSON bundle description")?;
        let meta: BundleMeta = serde_json::from_str(&text).map_err(|e| Error::parse(&meta_path, Some(e.line()), e))?;
        if meta.format != FORMAT || meta.version != VERSION {
            return Err(Error::parse(
                &meta_path,
                None,
                format!("not a version-{VERSION} model bundle (format '{}', version {})", meta.format, meta.version),
            ));
        }
        let constraint = ConstraintModel::load(&dir.join(CONSTRAINT))?;
        let policy = LocalLinearPolicy::load(&dir.join(POLICY))?;
        let report_path = dir.join(REPORT_JSON);
        let report = if report_path.exists() {
            let t = crate::data::read_text(&report_path, "a JSON report")?;
            Some(serde_json::from_str(&t).map_err(|e| Error::parse(&report_path, Some(e.line()), e))?)
        } else {
            None
        };
        let b = Bundle { meta, constraint, policy, report };
        b.check().map_err(|e| Error::parse(dir, None, e))?;
        Ok(b)
    }

    /// Checks that the parts agree on `P`, `Q`, the groups and the robot.
    fn check(&self) -> Result<()> {
        let (p, q) = (self.meta.p, self.meta.q);
        if self.constraint.p != p || self.constraint.q != q {
            return Err(Error::Shape(format!(
                "the constraint model has P = {}, Q = {} but the bundle P = {p}, Q = {q}",
                self.constraint.p, self.constraint.q
            )));
        }
        self.policy.check_dimensions(p, q)?;
        let mut listed: Vec<i64> = self.meta.groups.iter().map(|g| g.label).collect();
        let mut held = self.group_labels();
        listed.sort_unstable();
        held.sort_unstable();
        if listed != held {
            return Err(Error::Invalid(format!(
                "{META} lists the groups {listed:?} but {CONSTRAINT} holds the constraints of {held:?}"
            )));
        }
        match (self.meta.phi, &self.constraint.robot) {
            (PhiSpec::Jacobian | PhiSpec::Axes, Some(r)) => check_robot(r, p, q)?,
            (PhiSpec::Jacobian | PhiSpec::Axes, None) => {
                return Err(Error::Invalid(format!(
                    "{} features but the constraint model holds no robot",
                    self.meta.phi.describe()
                )))
            }
            _ => {}
        }
        Ok(())
    }

    /// Group labels, ascending.
    pub fn group_labels(&self) -> Vec<i64> {
        self.constraint.groups.iter().map(|g| g.constraint).collect()
    }

    /// `π̃(x)` and, for every group, `Ñ(x)` at the states `x` (`N×P` row-major). `phi_a`
    /// (`T` and `N×T×Q` values) is needed when the bundle's `Φ_A` comes from the data.
    pub fn predict(&self, x: &[f64], phi_a: Option<&(usize, Vec<f64>)>) -> Result<Prediction> {
        let (p, q) = (self.meta.p, self.meta.q);
        if !x.len().is_multiple_of(p) {
            return Err(Error::Shape(format!("{} state values are not whole states of P = {p}", x.len())));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("state {} holds {}", i / p, x[i])));
        }
        let n = x.len() / p;
        if self.meta.phi == PhiSpec::Data {
            match phi_a {
                None => {
                    return Err(Error::Invalid(
                        "this bundle's constraints use Phi_A from the data: the states must come with Phi_A".into(),
                    ))
                }
                Some((t, v)) if v.len() != n * t * q => {
                    return Err(Error::Shape(format!("Phi_A holds {} values, not {n} states × {t} × Q = {q}", v.len())))
                }
                Some(_) => {}
            }
        }
        let pi = self.policy.predict_all(x)?;
        let labels = self.group_labels();
        let mut proj = vec![0.0; labels.len() * n * q * q];
        for i in 0..n {
            let xi = &x[i * p..(i + 1) * p];
            let phi = match (self.meta.phi, phi_a) {
                (PhiSpec::Data, Some((t, v))) => Some(DMatrix::from_row_slice(*t, q, &v[i * t * q..(i + 1) * t * q])),
                _ => None,
            };
            for (g, &label) in labels.iter().enumerate() {
                let m = self.constraint.projection(label, xi, phi.as_ref())?;
                if m.iter().any(|v| !v.is_finite()) {
                    return Err(Error::NonFinite(format!(
                        "Ñ of group {label} at state {i} is not finite: the state is too large for the constraint's \
                         features"
                    )));
                }
                let base = (g * n + i) * q * q;
                for r in 0..q {
                    for c in 0..q {
                        proj[base + r * q + c] = m[(r, c)];
                    }
                }
            }
        }
        Ok(Prediction { p, q, x: x.to_vec(), pi, groups: labels, projections: proj })
    }
}

/// What `predict MODEL_DIR` computes: `π̃(x)` and `Ñ_g(x)` for every group `g`.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// The states, `N×P`.
    pub x: Vec<f64>,
    /// `π̃(x)`, `N×Q`.
    pub pi: Vec<f64>,
    /// Group labels, ascending.
    pub groups: Vec<i64>,
    /// `Ñ_g(x_n)`, `G×N×Q×Q` row-major (group, state, row, column).
    pub projections: Vec<f64>,
}

impl Prediction {
    /// Number of states `N`.
    pub fn len(&self) -> usize {
        self.x.len() / self.p
    }

    /// True when there are no states.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// `Ñ_g(x_n)` of the `g`-th group (by position) as a matrix.
    pub fn projection(&self, g: usize, n: usize) -> DMatrix<f64> {
        let qq = self.q * self.q;
        let base = (g * self.len() + n) * qq;
        DMatrix::from_row_slice(self.q, self.q, &self.projections[base..base + qq])
    }
}
