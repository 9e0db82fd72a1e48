//! `learn-policy`, `predict`, `evaluate` end to end on a toy dataset with a known answer, and
//! their errors on bad input.

use nalgebra::DMatrix;
use nullspace::data::npz::write_npz;
use nullspace::Dataset;
use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nullspace"))
}

/// A linear policy in 2-D under random 1-D constraints, with Pi and N.
fn toy(n: usize, seed: u64) -> Dataset {
    // a low-discrepancy sequence stands in for random draws (no rand in this crate)
    let mut k = seed * 1000;
    let mut next = || {
        k += 1;
        (k as f64 * 0.618_033_988_749_895).fract()
    };
    let (mut x, mut u, mut pi, mut nn) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let xi: [f64; 2] = [2.0 * next() - 1.0, ((7.0 * next()).fract() * 2.0) - 1.0];
        let th: f64 = std::f64::consts::PI * (13.0 * next()).fract();
        let np = nullspace::linalg::null_space_projection(&DMatrix::from_row_slice(1, 2, &[th.cos(), th.sin()]));
        let p = [-xi[0] + 0.5 * xi[1] + 0.3, 0.2 * xi[0] - 0.8 * xi[1]];
        let ui = &np * nalgebra::DVector::from_column_slice(&p);
        x.extend_from_slice(&xi);
        u.extend_from_slice(ui.as_slice());
        pi.extend_from_slice(&p);
        nn.extend_from_slice(np.transpose().as_slice());
    }
    let mut d = Dataset::from_states_actions(2, 2, x, u).unwrap();
    d.pi = Some(pi);
    d.n = Some(nn);
    d
}

fn run(args: &[&str]) -> (bool, String, String) {
    let o = bin().args(args).output().unwrap();
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn value(out: &str, key: &str) -> f64 {
    let line = out.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key} in {out}"));
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn learn_predict_evaluate_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let (train, test) = (dir.path().join("train.npz"), dir.path().join("test.npz"));
    write_npz(&toy(400, 1), &train).unwrap();
    write_npz(&toy(100, 2), &test).unwrap();
    let pol = dir.path().join("pol.json");
    for method in ["lwcc", "lwcp"] {
        let mut args = vec!["learn-policy", p(&train), "--method", method, "--out", p(&pol), "--scale", "4"];
        if method == "lwcp" {
            args.push("--true-n");
        }
        let (ok, out, err) = run(&args);
        assert!(ok, "{err}");
        assert!(out.contains("local models"), "{out}");
        let (ok, out, err) = run(&["evaluate", p(&pol), p(&test)]);
        assert!(ok, "{err}");
        assert!(
            value(&out, "NUPE") < 1e-8 && value(&out, "NCPE") < 1e-8 && value(&out, "NCCE") < 1e-8,
            "{method}: {out}"
        );
    }
    // the policy file has the documented keys
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&pol).unwrap()).unwrap();
    for k in ["method", "centres", "var", "weights", "B"] {
        assert!(j.get(k).is_some(), "policy file lacks '{k}'");
    }
    assert_eq!(j["B"][0].as_array().unwrap().len(), 2); // Q rows
    assert_eq!(j["B"][0][0].as_array().unwrap().len(), 3); // P + 1 columns
                                                           // predict writes Pi_hat, N×Q, equal to the true policy
    let pred = dir.path().join("pred.npz");
    let (ok, _, err) = run(&["predict", p(&pol), p(&test), "--out", p(&pred)]);
    assert!(ok, "{err}");
    let (shape, a) = nullspace::data::npz::read_array(&pred, "Pi_hat").unwrap();
    assert_eq!(shape, vec![100, 2]);
    let t = toy(100, 2);
    for (i, (got, want)) in a.iter().zip(t.pi.as_ref().unwrap()).enumerate() {
        assert!((got - want).abs() < 1e-6, "sample {}: {got} vs {want}", i / 2);
    }
}

#[test]
fn given_centres_and_normalised_weights() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train.npz");
    write_npz(&toy(300, 3), &train).unwrap();
    let c = dir.path().join("c.csv");
    std::fs::write(&c, "-0.5,-0.5\n0.5,0.5\n-0.5,0.5\n0.5,-0.5\n").unwrap();
    let pol = dir.path().join("pol.json");
    let (ok, out, err) = run(&[
        "learn-policy",
        p(&train),
        "--method",
        "lwcc",
        "--out",
        p(&pol),
        "--centres",
        p(&c),
        "--var",
        "0.3",
        "--normalised-weights",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("local models    4"), "{out}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&pol).unwrap()).unwrap();
    assert_eq!(j["weights"], "normalised");
    assert_eq!(j["var"], 0.3);
}

#[test]
fn bad_input_gives_one_line_errors_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let train = dir.path().join("train.npz");
    write_npz(&toy(100, 4), &train).unwrap();
    let pol = dir.path().join("pol.json");
    let check = |args: &[&str], want: &str| {
        let o = bin().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: expected '{want}' in: {err}");
        assert!(!pol.exists(), "{args:?} left an output file");
    };
    // centres of the wrong width
    let c = dir.path().join("c.csv");
    std::fs::write(&c, "0,0,0\n").unwrap();
    check(
        &["learn-policy", p(&train), "--method", "lwcc", "--out", p(&pol), "--centres", p(&c), "--var", "0.3"],
        "P = 2",
    );
    // every action zero
    let mut z = toy(100, 5);
    z.u.iter_mut().for_each(|v| *v = 0.0);
    let zf = dir.path().join("zero.npz");
    write_npz(&z, &zf).unwrap();
    check(&["learn-policy", p(&zf), "--method", "lwcc", "--out", p(&pol)], "every action is zero");
    // lwcp without projections; unknown method
    check(&["learn-policy", p(&train), "--method", "lwcp", "--out", p(&pol)], "--constraint-model");
    check(&["learn-policy", p(&train), "--method", "ccl", "--out", p(&pol)], "unknown policy-learning method");
    // a policy applied to data of another dimension
    let (ok, _, err) = run(&["learn-policy", p(&train), "--method", "dpl", "--out", p(&pol)]);
    assert!(ok, "{err}");
    let mut other =
        Dataset::from_states_actions(3, 2, vec![0.0, 1.0, 2.0, 1.0, 1.0, 1.0], vec![1.0, 0.0, 0.0, 1.0]).unwrap();
    other.pi = Some(vec![1.0, 0.0, 0.0, 1.0]);
    let of = dir.path().join("other.npz");
    write_npz(&other, &of).unwrap();
    let o = bin().args(["evaluate", p(&pol), p(&of)]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("dimension"));
    let pred = dir.path().join("pred.npz");
    let o = bin().args(["predict", p(&pol), p(&of), "--out", p(&pred)]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!pred.exists());
}

#[test]
fn lwcp_with_a_constraint_model_and_one_missing_a_group() {
    use nullspace::constraint::{ClosedForm, ConstraintEstimator, ConstraintOptions};
    use nullspace::sim::recipe::{simulate, Recipe, RecipeOptions};
    let dir = tempfile::tempdir().unwrap();
    let data = simulate(Recipe::Table32, &RecipeOptions { seed: 2, steps: Some(30), ..Default::default() }).unwrap();
    let df = dir.path().join("wipe.npz");
    write_npz(&data, &df).unwrap();
    let full = dir.path().join("full.json");
    ClosedForm::new(ConstraintOptions::default().dim(Some(3))).fit(&data).unwrap().save(&full).unwrap();
    let pol = dir.path().join("pol.json");
    let (ok, out, err) = run(&[
        "learn-policy",
        p(&df),
        "--method",
        "lwcp",
        "--constraint-model",
        p(&full),
        "--scale",
        "25",
        "--out",
        p(&pol),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("lwcp"), "{out}");
    // a model fitted on groups 0–3 only cannot give Ñ for groups 4–7
    let some: Vec<usize> = (0..data.len()).filter(|&i| data.labels.constraint[i] < 4).collect();
    let part = dir.path().join("part.json");
    ClosedForm::new(ConstraintOptions::default().dim(Some(3))).fit(&data.subset(&some)).unwrap().save(&part).unwrap();
    let pol2 = dir.path().join("pol2.json");
    let o = bin()
        .args(["learn-policy", p(&df), "--method", "lwcp", "--constraint-model", p(&part), "--out", p(&pol2)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no group 4"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!pol2.exists());
}
