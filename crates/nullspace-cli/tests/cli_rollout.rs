//! `nullspace rollout`: a learnt policy in closed loop under a wiping surface beside the true
//! policy. The true policy's rollout is checked against the demonstration it reproduces, the
//! selected model's against the targets, and bad input gives one-line errors.

use nullspace::data::npz::read_array;
use serde_json::Value;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_learnt_policy_drives_the_arm_beside_the_true_one() {
    let tmp = tempfile::tempdir().unwrap();
    let demo = tmp.path().join("demo");
    let o = nullspace(&["demo", "--out", demo.to_str().unwrap(), "--seed", "3", "--steps", "80", "--no-plots"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(demo.join("report.json")).unwrap()).unwrap();
    let held = report["setting"]["held_out"].as_i64().unwrap();
    let surface = format!("random:3:{held}");
    let out = tmp.path().join("r.npz");
    let json = tmp.path().join("r.json");
    let policy = demo.join("policy-auto.json");
    let o = nullspace(&[
        "rollout",
        policy.to_str().unwrap(),
        "--surface",
        &surface,
        "--steps",
        "80",
        "--out",
        out.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("mean distance to the true path"), "{stdout}");
    // From q0 under the demo's held-out surface, the true policy retraces the held-out
    // demonstration, and the learnt policy's path is the demo's reproduction: the same numbers.
    let (shape, q) = read_array(&out, "true_q").unwrap();
    assert_eq!(shape, vec![1, 81, 7]);
    let (_, demo_q) = read_array(&demo.join("rollouts.npz"), "true_q").unwrap();
    assert_eq!(q, demo_q);
    let (_, auto_q) = read_array(&demo.join("rollouts.npz"), "auto_q").unwrap();
    assert_eq!(read_array(&out, "q").unwrap().1, auto_q);
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["format"], "nullspace-rollout");
    assert_eq!(s["finished"], 1);
    let rollouts = report["reproduction"]["rollouts"].as_array().unwrap();
    let from_demo = rollouts.iter().find(|r| r["policy"] == "auto").unwrap();
    assert_eq!(s["runs"][0]["metrics"], from_demo["metrics"]);

    // several starts: given ones and drawn ones, one row each
    let o = nullspace(&[
        "rollout",
        policy.to_str().unwrap(),
        "--surface",
        "5,-8,0.1,0.05",
        "--start",
        "0,0,0,1.5708,0,-1.5708,0",
        "--start-poses",
        "ready:2",
        "--seed",
        "9",
        "--steps",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(read_array(&out, "surface").unwrap().0, vec![3, 31, 3]);
    assert!(tmp.path().join("r.png").exists(), "the plot is drawn next to --out by default");

    // With the learnt Ñ of a demonstrated surface (the demo's constraint model, closed form on
    // noise-free data, which recovers the surface's Λ): the executed null-space actions leak
    // nothing into the true constrained directions and the path is the one driven with the true N.
    let trained = (0..8).find(|&l| l != held).unwrap();
    let surface = format!("random:3:{trained}");
    let run = |extra: &[&str], json: &std::path::Path| -> Value {
        let mut a = vec!["rollout", policy.to_str().unwrap(), "--surface", &surface, "--steps", "80"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--out", out.to_str().unwrap(), "--json", json.to_str().unwrap()]);
        let o = nullspace(&a);
        assert!(o.status.success(), "{}", text(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
    };
    let plot = tmp.path().join("paths.png");
    let true_n = run(&["--no-plot"], &json);
    let constraint = demo.join("constraint.json");
    let learnt_json = tmp.path().join("learnt.json");
    let learnt = run(&["--constraint", constraint.to_str().unwrap(), "--plot", plot.to_str().unwrap()], &learnt_json);
    assert!(plot.exists());
    assert_eq!(learnt["group"], trained);
    assert!(true_n["group"].is_null() && true_n["constraint"].is_null());
    let (a, b) = (&true_n["runs"][0]["metrics"], &learnt["runs"][0]["metrics"]);
    assert!(a["null_space_leak"].as_f64().unwrap() < 1e-10, "{a}");
    assert!(b["null_space_leak"].as_f64().unwrap() < 1e-8, "{b}");
    for k in ["mean_to_true_mm", "contact_mm", "orthogonality_deg", "radius_mm"] {
        let (x, y) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
        assert!((x - y).abs() < 1e-3 * (1.0 + x.abs()), "{k}: true N {x}, learnt Ñ {y}");
    }
    assert!(text(&nullspace(&["rollout", "--help"]).stdout).contains("--constraint"));
}

#[test]
fn bad_input_is_one_line_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let demo = tmp.path().join("demo");
    let o = nullspace(&["demo", "--out", demo.to_str().unwrap(), "--steps", "20", "--surfaces", "3", "--no-plots"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let policy = demo.join("policy-lwcp.json");
    let p = policy.to_str().unwrap();
    let out = tmp.path().join("r.npz");
    let o2 = out.to_str().unwrap();
    let data = demo.join("data.npz");
    let constraint = demo.join("constraint.json");
    let c = constraint.to_str().unwrap();
    // a constraint model of a 6-joint arm: one identity-feature group
    let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&constraint).unwrap()).unwrap();
    m["q"] = 6.into();
    let mut g = m["groups"][0].clone();
    g["phi"] = "identity".into();
    g["t"] = 6.into();
    g["dim"] = 1.into();
    g["lambda"] = serde_json::json!([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]);
    g["eigenvalues"] = serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    m["groups"] = serde_json::json!([g]);
    let six = tmp.path().join("q6.json");
    std::fs::write(&six, m.to_string()).unwrap();
    let q6 = six.to_str().unwrap();
    // a group whose Φ_A came with its data, with 6 rows: the surface's has 9
    let mut g6 = g.clone();
    g6["phi"] = "data".into();
    m["q"] = 7.into();
    m["groups"] = serde_json::json!([g6]);
    let t6_file = tmp.path().join("t6.json");
    std::fs::write(&t6_file, m.to_string()).unwrap();
    let t6 = t6_file.to_str().unwrap();
    for (args, needle) in [
        (vec!["rollout", p, "--surface", "1,2,3", "--out", o2], "surface '1,2,3'"),
        (vec!["rollout", p, "--surface", "random:x:1", "--out", o2], "seed"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--start", "0,0,0", "--out", o2], "7 joints"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--start", "0,0,0,a,0,0,0", "--out", o2], "'a'"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--start-poses", "ready:0", "--out", o2], "--start-poses"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--start-poses", "near:3", "--out", o2], "near"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--steps", "1", "--out", o2], "--steps"),
        (vec!["rollout", "missing.json", "--surface", "0,0,0,0", "--out", o2], "missing.json"),
        (vec!["rollout", data.to_str().unwrap(), "--surface", "0,0,0,0", "--out", o2], "policy"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--out", p], "input"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--constraint", "nothere.json", "--out", o2], "nothere.json"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--constraint", c, "--out", o2], "--group"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--constraint", c, "--group", "7", "--out", o2], "no group 7"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--group", "0", "--out", o2], "--constraint"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--constraint", q6, "--out", o2], "Q = 7"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--constraint", t6, "--out", o2], "t6.json"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--plot", "r.svg", "--out", o2], "PNG"),
        (vec!["rollout", p, "--surface", "0,0,0,0", "--start", "0,0,0,0,0,0,0,0", "--out", o2], "7 joints"),
    ] {
        let r = nullspace(&args);
        let e = text(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.starts_with("error: ") && e.trim().lines().count() == 1 && e.contains(needle), "{args:?}: {e}");
        assert!(!out.exists() && !tmp.path().join("r.png").exists(), "{args:?} wrote the output");
    }
}
