//! `learn-policy --model`: selection and task-space models end to end on simulated wiping data,
//! and one-line errors for bad model specs.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into(), String::from_utf8_lossy(&o.stderr).into())
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn auto_selects_a_tool_frame_model_and_bad_specs_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d.npz");
    let args = ["simulate", "table-3.3", "--poses", "6", "--steps", "30", "--constraints", "4", "--out", p(&data)];
    let (code, _, err) = run(&args);
    assert_eq!(code, Some(0), "{err}");
    let pol = dir.path().join("pol.json");
    let (code, out, err) =
        run(&["learn-policy", p(&data), "--method", "lwcp", "--true-n", "--model", "auto", "--out", p(&pol)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("candidates") && out.lines().any(|l| l.starts_with("* task:J=tool")), "{out}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&pol).unwrap()).unwrap();
    assert_eq!((j["format"].as_str(), j["version"].as_u64()), (Some("task-space"), Some(2)));
    let (code, out, err) = run(&["evaluate", p(&pol), p(&data)]);
    assert_eq!(code, Some(0), "{err}");
    let ncpe: f64 =
        out.lines().find(|l| l.starts_with("NCPE")).unwrap().split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(ncpe < 0.05, "{out}");
    // a named member, then bad input
    let named = ["learn-policy", p(&data), "--method", "lwcp", "--true-n", "--out", p(&pol), "--model"];
    let (code, out, err) = run(&[&named[..], &["task:J=tool.xy,y=point.tool.xy,v=rbf:10"]].concat());
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("task:J=tool.xy,y=point.tool.xy,v=rbf:10"), "{out}");
    for (spec, says) in [
        ("task:J=elbow.xy,y=q", "unknown frame 'elbow'"),
        ("task:J=tool.xw,y=q", "unknown Jacobian rows"),
        ("spline:3", "unknown policy model"),
        ("poly:0", "poly:D"),
    ] {
        let (code, _, err) = run(&[&named[..], &[spec]].concat());
        assert_eq!(code, Some(2), "{spec}: {err}");
        assert!(err.starts_with("error: ") && err.contains(says) && err.trim().lines().count() == 1, "{spec}: {err}");
    }
    // a class outside the auto family, by name: the file carries its tag and predicts
    let (code, out, err) = run(&[&named[..], &["poly:2"]].concat());
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("model           poly:2 (ridge"), "{out}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&pol).unwrap()).unwrap();
    assert_eq!((j["format"].as_str(), j["model"]["class"].as_str()), (Some("polynomial"), Some("polynomial")));
    assert_eq!(j["theta"].as_array().unwrap().len(), 7 * 55);
    let (code, out, err) = run(&["evaluate", p(&pol), p(&data)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.lines().any(|l| l.starts_with("NCPE")), "{out}");
    // an arm with another number of joints
    let (code, _, err) = run(&[&named[..], &["task:J=tool.xy,y=q", "--robot", "ur5"]].concat());
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("joints") && err.trim().lines().count() == 1, "{err}");
    // task points the data do not have
    let plain = dir.path().join("plain.npz");
    let d = nullspace::data::npz::read_npz(&data).unwrap();
    let stripped = nullspace::Dataset { task_points: None, ..d };
    nullspace::data::npz::write_npz(&stripped, &plain).unwrap();
    let (code, _, err) = run(&[
        "learn-policy",
        p(&plain),
        "--method",
        "lwcp",
        "--true-n",
        "--out",
        p(&pol),
        "--model",
        "task:J=tool.xy,y=point.tool,v=rbf:5",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("task points") && err.trim().lines().count() == 1, "{err}");
}
