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
    ] {
        let r = nullspace(&args);
        let e = text(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.starts_with("error: ") && e.trim().lines().count() == 1 && e.contains(needle), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?} wrote the output");
    }
}
