//! The model bundle: constraints per demonstration group and one policy, learnt together from
//! demonstrations (by [`crate::pipeline::learn`]) and stored as one directory that `predict` reads back.
//!
//! Layout of `MODEL_DIR/`:
//! - `bundle.json`: format tag, `P`, `Q`, where `Φ_A` comes from, the state column names and
//!   the source of every constraint group;
//! - `constraint.json`: the [`ConstraintModel`] (one `Λ̃` per group, and the arm's DH table
//!   when its Jacobian gives `Φ_A`);
//! - `policy.json`: the [`Policy`] `π̃` (the model class `learn` selected);
//! - `report.json`, `report.txt`: per group samples, `S`, spectrum and NPOE; the policy's models
//!   and training errors; the glitches dropped from each file.
//!
//! The directory is built next to its target and swapped into place, so it appears complete or
//! not at all; an existing directory is replaced only when it is a bundle holding nothing else.

use super::{FileReport, GroupSource};
use crate::constraint::{ConstraintModel, PhiSpec, TaskFeatures};
use crate::data::atomic::{write_dir_atomic, write_string_atomic, DirFormat};
use crate::error::{Error, Result};
use crate::format::fmt_num;
use crate::policy::Policy;
use crate::robot::Robot;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Tag written as `"format"` in `bundle.json`.
pub const FORMAT: &str = "nullspace-model-bundle";
/// Version of the bundle layout: 2 holds a policy of any model class (1: local linear models
/// only; still read).
pub const VERSION: u32 = 2;

/// What `bundle.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
pub struct PolicyReport {
    /// Objective (`lwcp` or `lwcc`).
    pub method: String,
    /// The model, as the policy describes itself (e.g. `local linear (42 models)` or a class's
    /// spec such as `task:J=tool.xy,y=point.tool.xy,v=linear`).
    #[serde(default)]
    pub model: String,
    /// Its regulariser (`rtol 1e-3`, `ridge 1e-7`) and how the model was reached (`chosen by
    /// cross-validation` or `given`).
    #[serde(default)]
    pub choice: String,
    /// Number of local models (0 for a parametric model).
    pub models: usize,
    /// Receptive-field scale factor `s` of local models, when one was given.
    #[serde(default)]
    pub scale: Option<f64>,
    /// The local models' cut-off, as version-1 bundles recorded it (now in `choice`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    /// `Σ‖u − Ñπ̃‖² / (N σ²)` on the training samples, with the learnt `Ñ`.
    pub training_constrained_error: f64,
    /// `Σ‖u − ûûᵀπ̃‖² / (N σ²)` on the training samples (thesis eq. 3.23's NCCE).
    pub training_ncce: f64,
}

/// What `learn` found, as written to `report.json` and `report.txt`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// `π̃`: the model `learn` selected (any class of the registry, or local linear models).
    pub policy: Policy,
    /// The report (only for a bundle just learnt; `load` reads it back when present).
    pub report: Option<BundleReport>,
}

/// Checks that `robot` fits data with state dimension `p` and action dimension `q`.
pub(crate) fn check_robot(robot: &Robot, p: usize, q: usize) -> Result<()> {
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
        s.push_str(&format!("policy ({})\n", p.method));
        s.push_str(&format!("  model                             {}\n", p.model));
        s.push_str(&format!("  regulariser                       {}\n", p.choice));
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
        if meta.format != FORMAT || !(1..=VERSION).contains(&meta.version) {
            return Err(Error::parse(
                &meta_path,
                None,
                format!(
                    "not a model bundle of version 1 to {VERSION} (format '{}', version {})",
                    meta.format, meta.version
                ),
            ));
        }
        let constraint = ConstraintModel::load(&dir.join(CONSTRAINT))?;
        let policy = Policy::load(&dir.join(POLICY))?;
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
        if let Some(names) = self.meta.state_names.as_ref().filter(|n| n.len() != p) {
            return Err(Error::Shape(format!("{META} names {} state columns but P = {p}", names.len())));
        }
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
