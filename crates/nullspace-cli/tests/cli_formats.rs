//! One model world: every command that reads data reads the Dataset as `.npz` and as CSV with
//! the same results, `evaluate` takes a model bundle, and predicted policies are `Pi_hat`.

use nullspace::data::{read_dataset, write_dataset};
use nullspace::sim::{simulate, Recipe, RecipeOptions};
use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The evaluate report without its first argument's name.
fn metrics(out: &str) -> Vec<String> {
    out.lines().filter(|l| ["NUPE", "NCPE", "NCCE", "CCE"].iter().any(|k| l.starts_with(k))).map(String::from).collect()
}

#[test]
fn npz_and_csv_give_the_same_models_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    // CSV files carry no task-point map (docs/simulate.md): compare the two formats without it.
    let d = nullspace::Dataset {
        task_points: None,
        ..simulate(Recipe::Table32, &RecipeOptions { seed: 3, ..Default::default() }).unwrap()
    };
    let (npz, csv) = (dir.path().join("d.npz"), dir.path().join("d.csv"));
    write_dataset(&d, &npz).unwrap();
    write_dataset(&d, &csv).unwrap();
    assert_eq!(read_dataset(&csv).unwrap(), d, "CSV round trip is exact");
    let mut outs = Vec::new();
    for (tag, data) in [("npz", &npz), ("csv", &csv)] {
        let c = dir.path().join(format!("c-{tag}.json"));
        let pol = dir.path().join(format!("p-{tag}.json"));
        run(&["learn-constraint", p(data), "--phi", "axes", "--out", p(&c)]);
        run(&[
            "learn-policy",
            p(data),
            "--method",
            "lwcp",
            "--constraint-model",
            p(&c),
            "--scale",
            "25",
            "--out",
            p(&pol),
        ]);
        let pred = dir.path().join(format!("pred-{tag}.npz"));
        run(&["predict", p(&pol), p(data), "--out", p(&pred)]);
        let ev = run(&["evaluate", p(&pol), p(data)]);
        outs.push((
            std::fs::read(&c).unwrap(),
            std::fs::read(&pol).unwrap(),
            std::fs::read(&pred).unwrap(),
            metrics(&ev),
        ));
    }
    assert!(outs[0] == outs[1], "the .npz and CSV runs differ");
    // predict to CSV: x…, pi_hat… columns holding the same numbers as Pi_hat in the .npz.
    let pol = dir.path().join("p-npz.json");
    let pred_csv = dir.path().join("pred.csv");
    run(&["predict", p(&pol), p(&csv), "--out", p(&pred_csv)]);
    let text = std::fs::read_to_string(&pred_csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 9 + 7);
    assert_eq!((header[9], header[15]), ("pi_hat0", "pi_hat6"));
    let (shape, pi_hat) = nullspace::data::npz::read_array(&dir.path().join("pred-npz.npz"), "Pi_hat").unwrap();
    assert_eq!(shape, [1200, 7]);
    let row1: Vec<f64> = text.lines().nth(1).unwrap().split(',').skip(9).map(|v| v.parse().unwrap()).collect();
    assert_eq!(row1, pi_hat[..7]);
}

#[test]
fn evaluate_takes_a_bundle() {
    let dir = tempfile::tempdir().unwrap();
    let d = simulate(Recipe::Table32, &RecipeOptions { seed: 4, ..Default::default() }).unwrap();
    let csv = dir.path().join("d.csv");
    write_dataset(&d, &csv).unwrap();
    let model = dir.path().join("model");
    run(&["learn", p(&csv), "--robot", "lwr3", "--jacobian", "axes", "--scale", "25", "--out", p(&model)]);
    let from_bundle = run(&["evaluate", p(&model), p(&csv)]);
    let from_policy = run(&["evaluate", p(&model.join("policy.json")), p(&csv)]);
    assert_eq!(metrics(&from_bundle), metrics(&from_policy));
    assert_eq!(metrics(&from_bundle).len(), 4, "{from_bundle}");
}
