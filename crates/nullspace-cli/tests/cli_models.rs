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

/// The `model` line of learn-policy's output: the chosen class and ridge.
fn chosen(out: &str) -> String {
    out.lines().find(|l| l.starts_with("model ")).unwrap_or_else(|| panic!("{out}")).to_string()
}

/// A recording without task points (a CSV Dataset, which cannot hold them) is given them by
/// `--task-points` or `--scene`: selection then chooses exactly what it chooses on the simulated
/// file that carries them, and fits the same parameters; bad specs are one-line errors.
#[test]
fn task_points_from_a_flag_or_a_scene_file_select_as_the_data_files_own() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d.npz");
    let args = ["simulate", "table-3.3", "--poses", "6", "--steps", "30", "--constraints", "4", "--out", p(&data)];
    let (code, _, err) = run(&args);
    assert_eq!(code, Some(0), "{err}");
    let csv = dir.path().join("rec.csv");
    let d = nullspace::data::npz::read_npz(&data).unwrap();
    assert!(d.task_points.is_some());
    nullspace::data::csv::write_csv(&d, &csv).unwrap();
    assert!(nullspace::data::read_dataset(&csv).unwrap().task_points.is_none());
    let learn = |input: &Path, out: &Path, extra: &[&str]| {
        let a = [&["learn-policy", p(input), "--method", "lwcp", "--true-n", "--out", p(out)], extra].concat();
        let (code, stdout, err) = run(&a);
        assert_eq!(code, Some(0), "{extra:?}: {err}");
        let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
        (chosen(&stdout), j)
    };
    let (own, own_j) = learn(&data, &dir.path().join("own.json"), &[]);
    assert!(own.contains("point."), "the wiping data choose a task-point member: {own}");
    // without the map, no task-point member can be a candidate
    let (bare, _) = learn(&csv, &dir.path().join("bare.json"), &[]);
    assert!(!bare.contains("point."), "{bare}");
    let (flag, flag_j) = learn(&csv, &dir.path().join("flag.json"), &["--task-points", "x7,x8:base@0.4,0,0.2"]);
    assert_eq!(flag, own);
    let scene = dir.path().join("scene.json");
    std::fs::write(
        &scene,
        r#"{"task_points": {"columns": [7, 8], "origin": [0.4, 0, 0.2], "axes": [[1, 0, 0], [0, 1, 0]]}}"#,
    )
    .unwrap();
    let (from_scene, scene_j) = learn(&csv, &dir.path().join("scene-pol.json"), &["--scene", p(&scene)]);
    assert_eq!(from_scene, own);
    // the same model: the CSV round trip keeps the numbers to its printed precision
    let theta = |j: &serde_json::Value| -> Vec<f64> {
        j["theta"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
    };
    let (a, b, c) = (theta(&own_j), theta(&flag_j), theta(&scene_j));
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (x, (y, z)) in a.iter().zip(b.iter().zip(&c)) {
        assert!((x - y).abs() <= 1e-6 * scale && (x - z).abs() <= 1e-6 * scale, "{x} {y} {z}");
    }
    let bad_scene = dir.path().join("bad.json");
    std::fs::write(&bad_scene, r#"{"task_points": {"columns": [9], "origin": [0, 0, 0], "axes": [[1, 0, 0]]}}"#)
        .unwrap();
    let pol = dir.path().join("x.json");
    for (extra, says) in [
        (vec!["--task-points", "7,9"], "column 9"),
        (vec!["--task-points", "x7,x8:tool"], "unknown frame 'tool'"),
        (vec!["--task-points", "c_x,c_y"], "'c_x' is not a state column"),
        (vec!["--scene", p(&bad_scene)], "bad.json"),
        (vec!["--scene", "nothere.json"], "nothere.json"),
    ] {
        let a = [&["learn-policy", p(&csv), "--method", "lwcp", "--true-n", "--out", p(&pol)], &extra[..]].concat();
        let (code, _, err) = run(&a);
        assert_eq!(code, Some(2), "{extra:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(says) && err.trim().lines().count() == 1,
            "{extra:?}: {err}"
        );
        assert!(!pol.exists());
    }
}
