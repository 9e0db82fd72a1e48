//! `nullspace learn-constraint` and `nullspace reproduce fig-3.6` end to end.

use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A small fig-3.6 file: sets {x} and {x,y} would need two files, so the full recipe, few samples.
fn simulate(dir: &Path, extra: &[&str]) -> String {
    let path = dir.join("d.npz").display().to_string();
    let mut args = vec!["simulate", "fig-3.6", "--out", &path, "--poses", "3", "--trajectories", "3", "--steps", "20"];
    args.extend_from_slice(extra);
    let o = nullspace(&args);
    assert!(o.status.success(), "simulate failed: {}", text(&o.stderr));
    path
}

#[test]
fn learns_every_group_and_writes_a_model() {
    let dir = tempfile::tempdir().unwrap();
    let data = simulate(dir.path(), &[]);
    let out = dir.path().join("m.json");
    let o = nullspace(&["learn-constraint", &data, "--out", out.to_str().unwrap()]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for word in ["group", "samples", "NPOE", "NPPE", "time (s)", "(auto)"] {
        assert!(stdout.contains(word), "missing '{word}' in\n{stdout}");
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let groups = json["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 5);
    for (k, g) in groups.iter().enumerate() {
        assert_eq!(g["constraint"], k as i64);
        assert_eq!(g["dim"], k as i64 + 1, "the set's size, chosen from the spectrum");
        assert_eq!(g["phi"], "data");
        assert_eq!(g["lambda"].as_array().unwrap().len(), k + 1);
    }
    // the robot's Jacobian gives the same dimensions; the model then carries the DH table
    let o =
        nullspace(&["learn-constraint", &data, "--out", out.to_str().unwrap(), "--phi", "jacobian", "--groups", "2"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["robot"]["name"], "lwr3");
    assert_eq!(json["groups"][0]["dim"], 3);
    // baseline behind the same interface
    let o = nullspace(&[
        "learn-constraint",
        &data,
        "--out",
        out.to_str().unwrap(),
        "--method",
        "baseline",
        "--groups",
        "0",
        "--dim",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["groups"][0]["method"], "baseline");
}

#[test]
fn bad_input_is_one_line_naming_the_group_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let data = simulate(dir.path(), &[]);
    let out = dir.path().join("m.json");
    let o_str = out.to_str().unwrap();
    for (args, words) in [
        (vec!["--dim", "6"], vec!["group 0", "S = 6"]),
        (vec!["--dim", "0"], vec!["--dim", "'auto' or a constraint dimension S ≥ 1"]),
        (vec!["--groups", "9"], vec!["group 9", "no samples"]),
        (vec!["--phi", "bogus"], vec!["bogus"]),
        (vec!["--phi", "rbf:0"], vec!["rbf"]),
        (vec!["--method", "magic"], vec!["magic"]),
        (vec!["--phi", "jacobian", "--robot", "ur5"], vec!["group 0", "6 joints"]),
    ] {
        let mut full = vec!["learn-constraint", &data, "--out", o_str];
        full.extend_from_slice(&args);
        let o = nullspace(&full);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with("error: ") && err.trim().lines().count() == 1, "{args:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{args:?}: '{err}' should mention '{w}'");
        }
        assert!(!out.exists(), "{args:?} left an output file");
    }
    let o = nullspace(&["learn-constraint", "missing.npz", "--out", o_str]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn reproduce_fig_3_6_prints_tables_and_writes_the_json() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("f.json");
    let o = nullspace(&[
        "reproduce",
        "fig-3.6",
        "--trials",
        "1",
        "--baseline-samples",
        "600",
        "--json",
        json.to_str().unwrap(),
    ]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for word in [
        "NPPE",
        "NPOE",
        "{x,y,z,rx,ry}",
        "20%",
        "closed-form",
        "baseline",
        "unaffected",
        "time: closed-form fits",
        "baseline fits",
        "(total ",
        "x the closed form's time",
    ] {
        assert!(stdout.contains(word), "missing '{word}' in\n{stdout}");
    }
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["experiment"], "fig-3.6");
    assert_eq!(v["trials"], 1);
    assert!(v["seconds"].as_f64().unwrap() > 0.0);
    let rows = v["rows"].as_array().unwrap();
    // 3 estimators × 2 kinds × 5 sets × 11 levels
    assert_eq!(rows.len(), 3 * 2 * 5 * 11);
    let r = &rows[0];
    for key in ["estimator", "set", "noise_kind", "noise"] {
        assert!(!r[key].is_null(), "row lacks {key}: {r}");
    }
    for key in ["nppe", "npoe", "seconds"] {
        assert!(r[key]["mean"].is_number() && r[key]["std"].is_number(), "row {key}: {r}");
    }
    let cell = |e: &str, kind: &str, set: &str, noise: f64| {
        rows.iter()
            .find(|r| {
                r["estimator"] == e
                    && r["noise_kind"] == kind
                    && r["set"] == set
                    && (r["noise"].as_f64().unwrap() - noise).abs() < 1e-12
            })
            .unwrap_or_else(|| panic!("no row {e} {kind} {set} {noise}"))
            .clone()
    };
    // policy noise leaves the exact estimator exact; 20 % observation noise does not, but stays small
    assert!(cell("closed-form", "policy", "x,y,z", 0.2)["nppe"]["mean"].as_f64().unwrap() < 1e-12);
    let obs = cell("closed-form", "observation", "x,y,z", 0.2)["nppe"]["mean"].as_f64().unwrap();
    assert!(obs > 1e-8 && obs < 3e-2, "{obs}");
}
