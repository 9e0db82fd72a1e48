//! The forced-action estimator from the command line: `learn-constraint --method forced` and
//! `learn --task-features`, on simulated wiping data (table-3.3, which record `U_full`), checked
//! against the simulator's true `N`; and every bad input as a one-line error, exit code 2, no file.

use nullspace::constraint::{ConstraintModel, TaskFeatures};
use nullspace::data::npz::{read_npz, write_arrays, write_npz};
use nullspace::Dataset;
use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).current_dir(dir).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `t33.npz`: table-3.3 with 4 start poses per surface (8 × 4 × 150 = 4800 samples).
fn simulate(dir: &Path) -> Dataset {
    let o = nullspace(&["simulate", "table-3.3", "--poses", "4", "--seed", "3", "--out", "t33.npz"], dir);
    assert!(o.status.success(), "simulate: {}", text(&o.stderr));
    read_npz(&dir.join("t33.npz")).unwrap()
}

/// The worst per-surface NPPE of the model file `model` against the true `N` of `d`.
fn worst_nppe(model: &Path, d: &Dataset) -> f64 {
    let m = ConstraintModel::load(model).unwrap();
    d.groups().values().map(|idx| m.errors(&d.subset(idx)).unwrap().nppe.unwrap()).fold(0.0, f64::max)
}

/// Writes one surface's samples with the given extra arrays as a Dataset file (one group).
fn write_group(path: &Path, d: &Dataset, idx: &[usize], extra: &[(&str, Vec<usize>, &[f64])]) {
    let s = d.subset(idx);
    let n = s.len();
    let (t, phi) = s.phi_a.clone().unwrap();
    let mut arrays: Vec<(&str, Vec<usize>, &[f64])> = vec![
        ("X", vec![n, s.p], &s.x),
        ("U", vec![n, s.q], &s.u),
        ("U_full", vec![n, s.q], s.u_full.as_deref().unwrap()),
        ("Pi", vec![n, s.q], s.pi.as_deref().unwrap()),
        ("N", vec![n, s.q, s.q], s.n.as_deref().unwrap()),
        ("Phi_A", vec![n, t, s.q], &phi),
    ];
    arrays.extend(extra.iter().cloned());
    write_arrays(path, &arrays).unwrap();
}

#[test]
fn learn_constraint_forced_recovers_every_surface_and_the_model_serves_learn_policy() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = simulate(d);
    let o = nullspace(
        &[
            "learn-constraint",
            "t33.npz",
            "--method",
            "forced",
            "--task-features",
            "fk",
            "--phi",
            "axes",
            "--out",
            "m.json",
        ],
        d,
    );
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for word in ["forced on U_full with task features fk (R = 10)", "(whitened, of h hᵀ)", "NPPE", "(auto)"] {
        assert!(stdout.contains(word), "missing '{word}' in\n{stdout}");
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("m.json")).unwrap()).unwrap();
    assert_eq!(json["robot"]["name"], "lwr3");
    let groups = json["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 8);
    for g in groups {
        assert_eq!(g["method"], "forced-action");
        assert_eq!(g["dim"], 3, "S from the spectrum {:?}", g["eigenvalues"]);
        assert_eq!(g["eigenvalues"].as_array().unwrap().len(), 9 + 10);
    }
    let e = worst_nppe(&d.join("m.json"), &data);
    assert!(e < 1e-10, "forced fk: worst NPPE {e}");
    // The plain closed form on the same full actions is wrong.
    let mut full = data.clone();
    full.u = data.u_full.clone().unwrap();
    write_npz(&full, &d.join("full.npz")).unwrap();
    let o = nullspace(&["learn-constraint", "full.npz", "--phi", "axes", "--dim", "3", "--out", "plain.json"], d);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let plain = worst_nppe(&d.join("plain.json"), &data);
    assert!(plain > 1e-3, "the plain closed form on U_full should be wrong: {plain}");
    // The forced-action model file serves LWCP.
    let o = nullspace(
        &["learn-policy", "t33.npz", "--method", "lwcp", "--constraint-model", "m.json", "--out", "p.json"],
        d,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(d.join("p.json").is_file());
}

#[test]
fn task_features_from_the_file_give_the_same_constraint() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = simulate(d);
    let idx = data.groups()[&2].clone();
    let sub = data.subset(&idx);
    let (r, phi_b) =
        TaskFeatures::Fk.evaluate(&sub.x, sub.p, sub.q, Some(&nullspace::robot::Robot::lwr3()), None).unwrap();
    write_group(&d.join("g.npz"), &data, &idx, &[("Phi_b", vec![idx.len(), r], &phi_b)]);
    let o = nullspace(
        &[
            "learn-constraint",
            "g.npz",
            "--method",
            "forced",
            "--task-features",
            "data",
            "--phi",
            "data",
            "--out",
            "g.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("task features data (R = 10)"));
    // The file holds no labels, so its one group is 0.
    let e = worst_nppe(&d.join("g.json"), &read_npz(&d.join("g.npz")).unwrap());
    assert!(e < 1e-10, "forced with the file's Phi_b: NPPE {e}");
}

#[test]
fn learn_with_task_features_takes_recordings_as_full_actions() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = simulate(d);
    // What a recording gives: velocities are the full actions.
    let mut full = data.clone();
    full.u = data.u_full.clone().unwrap();
    full.u_full = None;
    write_npz(&full, &d.join("rec.npz")).unwrap();
    let learn = |file: &str, out: &str, extra: &[&str]| {
        let mut args = vec!["learn", file, "--robot", "lwr3", "--jacobian", "axes", "--out", out];
        args.extend_from_slice(extra);
        let o = nullspace(&args, d);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(out).join("report.json")).unwrap()).unwrap();
        (text(&o.stdout), report)
    };
    let (stdout, forced) = learn("rec.npz", "forced", &["--task-features", "fk"]);
    assert!(stdout.contains("full actions") && stdout.contains("Ñ u_full"), "{stdout}");
    assert_eq!(forced["task_features"], "fk");
    let e = worst_nppe(&d.join("forced/constraint.json"), &data);
    assert!(e < 1e-10, "learn --task-features fk: worst NPPE {e}");
    // The policy learnt from Ñ u_full is the one learnt from the true null-space actions.
    let (_, truth) = learn("t33.npz", "truth", &[]);
    assert!(truth.get("task_features").is_none());
    for key in ["training_constrained_error", "training_ncce"] {
        let (a, b) = (forced["policy"][key].as_f64().unwrap(), truth["policy"][key].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-8 * b.abs(), "{key}: {a} from full actions, {b} from null-space actions");
    }
    // Without the flag the same recording gives a wrong constraint.
    let (_, _) = learn("rec.npz", "plain", &["--dim", "3"]);
    let plain = worst_nppe(&d.join("plain/constraint.json"), &data);
    assert!(plain > 1e-3, "plain learn on full actions: NPPE {plain}");
}

/// Runs `args` and asserts a failure: exit code 2, one line on stderr containing every `what`,
/// and no file `out` written.
fn fails(dir: &Path, args: &[&str], out: &str, what: &[&str]) {
    let o = nullspace(args, dir);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    assert!(lines[0].starts_with("error: "), "{}", lines[0]);
    for w in what {
        assert!(lines[0].contains(w), "'{}' lacks '{w}'", lines[0]);
    }
    assert!(!dir.join(out).exists(), "{out} written despite: {err}");
}

#[test]
fn every_bad_input_is_one_line_exit_2_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = simulate(d);
    let lc = |extra: &[&str]| {
        let mut a = vec!["learn-constraint", "t33.npz", "--out", "m.json"];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |args: Vec<String>, what: &[&str]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        fails(d, &a, "m.json", what)
    };
    run(lc(&["--method", "forced", "--task-features", "fkk"]), &["unknown task features 'fkk'", "constant"]);
    run(lc(&["--method", "forced"]), &["--method forced needs --task-features"]);
    run(lc(&["--task-features", "fk"]), &["--task-features", "--method closed-form"]);
    run(lc(&["--method", "forced", "--task-features", "data"]), &["Phi_b"]);
    run(lc(&["--method", "forced", "--task-features", "fk", "--robot", "ur5"]), &["fk", "6 joints", "Q = 7"]);
    run(lc(&["--method", "forced", "--task-features", "fk", "--phi", "rbf:5"]), &["RBF"]);
    run(lc(&["--method", "forced", "--task-features", "fk", "--phi", "axes", "--dim", "9"]), &["S = 9"]);
    // No U_full in the file.
    let mut no_full = data.clone();
    no_full.u_full = None;
    write_npz(&no_full, &d.join("nofull.npz")).unwrap();
    fails(
        d,
        &["learn-constraint", "nofull.npz", "--method", "forced", "--task-features", "fk", "--out", "m.json"],
        "m.json",
        &["nofull.npz", "'U_full'"],
    );
    // Too few samples for T + R = 9 + 10 rows; a Phi_b of the wrong length.
    let idx: Vec<usize> = (0..15).collect();
    write_group(&d.join("few.npz"), &data, &idx, &[("Phi_b", vec![15, 2], &[0.5; 30])]);
    fails(
        d,
        &["learn-constraint", "few.npz", "--method", "forced", "--task-features", "fk", "--out", "m.json"],
        "m.json",
        &["15 samples", "T + R = 9 + 10"],
    );
    write_group(&d.join("badb.npz"), &data, &idx, &[("Phi_b", vec![5, 3], &[0.5; 15])]);
    fails(
        d,
        &["learn-constraint", "badb.npz", "--method", "forced", "--task-features", "data", "--out", "m.json"],
        "m.json",
        &["'Phi_b'", "[5, 3]", "[15, R]"],
    );
    // learn: fk without a robot, the data features, an unknown name, too few samples.
    let learn = |extra: &[&str]| {
        let mut a = vec!["learn", "t33.npz", "--out", "model"];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run_learn = |args: Vec<String>, what: &[&str]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        fails(d, &a, "model", what)
    };
    run_learn(learn(&["--task-features", "fk"]), &["fk", "--robot"]);
    run_learn(learn(&["--task-features", "data", "--robot", "lwr3"]), &["'data'", "learn-constraint"]);
    run_learn(learn(&["--task-features", "joints"]), &["unknown task features 'joints'"]);
    run_learn(learn(&["--task-features", "fk", "--state-dependent", "rbf:3"]), &["RBF"]);
    fails(
        d,
        &["learn", "few.npz", "--robot", "lwr3", "--jacobian", "axes", "--task-features", "fk", "--out", "model"],
        "model",
        &["few.npz", "15 samples", "T + R = 9 + 10"],
    );
}
