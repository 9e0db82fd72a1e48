//! What the demo found: every number, as `report.json` and as the printed report.

use crate::common::fmt_num;
use nullspace::experiments::tables::{StageTimes, ThesisRow};
use nullspace::sim::closed_loop::PathMetrics;
use serde::Serialize;

/// The tag written as `"format"` in report.json.
pub const FORMAT: &str = "nullspace-demo-report";

/// The demo directory: recognised by [`FORMAT`] in report.json, holding only these files.
pub const DIR_FORMAT: nullspace::data::atomic::DirFormat = nullspace::data::atomic::DirFormat {
    name: "demo directory",
    marker: "report.json",
    tag: FORMAT,
    files: &[
        "data.npz",
        "constraint.json",
        "policy-lwcp.json",
        "policy-lwcc.json",
        "policy-dpl.json",
        "policy-auto.json",
        "rollouts.npz",
        "report.json",
        "tool-path.png",
        "control.png",
        "errors.png",
        "spectrum.png",
    ],
};

/// The whole report (report.json).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Always [`FORMAT`].
    pub format: &'static str,
    /// Layout version of the file.
    pub version: u32,
    /// The software's version (`nullspace --version`).
    pub software_version: &'static str,
    /// The command line that wrote the file.
    pub command: Vec<String>,
    /// What was simulated and learnt.
    pub setting: Setting,
    /// Every surface of the data.
    pub surfaces: Vec<SurfaceRow>,
    /// The learnt constraint of every training surface.
    pub constraints: Vec<ConstraintRow>,
    /// The receptive fields shared by the three policies.
    pub fields: FieldsRow,
    /// Errors of each learnt policy on the held-out surface.
    pub policies: Vec<PolicyRow>,
    /// The local models' NCPE on the held-out states inside their receptive fields.
    pub covered: CoveredRow,
    /// The model `--model auto` selected (absent with a single training surface).
    pub selection: Option<SelectionRow>,
    /// The thesis' Table 3.2 (mean ± std over 5 trials), for comparison.
    pub thesis_table_3_2: Vec<ThesisRow>,
    /// The same values labelled `{"method", "metric", "mean", "std"}`, as every JSON output has them.
    pub thesis: Vec<nullspace::experiments::registry::Value>,
    /// The learnt policies rolled out on the held-out surface.
    pub reproduction: Reproduction,
    /// Wall-clock seconds of every stage.
    pub timings: StageTimes,
    /// Wall-clock seconds of the whole demo.
    pub total_seconds: f64,
    /// Files written, relative to the output directory.
    pub files: Vec<String>,
}

/// The demo's setting.
#[derive(Debug, Clone, Serialize)]
pub struct Setting {
    /// The simulator recipe ("table-3.2").
    pub recipe: String,
    /// Master seed.
    pub seed: u64,
    /// Noise level (per cent).
    pub noise_percent: f64,
    /// Where the noise entered.
    pub noise_kind: nullspace::sim::NoiseKind,
    /// Steps per demonstration (and per reproduction).
    pub steps: usize,
    /// Time step (s).
    pub dt: f64,
    /// The arm's name (`--robot`).
    pub robot: String,
    /// The fixed start pose `q0` (rad): the scene's ready pose.
    pub start_pose: Vec<f64>,
    /// True when `S` was given (`--dim`), false when chosen from the spectrum.
    pub dim_given: bool,
    /// Label of the held-out surface.
    pub held_out: i64,
    /// Scale factor `s` of the receptive fields (thesis eq. 3.28).
    pub scale: f64,
}

/// One surface of the data.
#[derive(Debug, Clone, Serialize)]
pub struct SurfaceRow {
    /// `constraint` label.
    pub label: i64,
    /// Unit normal `n`.
    pub normal: [f64; 3],
    /// Wiping centre `(c_x, c_y)` (m).
    pub centre: [f64; 2],
    /// Samples under it.
    pub samples: usize,
    /// "train" or "held-out".
    pub role: &'static str,
}

/// One training surface's learnt constraint.
#[derive(Debug, Clone, Serialize)]
pub struct ConstraintRow {
    /// `constraint` label.
    pub surface: i64,
    /// Samples it was learnt from.
    pub samples: usize,
    /// Constraint dimension `S` used (given, or chosen from the spectrum; the truth is 3).
    pub dim: usize,
    /// The dimension the automatic rule (largest relative gap of the noise-whitened spectrum above a noise floor) picks.
    pub auto_dim: usize,
    /// Eigenvalues of `D / N`, ascending.
    pub eigenvalues: Vec<f64>,
    /// Relative gap `μ_{S+1} / μ_S` (both raised to the rule's noise floor) at the `S` used.
    pub gap: f64,
    /// NPPE (thesis eq. 3.24) on its own samples.
    pub nppe: f64,
    /// NPOE (thesis eq. 3.25) on its own samples.
    pub npoe: f64,
    /// `‖Λ̃ᵀΛ̃ − ΛᵀΛ‖₂`: the sine of the largest principal angle between the learnt and true row
    /// spaces (1 when the dimensions differ).
    pub subspace_error: f64,
}

/// The receptive fields.
#[derive(Debug, Clone, Serialize)]
pub struct FieldsRow {
    /// Number of local models `M`.
    pub models: usize,
    /// Gaussian variance `var = σ(X)/s`.
    pub var: f64,
    /// Training samples.
    pub training_samples: usize,
}

/// One policy's errors on the held-out surface (thesis eqs. 3.21–3.23).
#[derive(Debug, Clone, Serialize)]
pub struct PolicyRow {
    /// "lwcp", "lwcc", "dpl" (local linear) or "auto" (the selected model, LWCP objective).
    pub method: String,
    /// The model class (`local linear (M models)` or the selected spec).
    pub model: String,
    /// NUPE.
    pub nupe: f64,
    /// NCPE.
    pub ncpe: f64,
    /// NCCE.
    pub ncce: f64,
    /// Held-out samples evaluated.
    pub test_samples: usize,
}

/// The held-out states inside the local models' receptive fields (largest weight at least the
/// coverage level every training state meets): where the thesis' method interpolates.
#[derive(Debug, Clone, Serialize)]
pub struct CoveredRow {
    /// The coverage level (0.7).
    pub level: f64,
    /// Held-out samples inside.
    pub samples: usize,
    /// Their fraction of the held-out samples.
    pub fraction: f64,
    /// Local LWCP's NCPE on them (absent when there are none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lwcp_ncpe: Option<f64>,
    /// Local LWCC's NCPE on them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lwcc_ncpe: Option<f64>,
}

/// The selection of `--model auto` (docs/policy.md): the choice and every candidate's score.
#[derive(Debug, Clone, Serialize)]
pub struct SelectionRow {
    /// The chosen model's spec.
    pub model: String,
    /// Its ridge.
    pub ridge: f64,
    /// Its number of parameters.
    pub parameters: usize,
    /// Its cross-validated score (held-out residual / Σ‖u‖², leave one surface out).
    pub score: f64,
    /// Every candidate, in family order.
    pub candidates: Vec<CandidateRow>,
}

/// One candidate of the selection.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateRow {
    /// Its spec.
    pub model: String,
    /// Its ridge.
    pub ridge: f64,
    /// Its number of parameters.
    pub parameters: usize,
    /// Its score.
    pub score: f64,
}

/// The rollouts on the held-out surface.
#[derive(Debug, Clone, Serialize)]
pub struct Reproduction {
    /// `constraint` label of the surface.
    pub surface: i64,
    /// Steps of every rollout.
    pub steps: usize,
    /// Wiping radius `r` of the true policy (mm).
    pub wiping_radius_mm: f64,
    /// The wiping target `p_s` (base frame, m).
    pub target: [f64; 3],
    /// One per policy: true, lwcp, lwcc, dpl, auto.
    pub rollouts: Vec<RolloutRow>,
    /// The control: each learnt policy rolled out under every training surface.
    pub control: Vec<ControlRow>,
    /// Training surfaces on which the true policy itself wipes by the same test.
    pub control_true_wiping: usize,
}

/// One learnt policy rolled out under every training (demonstrated) surface.
#[derive(Debug, Clone, Serialize)]
pub struct ControlRow {
    /// "lwcp", "lwcc" or "dpl".
    pub policy: String,
    /// Training surfaces.
    pub surfaces: usize,
    /// Rollouts that finished (did not diverge).
    pub finished: usize,
    /// Mean over finished rollouts of the RMS distance to the demonstrated path (mm).
    pub mean_rms_to_true_mm: f64,
    /// Largest such RMS distance (mm).
    pub max_rms_to_true_mm: f64,
    /// Rollouts that wipe (see [`PathMetrics::wipes`]).
    pub wiping: usize,
}

/// One rollout.
#[derive(Debug, Clone, Serialize)]
pub struct RolloutRow {
    /// "true", "lwcp", "lwcc" or "dpl".
    pub policy: String,
    /// Its metrics, when the rollout finished.
    pub metrics: Option<PathMetrics>,
    /// Why it did not finish.
    pub error: Option<String>,
    /// Tool path in surface coordinates `(e1, e2, height)` (m), one point per state.
    pub tool_path: Vec<[f64; 3]>,
}

/// The display name of a method.
pub fn method_title(method: &str) -> &'static str {
    match method {
        "lwcp" => "LWCP (learnt Ñ)",
        "lwcc" => "LWCC",
        "dpl" => "DPL",
        "auto" => "selected model",
        "true" => "true policy",
        _ => "?",
    }
}

/// The display name of an arm: the presets' full names, else the robot's own.
fn robot_title(name: &str) -> &str {
    match name {
        "lwr3" => "LWR-III",
        "ur5" => "UR5",
        "panda" => "Franka Panda",
        other => other,
    }
}

/// The story in a few lines, each with its number: the constraint, the thesis' method where its
/// fields cover the states and where they do not, the selected model on the new surface, the control.
fn headline(r: &Report) {
    let worst = |f: fn(&ConstraintRow) -> f64| r.constraints.iter().map(f).fold(0.0, f64::max);
    println!(
        "  constraint   learnt on each of the {} training surfaces: worst sin∠(Λ̃, Λ) {}, worst NPPE {}",
        r.constraints.len(),
        fmt_num(worst(|c| c.subspace_error)),
        fmt_num(worst(|c| c.nppe))
    );
    let ncpe = |m: &str| r.policies.iter().find(|p| p.method == m).map_or(f64::NAN, |p| p.ncpe);
    let held = &r.reproduction;
    let control = |m: &str| held.control.iter().find(|c| c.policy == m).map_or(f64::NAN, |c| c.mean_rms_to_true_mm);
    println!(
        "  thesis       local LWCP vs LWCC where their fields cover the states (the {} demonstrated surfaces, closed loop):",
        held.control.first().map_or(0, |c| c.surfaces)
    );
    println!(
        "               {:.0} mm vs {:.0} mm RMS from the demonstrations; selected model {:.0} mm",
        control("lwcp"),
        control("lwcc"),
        control("auto")
    );
    let c = &r.covered;
    let t = &r.thesis_table_3_2;
    let covered = if c.samples > 0 {
        let v = |x: Option<f64>| x.map_or("-".to_string(), fmt_num);
        format!("; on the covered ones {} vs {}", v(c.lwcp_ncpe), v(c.lwcc_ncpe))
    } else {
        String::new()
    };
    println!(
        "               on the held-out surface ({:.0} % of its states covered) NCPE {} vs {}{covered} (thesis Table 3.2: {} vs {})",
        100.0 * c.fraction,
        fmt_num(ncpe("lwcp")),
        fmt_num(ncpe("lwcc")),
        t.iter().find(|x| x.method == "lwcp").map_or(f64::NAN, |x| x.values[1].0),
        t.iter().find(|x| x.method == "lwcc").map_or(f64::NAN, |x| x.values[1].0)
    );
    let metrics = |m: &str| held.rollouts.iter().find(|x| x.policy == m).and_then(|x| x.metrics);
    match &r.selection {
        Some(sel) => {
            println!(
                "  selected     {} (leave-one-surface-out CV of {} candidates): held-out NCPE {}",
                sel.model,
                sel.candidates.len(),
                fmt_num(ncpe("auto"))
            );
            match metrics("auto") {
                Some(m) => println!(
                    "  new surface  the selected model {}: tool path {:.1} mm from the true policy's on average, radius {:.0} mm (true {:.0})",
                    if m.wipes { "wipes it" } else { "does not wipe it" },
                    m.mean_to_true_mm,
                    m.radius_mm,
                    m.true_radius_mm
                ),
                None => println!("  new surface  the selected model's rollout diverged"),
            }
        }
        None => println!("  selected     none: selection leaves one training surface out and needs two"),
    }
    let local: Vec<String> = ["lwcp", "lwcc"]
        .iter()
        .map(|m| match metrics(m) {
            Some(x) => format!(
                "{} {:.0} mm away, {}",
                method_title(m),
                x.mean_to_true_mm,
                if x.wipes { "wipes" } else { "does not wipe" }
            ),
            None => format!("{} diverged", method_title(m)),
        })
        .collect();
    println!("               local {} (outside their fields)", local.join("; "));
}

/// Prints the report as aligned tables.
pub fn print(r: &Report, out_dir: &str) {
    let s = &r.setting;
    let noise =
        if s.noise_percent == 0.0 { "none".to_string() } else { format!("{}% {}", s.noise_percent, s.noise_kind) };
    let train: Vec<&SurfaceRow> = r.surfaces.iter().filter(|x| x.role == "train").collect();
    let n_train: usize = train.iter().map(|x| x.samples).sum();
    println!(
        "nullspace demo: wiping shown under {} surfaces, reproduced under a new one (Table 3.2 setting, seed {}, noise {noise})",
        train.len(),
        s.seed
    );
    headline(r);
    println!("  (details below; every number in {out_dir}report.json, plots beside it)");
    println!();
    let total: usize = r.surfaces.iter().map(|x| x.samples).sum();
    println!(
        "1. Demonstrations: the {} wipes from q0 under {} random surfaces ({total} samples, x = (q, c_x, c_y))",
        robot_title(&r.setting.robot),
        r.surfaces.len()
    );
    println!("   {:>7}  {:>7}  {:<24}  {:<16}  role", "surface", "samples", "normal n", "centre (m)");
    for x in &r.surfaces {
        println!(
            "   {:>7}  {:>7}  ({:>6.3}, {:>6.3}, {:>5.3})  ({:>6.3}, {:>6.3})  {}",
            x.label,
            x.samples,
            x.normal[0],
            x.normal[1],
            x.normal[2],
            x.centre[0],
            x.centre[1],
            if x.role == "train" { "training" } else { "HELD OUT" }
        );
    }
    println!();
    let how = if r.setting.dim_given { "S given" } else { "S from the spectrum" };
    println!("2. Constraint per training surface: closed form (Ky Fan), Φ_A = J_axes from the data, {how}");
    println!(
        "   {:>7}  {:>7}  {:>1}  {:>6}  {:>10}  {:>10}  {:>10}  {:>9}  {:>10}  {:>10}  {:>10}",
        "surface", "samples", "S", "auto S", "μ_1", "μ_S", "μ_S+1", "gap", "NPPE", "NPOE", "sin∠(Λ̃,Λ)"
    );
    for c in &r.constraints {
        let mu = |k: usize| c.eigenvalues.get(k).copied().map(fmt_num).unwrap_or_default();
        println!(
            "   {:>7}  {:>7}  {:>1}  {:>6}  {:>10}  {:>10}  {:>10}  {:>9}  {:>10}  {:>10}  {:>10}",
            c.surface,
            c.samples,
            c.dim,
            c.auto_dim,
            mu(0),
            mu(c.dim - 1),
            mu(c.dim),
            fmt_num(c.gap),
            fmt_num(c.nppe),
            fmt_num(c.npoe),
            fmt_num(c.subspace_error)
        );
    }
    let auto3 = r.constraints.iter().filter(|c| c.auto_dim == 3).count();
    println!(
        "   (μ = eigenvalues of D/N ascending; true S = 3, the auto rule (on the noise-whitened spectrum) picks 3 for {auto3} of {} surfaces; sin∠ = largest principal angle to the true Λ)",
        r.constraints.len()
    );
    println!();
    let held = &r.reproduction;
    let n_test = r.policies.first().map_or(0, |p| p.test_samples);
    println!(
        "3. Policy learnt on {n_train} samples of {} surfaces ({} local models, s = {}, var = {}); errors on held-out surface {} ({n_test} samples)",
        train.len(),
        r.fields.models,
        s.scale,
        fmt_num(r.fields.var),
        s.held_out
    );
    println!("   {:<22}  {:>16}  {:>16}  {:>16}  model", "method (held out)", "NUPE", "NCPE", "NCCE");
    for p in &r.policies {
        println!(
            "   {:<22}  {:>16}  {:>16}  {:>16}  {}",
            method_title(&p.method),
            fmt_num(p.nupe),
            fmt_num(p.ncpe),
            fmt_num(p.ncce),
            p.model
        );
    }
    for t in &r.thesis_table_3_2 {
        let v = |k: usize| format!("{} ± {}", t.values[k].0, t.values[k].1);
        println!(
            "   {:<22}  {:>16}  {:>16}  {:>16}",
            format!("thesis {} (5 trials)", t.method.to_uppercase()),
            v(0),
            v(1),
            v(2)
        );
    }
    if let Some(sel) = &r.selection {
        let mut best: Vec<&CandidateRow> = sel.candidates.iter().collect();
        best.sort_by(|a, b| a.score.total_cmp(&b.score));
        let top: Vec<String> = best
            .iter()
            .take(3)
            .map(|c| format!("{} ridge {} {}", c.model, fmt_num(c.ridge), fmt_num(c.score)))
            .collect();
        println!(
            "   selected model: {} ridge {} ({} parameters), CV score {} (ties within {} % go to the simpler); best scores: {}",
            sel.model,
            fmt_num(sel.ridge),
            sel.parameters,
            fmt_num(sel.score),
            100.0 * nullspace::policy::select::TIE,
            top.join("; ")
        );
    }
    println!();
    println!(
        "4. Reproduction on held-out surface {}: each policy driven from q0 under the new surface ({} steps, no noise)",
        held.surface, held.steps
    );
    println!(
        "   {:<16}  {:>11}  {:>9}  {:>10}  {:>9}  {:>6}  {:>7}  {:>10}  wipes",
        "policy", "RMS to true", "max", "end height", "radius", "turns", "circles", "off target"
    );
    for ro in &held.rollouts {
        match (&ro.metrics, &ro.error) {
            (Some(m), _) => println!(
                "   {:<16}  {:>8.0} mm  {:>6.0} mm  {:>7.3} mm  {:>6.0} mm  {:>6.2}  {:>7.2}  {:>7.0} mm  {}",
                method_title(&ro.policy),
                m.rms_to_true_mm,
                m.max_to_true_mm,
                m.final_off_surface_mm,
                m.radius_mm,
                m.turns,
                m.heading_turns,
                m.centre_offset_mm,
                if m.wipes { "yes" } else { "no" }
            ),
            (None, e) => println!("   {:<16}  failed: {}", method_title(&ro.policy), e.as_deref().unwrap_or("?")),
        }
    }
    println!(
        "   RMS, max: distance to the true tool position at the same step; end height: off the surface at the end."
    );
    println!(
        "   Over the second half: radius, turns about the wiping target (r = {:.0} mm; sign = sense); circles: turns of the",
        held.wiping_radius_mm
    );
    println!("   direction of motion; off target: mean tool position to target. wipes: on the surface, radius within 25 %, ≥ half the true turns.");
    let n = held.control.first().map_or(0, |c| c.surfaces);
    println!("   Control, the same on the {n} demonstrated surfaces (reproduce what was shown):");
    for c in &held.control {
        println!(
            "   {:<16}  RMS to the demonstration {:>4.0} mm mean, {:>4.0} mm worst; wipes on {} of {} (the true policy on {}){}",
            method_title(&c.policy),
            c.mean_rms_to_true_mm,
            c.max_rms_to_true_mm,
            c.wiping,
            c.surfaces,
            held.control_true_wiping,
            if c.finished < c.surfaces { format!(" ({} diverged)", c.surfaces - c.finished) } else { String::new() }
        );
    }
    println!();
    let stages: Vec<String> = r.timings.0.iter().map(|(n, t)| format!("{n} {t:.2}")).collect();
    println!("5. Time (s): {}; total {:.2}", stages.join(", "), r.total_seconds);
    println!("   wrote {out_dir}: {}", r.files.join(", "));
}
