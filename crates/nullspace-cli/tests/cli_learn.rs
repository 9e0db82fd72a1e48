//! `nullspace learn` and `nullspace predict MODEL_DIR` end to end: bundles from ROS-bag CSV and
//! Dataset files, predictions, and every kind of bad input (one line, exit code 2, nothing written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn nullspace(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).current_dir(dir).output().unwrap()
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Demonstration `k` of three joints moving in the plane orthogonal to `a_k`: q(t) = N_k W(t),
/// so the velocity N_k Ẇ(t) satisfies the constraint a_kᵀ q̇ = 0 exactly. 50 Hz, ±4 ms jitter.
fn demo_csv(k: usize, glitch_row: Option<usize>) -> String {
    let a = [[1.0, 0.0, 0.0], [0.0, 0.6, 0.8], [0.48, 0.6, 0.64]][k];
    let mut s = String::from("%time,field.header.seq,field.header.frame_id,j1,j2,j3\n");
    for i in 0..200usize {
        let jitter = ((i * 7919 + k * 104729) % 9) as i64 - 4; // deterministic, −4..4 ms
        let ns = 1_700_000_000_000_000_000i64 + i as i64 * 20_000_000 + jitter * 1_000_000;
        let t = (ns - 1_700_000_000_000_000_000) as f64 * 1e-9;
        let w = [(1.3 * t).sin() + 0.2 * t, -(0.9 * t).cos(), 0.5 * t + 0.1 * (2.0 * t).sin()];
        let aw: f64 = (0..3).map(|j| a[j] * w[j]).sum();
        let mut q: Vec<f64> = (0..3).map(|j| w[j] - a[j] * aw).collect();
        if glitch_row == Some(i) {
            q[1] = -q[1] + 3.0;
        }
        s.push_str(&format!("{ns},{i},base,{:?},{:?},{:?}\n", q[0], q[1], q[2]));
    }
    s
}

fn write_demos(dir: &Path) -> Vec<String> {
    (0..3)
        .map(|k| {
            let name = format!("demo{k}.csv");
            std::fs::write(dir.join(&name), demo_csv(k, (k == 1).then_some(77))).unwrap();
            name
        })
        .collect()
}

#[test]
fn learn_from_ros_csv_writes_a_bundle_and_warns_about_glitches() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let demos = write_demos(d);
    let mut args: Vec<&str> = vec!["learn"];
    args.extend(demos.iter().map(|s| s.as_str()));
    args.extend(["--out", "model", "--json", "report.json", "--method", "lwcc"]);
    let o = nullspace(&args, d);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    // The one glitch is found and counted in a one-line warning naming the file and row.
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(warnings[0].contains("demo1.csv") && warnings[0].contains("1 jump(s) at row(s) 79"), "{}", warnings[0]);
    for f in ["bundle.json", "constraint.json", "policy.json", "report.json", "report.txt"] {
        assert!(d.join("model").join(f).is_file(), "missing {f}");
    }

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).unwrap()).unwrap();
    let groups = report["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 3);
    for (k, g) in groups.iter().enumerate() {
        assert_eq!(g["dim"], 1, "demo {k}: one constrained direction");
        assert_eq!(g["samples"], if k == 1 { 199 } else { 200 });
        assert!(g["npoe"].as_f64().unwrap() < 1e-6, "demo {k}: NPOE {}", g["npoe"]);
        assert!(g["file"].as_str().unwrap().ends_with(&format!("demo{k}.csv")));
    }
    assert_eq!(report["normalised_by"], "u");
    assert_eq!(report["policy"]["method"], "lwcc");
    let txt = std::fs::read_to_string(d.join("model/report.txt")).unwrap();
    assert!(txt.contains("state columns: j1, j2, j3") && txt.contains("policy (lwcc"), "{txt}");
    assert!(out.contains("3 groups") && out.contains("chosen by cross-validation"), "{out}");
    // Nothing but the bundle and the report appeared.
    let mut names: Vec<String> =
        std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["demo0.csv", "demo1.csv", "demo2.csv", "model", "report.json"]);
}

#[test]
fn predict_with_a_bundle_gives_policy_and_projections_per_group() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let demos = write_demos(d);
    let mut args: Vec<&str> = vec!["learn"];
    args.extend(demos.iter().map(|s| s.as_str()));
    args.extend(["--out", "model"]);
    assert!(nullspace(&args, d).status.success());
    std::fs::write(d.join("states.csv"), "x0,x1,x2\n0.1,0.2,0.3\n-1,0.5,2\n").unwrap();
    for out in ["pred.csv", "pred.npz"] {
        let o = nullspace(&["predict", "model", "states.csv", "--out", out], d);
        let (so, se) = text(&o);
        assert!(o.status.success(), "{so}\n{se}");
        assert!(d.join(out).is_file());
    }
    let csv = std::fs::read_to_string(d.join("pred.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 3 + 3 + 3 * 9);
    assert_eq!(&header[..7], ["x0", "x1", "x2", "pi_hat0", "pi_hat1", "pi_hat2", "N_g0_0_0"]);
    // Each group's Ñ is the projection onto the plane orthogonal to its a_k: symmetric,
    // idempotent, and it annihilates a_k.
    let a = [[1.0, 0.0, 0.0], [0.0, 0.6, 0.8], [0.48, 0.6, 0.64]];
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        for (g, ak) in a.iter().enumerate() {
            let n = |i: usize, j: usize| v[6 + g * 9 + i * 3 + j];
            for i in 0..3 {
                let na: f64 = (0..3).map(|j| n(i, j) * ak[j]).sum();
                assert!(na.abs() < 1e-4, "group {g}: (N a)_{i} = {na}");
                for j in 0..3 {
                    let nn: f64 = (0..3).map(|k| n(i, k) * n(k, j)).sum();
                    assert!((nn - n(i, j)).abs() < 1e-9 && (n(i, j) - n(j, i)).abs() < 1e-9);
                }
            }
        }
    }
}

#[test]
fn learn_from_a_dataset_file_with_a_robot_file_features_or_rbf() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = nullspace(&["simulate", "fig-3.8", "--poses", "3", "--trajectories", "1", "--out", "sim.npz"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = nullspace(&["learn", "sim.npz", "--robot", "lwr3", "--dim", "3", "--out", "m"], d);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(std::fs::read_to_string(d.join("m/constraint.json")).unwrap().contains("\"robot\""));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("m/report.json")).unwrap()).unwrap();
    assert_eq!(report["groups"].as_array().unwrap().len(), 4);
    assert_eq!(report["normalised_by"], "pi");
    for g in report["groups"].as_array().unwrap() {
        assert!(g["npoe"].as_f64().unwrap() < 1e-12, "{g}");
    }
    // Learning again replaces the bundle in place.
    let o = nullspace(&["learn", "sim.npz", "--robot", "lwr3", "--out", "m", "--method", "lwcc"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    let policy = std::fs::read_to_string(d.join("m/policy.json")).unwrap();
    assert!(policy.contains("lwcc"));
    // Predicting at the simulator's own states (a Dataset .npz will do as STATES).
    let o = nullspace(&["predict", "m", "sim.npz", "--out", "p.npz"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    // Φ_A from the file: prediction then needs Φ_A with the states.
    let o = nullspace(&["learn", "sim.npz", "--dim", "3", "--out", "md"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(nullspace(&["predict", "md", "sim.npz", "--out", "pd.npz"], d).status.success());
    std::fs::write(d.join("s.csv"), "x0,x1,x2,x3,x4,x5,x6\n0,0.1,0,0.2,0,0.3,0\n").unwrap();
    let o = nullspace(&["predict", "md", "s.csv", "--out", "ps.csv"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("must come with Phi_A"), "{:?}", text(&o));
    // A state-dependent constraint from RBF features, whatever Φ_A the file holds.
    let o = nullspace(&["learn", "sim.npz", "--state-dependent", "rbf:4", "--out", "mr"], d);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(nullspace(&["predict", "mr", "s.csv", "--out", "pr.csv"], d).status.success());
}

/// Runs `learn` and asserts a failure: exit code 2, one line on stderr containing every `what`,
/// and no bundle written.
fn fails(dir: &Path, files: &[(&str, String)], extra: &[&str], what: &[&str]) {
    for (name, content) in files {
        std::fs::write(dir.join(name), content).unwrap();
    }
    let mut args = vec!["learn"];
    args.extend(files.iter().map(|(n, _)| *n));
    args.extend(["--out", "model"]);
    args.extend(extra);
    let o = nullspace(&args, dir);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    for w in what {
        assert!(lines[0].contains(w), "'{}' lacks '{w}'", lines[0]);
    }
    assert!(!dir.join("model").exists(), "a bundle was written despite: {err}");
    let leftovers: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn every_bad_input_is_one_line_exit_2_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = demo_csv(0, None);
    let lines: Vec<&str> = good.lines().collect();
    let with = |row: usize, line: &str| {
        let mut l = lines.clone();
        l[row - 1] = line;
        l.join("\n") + "\n"
    };
    // NaN, ragged, non-increasing time, non-numeric, unknown column, no time column.
    fails(d, &[("a.csv", with(10, "1700000000180000000,8,base,nan,1,2"))], &[], &["a.csv", "row 10", "finite"]);
    fails(d, &[("a.csv", with(10, "1700000000180000000,8,base,1,2"))], &[], &["a.csv", "row 10", "ragged"]);
    fails(
        d,
        &[("a.csv", with(10, "1700000000000000000,8,base,1,2,3"))],
        &[],
        &["a.csv", "row 10", "strictly increase"],
    );
    fails(d, &[("a.csv", with(10, "1700000000180000000,8,base,1,x,3"))], &[], &["a.csv", "row 10", "not a number"]);
    fails(d, &[("a.csv", good.clone())], &["--columns", "j1,j9"], &["a.csv", "row 1", "unknown column 'j9'"]);
    fails(d, &[("a.csv", with(1, "when,seq,frame_id,j1,j2,j3"))], &[], &["a.csv", "row 1", "no time stamp column"]);
    // A CSV of neither kind (Dataset columns misnamed): the message names both kinds' columns and
    // what the header holds.
    fails(
        d,
        &[("w.csv", "state0,state1,action0,action1\n1,2,3,4\n2,3,4,5\n".into())],
        &[],
        &["w.csv", "row 1", "no time stamp column", "%time", "x0, x1", "u0, u1", "the header has state0, state1"],
    );
    // Dataset CSV: unknown column; fewer samples than the window; a robot of the wrong size.
    fails(d, &[("b.csv", "x0,u0,speed\n1,2,3\n".into())], &[], &["b.csv", "row 1", "unknown column 'speed'"]);
    fails(d, &[("c.csv", lines[..6].join("\n") + "\n")], &[], &["c.csv", "5 samples", "window needs at least 9"]);
    fails(d, &[("a.csv", good.clone())], &["--robot", "lwr3"], &["7 joints", "3 action columns"]);
    // Too few samples for the constraint of a group: 2 samples but Φ_A = I has T = 3 rows.
    fails(
        d,
        &[("e.csv", "x0,x1,x2,u0,u1,u2\n0,0,0,1,0,0\n1,1,1,0,1,0\n".into())],
        &[],
        &["e.csv", "group 0", "2 samples", "T = 3"],
    );
    // Bad options.
    fails(d, &[("a.csv", good.clone())], &["--window", "8"], &["odd"]);
    fails(d, &[("a.csv", good.clone())], &["--method", "dpl"], &["lwcp or lwcc"]);
    fails(d, &[("a.csv", good.clone())], &["--state-dependent", "rbf:x"], &["rbf:K"]);
    std::fs::write(d.join("a.csv"), &good).unwrap();
    let o = nullspace(&["learn", "a.csv", "--out", "missing/dir/model"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("does not exist"), "{}", text(&o).1);
    assert!(!d.join("missing").exists());
    let o = nullspace(&["learn", "a.csv", "--out", "model", "--json", "nowhere/r.json"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(!d.join("model").exists(), "bundle written although the report cannot be");
    // A missing input file.
    let o = nullspace(&["learn", "absent.csv", "--out", "model"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("absent.csv"));
    // An existing directory that is not a bundle is never overwritten.
    std::fs::create_dir(d.join("keep")).unwrap();
    std::fs::write(d.join("keep/notes.txt"), "mine").unwrap();
    std::fs::write(d.join("ok.csv"), demo_csv(2, None)).unwrap();
    let o = nullspace(&["learn", "ok.csv", "--out", "keep"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("not part of a model bundle (notes.txt)"), "{}", text(&o).1);
    assert_eq!(std::fs::read_to_string(d.join("keep/notes.txt")).unwrap(), "mine");
}

#[test]
fn predict_rejects_bad_states_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("a.csv"), demo_csv(0, None)).unwrap();
    assert!(nullspace(&["learn", "a.csv", "--out", "model"], d).status.success());
    for (states, what) in [
        ("x0,x1\n1,2\n", "bundle was learnt on P = 3"),
        ("x0,x1,x2\n1,nan,2\n", "row 2"),
        ("x0,x1,x2,y\n1,1,2,0\n", "unknown column 'y'"),
    ] {
        std::fs::write(d.join("s.csv"), states).unwrap();
        let o = nullspace(&["predict", "model", "s.csv", "--out", "p.csv"], d);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(what) && err.contains("s.csv"), "{err}");
        assert!(!d.join("p.csv").exists());
    }
}
