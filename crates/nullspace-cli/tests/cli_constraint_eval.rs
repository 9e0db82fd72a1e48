//! `learn-constraint` with refinement, `rbf:auto` selection and diagnostics; `evaluate` and
//! `predict` on a constraint model, end to end.

use nullspace::data::npz::{read_array, write_npz};
use nullspace::Dataset;
use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn simulate(dir: &Path) -> String {
    let path = dir.join("d.npz").display().to_string();
    let o = nullspace(&["simulate", "fig-3.6", "--out", &path, "--poses", "3", "--trajectories", "3", "--steps", "20"]);
    assert!(o.status.success(), "simulate failed: {}", text(&o.stderr));
    path
}

#[test]
fn evaluate_and_predict_a_constraint_model() {
    let dir = tempfile::tempdir().unwrap();
    let data = simulate(dir.path());
    let model = dir.path().join("m.json").display().to_string();
    let o = nullspace(&["learn-constraint", &data, "--out", &model]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    for word in ["projection error", "diagnostics:", "clear-cut"] {
        assert!(stdout.contains(word), "missing '{word}' in\n{stdout}");
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert!(json["groups"][0]["objectives"]["refined"].is_number());
    assert_eq!(json["diagnostics"]["groups"].as_array().unwrap().len(), 5);

    let report = dir.path().join("e.json").display().to_string();
    let o = nullspace(&["evaluate", &model, &data, "--json", &report]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("NPOE") && stdout.contains("NPPE") && stdout.contains("all"), "{stdout}");
    let e: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(e["groups"].as_array().unwrap().len(), 5);
    // Noise-free data, exact constraint: both errors at rounding level.
    assert!(e["all"]["npoe"].as_f64().unwrap() < 1e-20 && e["all"]["nppe"].as_f64().unwrap() < 1e-20, "{e}");

    let pred = dir.path().join("p.npz");
    let o = nullspace(&["predict", &model, &data, "--out", pred.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let n = read_array(&pred, "N").unwrap();
    let d = nullspace::data::npz::read_npz(Path::new(&data)).unwrap();
    assert_eq!(n.0, vec![d.len(), 7, 7]);
    // Independent check: Ñ is a symmetric projection and keeps every observed action (u = Nπ lies
    // in the true null space, which the exact Λ̃ reproduces).
    for i in (0..d.len()).step_by(97) {
        let m = nalgebra::DMatrix::from_row_slice(7, 7, &n.1[i * 49..(i + 1) * 49]);
        assert!((&m - m.transpose()).norm() < 1e-10 && (&m * &m - &m).norm() < 1e-10);
        let u = d.u_view(i);
        assert!((&m * u - u).norm() < 1e-8 * (1.0 + u.norm()));
    }
    let labels = read_array(&pred, "constraint").unwrap();
    assert_eq!(labels.1.iter().map(|&l| l as i64).collect::<Vec<_>>(), d.labels.constraint);

    // A model whose Q differs from the data's: one line, exit code 2, no file.
    let other = dir.path().join("other.npz");
    write_npz(&Dataset::from_states_actions(3, 3, vec![0.0; 30], vec![1.0; 30]).unwrap(), &other).unwrap();
    let bad = dir.path().join("bad.npz");
    let o = nullspace(&["predict", &model, other.to_str().unwrap(), "--out", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(text(&o.stderr).trim().lines().count(), 1, "{}", text(&o.stderr));
    assert!(!bad.exists());
    let o = nullspace(&["evaluate", &model, other.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).starts_with("error: "));
}

/// Straight-line demonstrations on the plane z = 0: S = 2 and a warning that it is an upper bound.
#[test]
fn straight_lines_on_a_plane_give_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut x = Vec::new();
    let mut u = Vec::new();
    for i in 0..200 {
        let s = i as f64 * 0.01;
        x.extend([s * 0.8, s * 0.6, 0.0]);
        let v = 1.0 + 0.2 * (i as f64 * 0.3).sin();
        u.extend([0.8 * v, 0.6 * v, 0.0]);
    }
    let path = dir.path().join("line.npz");
    write_npz(&Dataset::from_states_actions(3, 3, x, u).unwrap(), &path).unwrap();
    // With Phi_A = I and with the default for data without Phi_A (rbf:auto).
    for phi in [Some("identity"), None] {
        let out = dir.path().join("l.json");
        let mut args = vec!["learn-constraint", path.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(phi.map(|p| ["--phi", p]).iter().flatten());
        let o = nullspace(&args);
        assert!(o.status.success(), "{phi:?}: {}", text(&o.stderr));
        let stderr = text(&o.stderr);
        assert!(stderr.contains("warning:") && stderr.contains("only 1 of Q = 3"), "{phi:?}: {stderr}");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(json["groups"][0]["dim"], 2, "{phi:?}");
        assert_eq!(json["diagnostics"]["groups"][0]["rank"], 1, "{phi:?}");
        assert!(!json["diagnostics"]["groups"][0]["warnings"].as_array().unwrap().is_empty(), "{phi:?}");
    }
}

/// Without Phi_A the default is rbf:auto: the candidate table and the choice are printed and
/// kept in the model, the constant model among the candidates (its recovery of a constant truth
/// is checked in the library's tests/constraint_refine.rs).
#[test]
fn rbf_auto_is_the_default_without_phi_and_prints_its_candidates() {
    let dir = tempfile::tempdir().unwrap();
    let n: [f64; 3] = [0.3, -0.2, 1.0];
    let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let n = n.map(|v| v / norm);
    let mut x = Vec::new();
    let mut u = Vec::new();
    // Noise from a 64-bit LCG, unrelated to the states.
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut noise = move || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for i in 0..600 {
        let (a, b) = ((i as f64 * 0.618).fract() - 0.5, (i as f64 * 0.414).fract() - 0.5);
        let p = [a, b, -(n[0] * a + n[1] * b) / n[2]];
        let pi = [(2.0 * p[1]).sin() + 0.5, (3.0 * p[0]).cos(), 0.3 + p[2]];
        let d: f64 = (0..3).map(|k| n[k] * pi[k]).sum();
        x.extend(p);
        for k in 0..3 {
            u.push(pi[k] - d * n[k] + 0.02 * noise());
        }
    }
    let path = dir.path().join("plane.npz");
    write_npz(&Dataset::from_states_actions(3, 3, x, u).unwrap(), &path).unwrap();
    let out = dir.path().join("p.json");
    let o = nullspace(&["learn-constraint", path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("Phi_A = rbf:auto") && stdout.contains("model selection") && stdout.contains("<- chosen"),
        "{stdout}"
    );
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let g = &json["groups"][0];
    assert_eq!(g["dim"], 1);
    let sel = &g["selection"];
    let cands = sel["candidates"].as_array().unwrap();
    assert!(cands.len() >= 2);
    assert_eq!(cands[0]["features"], 0, "the constant model comes first");
    // The chosen candidate's score is the lowest, or tied with it and simpler.
    let score = |c: &serde_json::Value| c["refined"].as_f64().unwrap_or_else(|| c["closed_form"].as_f64().unwrap());
    let chosen = sel["chosen"].as_u64().unwrap() as usize;
    let best = cands.iter().map(score).fold(f64::INFINITY, f64::min);
    assert!(cands[..chosen].iter().all(|c| score(c) > best * 1.02) || score(&cands[chosen]) == best);
    let kind = match cands[chosen]["features"].as_u64().unwrap() {
        0 => "identity".to_string(),
        k => format!("rbf:{k}"),
    };
    assert_eq!(g["phi"], kind.as_str());
}
