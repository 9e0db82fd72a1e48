//! `nullspace demo`: every promised file exists and parses, the numbers are finite and obey what
//! the methods guarantee, one seed gives the same numbers, and bad options are refused.

use nullspace::constraint::ConstraintModel;
use nullspace::data::npz::{read_array, read_npz};
use nullspace::policy::LocalLinearPolicy;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// Walks the PNG's chunks, checking every CRC; returns (width, height).
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}: not a PNG", path.display());
    let (mut at, mut size, mut idat, mut end) = (8, None, false, false);
    while at + 12 <= b.len() {
        let len = u32::from_be_bytes(b[at..at + 4].try_into().unwrap()) as usize;
        let kind = &b[at + 4..at + 8];
        let body = &b[at + 8..at + 8 + len];
        let crc = u32::from_be_bytes(b[at + 8 + len..at + 12 + len].try_into().unwrap());
        assert_eq!(crc, crc32(&b[at + 4..at + 8 + len]), "{}: bad CRC", path.display());
        match kind {
            b"IHDR" => {
                size = Some((
                    u32::from_be_bytes(body[..4].try_into().unwrap()),
                    u32::from_be_bytes(body[4..8].try_into().unwrap()),
                ))
            }
            b"IDAT" => idat = true,
            b"IEND" => end = true,
            _ => {}
        }
        at += 12 + len;
    }
    assert!(idat && end, "{}: no image data or no end", path.display());
    size.unwrap()
}

/// Every number in `v` is finite (JSON cannot hold NaN: serde writes it as null, so nulls are
/// allowed only where a rollout may fail).
fn assert_finite(v: &Value, at: &str) {
    match v {
        Value::Number(n) => assert!(n.as_f64().unwrap().is_finite(), "{at}"),
        Value::Null => assert!(at.ends_with("error"), "{at} is null"),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| assert_finite(x, &format!("{at}[{i}]"))),
        Value::Object(o) => o.iter().for_each(|(k, x)| assert_finite(x, &format!("{at}.{k}"))),
        _ => {}
    }
}

fn report(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

#[test]
fn the_demo_writes_every_file_and_its_numbers_hold() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let d = dir.to_str().unwrap();
    // A directory holding the user's own files is not replaced: refused before any work.
    let o = nullspace(&["demo", "--out", d, "--seed", "1"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.trim().lines().count() == 1
            && err.contains("holds files that are not part of a demo directory (notes.txt)"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(dir.join("notes.txt")).unwrap(), "mine");
    std::fs::remove_file(dir.join("notes.txt")).unwrap();
    // An empty directory is filled.
    let o = nullspace(&["demo", "--out", d, "--seed", "1"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    // the story first: one line each for the constraint, the thesis' method, the selected model
    let head: Vec<&str> = stdout.lines().take(10).collect();
    for (k, part) in ["nullspace demo", "constraint", "thesis", "", "", "selected", "new surface"].iter().enumerate() {
        assert!(head[k].trim_start().starts_with(part), "line {k}: {}", head[k]);
    }
    for part in [
        "1. Demonstrations",
        "2. Constraint",
        "3. Policy",
        "4. Reproduction",
        "5. Time",
        "LWCP",
        "LWCC",
        "DPL",
        "thesis",
    ] {
        assert!(stdout.contains(part), "missing '{part}' in:\n{stdout}");
    }

    let r = report(&dir);
    assert_finite(&r, "report");
    assert_eq!(r["format"], "nullspace-demo-report");
    // provenance, and the thesis' Table 3.2 labelled: the same numbers as the [mean, std] rows
    assert_eq!(r["software_version"], env!("CARGO_PKG_VERSION"));
    assert!(r["command"].as_array().unwrap().iter().any(|a| a == "demo"), "{}", r["command"]);
    let labelled = r["thesis"].as_array().unwrap();
    let rows = r["thesis_table_3_2"].as_array().unwrap();
    assert_eq!(labelled.len(), 3 * rows.len());
    for (k, v) in labelled.iter().enumerate() {
        let row = &rows[k / 3];
        assert_eq!(v["method"], row["method"]);
        assert_eq!(v["metric"], ["nupe", "ncpe", "ncce"][k % 3]);
        assert_eq!(v["mean"], row["values"][k % 3][0]);
        assert_eq!(v["std"], row["values"][k % 3][1]);
    }
    let held = r["setting"]["held_out"].as_i64().unwrap();
    let files: Vec<&str> = r["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    for f in [
        "data.npz",
        "constraint.json",
        "policy-lwcp.json",
        "policy-lwcc.json",
        "policy-dpl.json",
        "policy-auto.json",
        "rollouts.npz",
        "report.json",
        "tool-path.png",
        "control.png",
        "errors.png",
        "spectrum.png",
    ] {
        assert!(files.contains(&f) && dir.join(f).is_file(), "{f}");
    }
    assert_eq!(png_size(&dir.join("tool-path.png")), (1230, 860));
    assert_eq!(png_size(&dir.join("spectrum.png")), (1330, 700));
    assert_eq!(png_size(&dir.join("control.png")), (1230, 860));
    assert_eq!(png_size(&dir.join("errors.png")), (1330, 650));
    // no temporary file is left behind
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().starts_with('.')));

    // The demonstrations: 8 surfaces × 150 steps from q0, x = (q, c).
    let data = read_npz(&dir.join("data.npz")).unwrap();
    assert_eq!((data.len(), data.p, data.q, data.groups().len()), (1200, 9, 7, 8));

    // Constraints: one per training surface, S = 3 given. Noise-free data satisfy Λ Φ_A u = 0
    // exactly, so the rows found span directions D does not see: Ñ u = u for every sample
    // (NPOE at rounding level); where the fourth eigenvalue stands clear of rounding, D's null
    // space is exactly the true row space and Λ̃ is Λ up to rotation.
    let model = ConstraintModel::load(&dir.join("constraint.json")).unwrap();
    assert_eq!(model.groups.len(), 7);
    assert!(model.groups.iter().all(|g| g.constraint != held && g.dim == 3));
    for c in r["constraints"].as_array().unwrap() {
        let mu: Vec<f64> = c["eigenvalues"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert!(mu.windows(2).all(|w| w[0] <= w[1]), "eigenvalues ascend");
        assert!(c["npoe"].as_f64().unwrap() < 1e-10, "{c}");
        if mu[3] > 1e-12 * mu[8] {
            assert!(c["subspace_error"].as_f64().unwrap() < 1e-3, "{c}");
            assert!(c["nppe"].as_f64().unwrap() < 1e-6, "{c}");
        }
    }

    // Policies: three methods on the same receptive fields, evaluated on the held-out surface.
    let pols: Vec<LocalLinearPolicy> = ["lwcp", "lwcc", "dpl"]
        .iter()
        .map(|m| LocalLinearPolicy::load(&dir.join(format!("policy-{m}.json"))).unwrap())
        .collect();
    assert!(pols.iter().all(|p| p.fields == pols[0].fields && p.p() == 9 && p.q == 7));
    assert_eq!(r["fields"]["models"].as_u64().unwrap() as usize, pols[0].models());
    let rows = r["policies"].as_array().unwrap();
    assert_eq!(rows.iter().map(|p| p["method"].as_str().unwrap()).collect::<Vec<_>>(), ["lwcp", "lwcc", "dpl", "auto"]);
    // the selected model: a tool-frame task-space member (from the wiping data alone), its file
    // loads and predicts what the report scored
    let auto = nullspace::policy::Policy::load(&dir.join("policy-auto.json")).unwrap();
    let sel = r["selection"]["model"].as_str().unwrap();
    assert!(sel.starts_with("task:J=tool") && auto.describe() == sel && rows[3]["model"] == sel, "{sel}");
    let cands = r["selection"]["candidates"].as_array().unwrap();
    let best = cands.iter().map(|c| c["score"].as_f64().unwrap()).fold(f64::INFINITY, f64::min);
    assert!(r["selection"]["score"].as_f64().unwrap() <= best * 1.02);
    for p in rows {
        assert_eq!(p["test_samples"], 150);
        // N is a projection, so ‖Nπ − Nπ̃‖ ≤ ‖π − π̃‖: NCPE never exceeds NUPE
        assert!(p["ncpe"].as_f64().unwrap() <= p["nupe"].as_f64().unwrap() * (1.0 + 1e-12), "{p}");
    }

    // Reproduction. The true policy's rollout under the held-out surface is the held-out
    // demonstration itself (noise-free): the same joint angles at every step.
    let (shape, tq) = read_array(&dir.join("rollouts.npz"), "true_q").unwrap();
    assert_eq!(shape, vec![151, 7]);
    let idx = &data.groups()[&held];
    for (k, &i) in idx.iter().enumerate() {
        for j in 0..7 {
            assert!((tq[k * 7 + j] - data.x(i)[j]).abs() < 1e-12, "step {k} joint {j}");
        }
    }
    let rollouts = r["reproduction"]["rollouts"].as_array().unwrap();
    assert_eq!(rollouts.len(), 5);
    assert_eq!(rollouts[0]["metrics"]["rms_to_true_mm"].as_f64(), Some(0.0));
    // the selected model wipes the new surface, far closer to the true path than the local
    // models that extrapolate there (from 7 demonstrations, each one trajectory from q0, its
    // radius is near the true policy's, not within the generalise experiment's 10 %)
    let m = |k: usize, f: &str| rollouts[k]["metrics"][f].clone();
    assert_eq!(rollouts[4]["policy"], "auto");
    assert_eq!(m(4, "wipes"), true, "{}", rollouts[4]["metrics"]);
    assert!(m(4, "radius_error").as_f64().unwrap() < 0.25, "{}", rollouts[4]["metrics"]);
    assert!(m(4, "mean_to_true_mm").as_f64().unwrap() < 0.5 * m(1, "mean_to_true_mm").as_f64().unwrap());
    let (_, t0) = read_array(&dir.join("rollouts.npz"), "true_tool").unwrap();
    for ro in rollouts {
        let Some(m) = ro["metrics"].as_object() else { continue };
        // Whatever π̃ does in the null space, A⁺b drives the surface residual down as e^(−2t)
        // (from ~400 mm at q0); explicit Euler leaves a drift of order dt²‖u‖² per step that this
        // feedback balances: sub-millimetre for the true policy, a few mm at most for fast paths.
        assert!(m["final_off_surface_mm"].as_f64().unwrap() < 5.0, "{m:?}");
        // every rollout starts from q0
        let name = ro["policy"].as_str().unwrap();
        let (_, t) = read_array(&dir.join("rollouts.npz"), &format!("{name}_tool")).unwrap();
        assert_eq!(&t[..3], &t0[..3]);
        assert_eq!(ro["tool_path"].as_array().unwrap().len(), 151);
    }

    // The control: under a demonstrated surface, LWCP executes A⁺b + Ñπ̃ with Ñπ̃ fitted to the
    // demonstrated u = Nπ (Ñ = N here), and DPL fits u itself, so both retrace the demonstration
    // (to their fit error, far below the 100 mm wiping radius). LWCC only fits ûᵀπ̃ = ‖u‖, which
    // leaves Nπ̃ free across û: no such guarantee, so it is not asserted.
    let control = r["reproduction"]["control"].as_array().unwrap();
    for c in control.iter().filter(|c| c["policy"] != "lwcc") {
        assert_eq!(c["finished"], 7, "{c}");
        assert!(c["max_rms_to_true_mm"].as_f64().unwrap() < 50.0, "{c}");
    }

    // The same seed again, into the same directory: the same files and numbers (timings aside).
    let first = std::fs::read(dir.join("data.npz")).unwrap();
    let policy = std::fs::read(dir.join("policy-lwcp.json")).unwrap();
    let o = nullspace(&["demo", "--out", d, "--seed", "1", "--no-plots"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(dir.join("data.npz")).unwrap(), first);
    assert_eq!(std::fs::read(dir.join("policy-lwcp.json")).unwrap(), policy);
    let mut again = report(&dir);
    let mut before = r.clone();
    for v in [&mut again, &mut before] {
        let o = v.as_object_mut().unwrap();
        for k in ["timings", "total_seconds", "files", "command"] {
            o.remove(k);
        }
    }
    assert_eq!(again, before);
}

#[test]
fn small_noisy_runs_and_options_work() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("fresh");
    let o = nullspace(&[
        "demo",
        "--out",
        d.to_str().unwrap(),
        "--steps",
        "40",
        "--surfaces",
        "4",
        "--held-out",
        "2",
        "--noise",
        "5",
        "--noise-kind",
        "observation",
        "--dim",
        "auto",
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let r = report(&d);
    assert_finite(&r, "report");
    assert_eq!(r["setting"]["held_out"], 2);
    assert_eq!(r["setting"]["dim_given"], false);
    assert_eq!(r["constraints"].as_array().unwrap().len(), 3);
    assert!(!d.join("tool-path.png").exists() && !d.join("spectrum.png").exists());
    let data = read_npz(&d.join("data.npz")).unwrap();
    assert_eq!(data.len(), 160);
    // observation noise: the recorded actions leave the null space, so u ≠ Nπ
    let i = 0;
    let n = data.projection(i).unwrap();
    let pi = nalgebra::DVector::from_column_slice(data.pi(i).unwrap());
    assert!((n * pi - nalgebra::DVector::from_column_slice(data.u(i))).norm() > 0.0);
}

#[test]
fn bad_options_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = tmp.path().join("o");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--steps", "5"], "--steps"),
        (vec!["--surfaces", "1"], "--surfaces"),
        (vec!["--held-out", "8"], "--held-out"),
        (vec!["--noise", "-1"], "--noise"),
        (vec!["--noise-kind", "sensor"], "sensor"),
        (vec!["--dim", "0"], "--dim"),
        (vec!["--dim", "9"], "from 1 to 8"),
        (vec!["--dim", "three"], "'auto' or a constraint dimension"),
        (vec!["--scale", "0"], "--scale"),
    ] {
        let mut a = vec!["demo", "--out", o];
        a.extend(&args);
        let r = nullspace(&a);
        assert_eq!(r.status.code(), Some(2), "{args:?}");
        let e = text(&r.stderr);
        assert!(e.starts_with("error: ") && e.contains(needle) && e.lines().count() == 1, "{args:?}: {e}");
        assert!(!out.exists(), "{args:?} created the output directory");
    }
    let r = nullspace(&["demo", "--out", file.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(text(&r.stderr).contains("not a directory"));
}

#[test]
fn the_demo_runs_on_another_arm_in_its_scene() {
    // the Franka Panda preset (a URDF, 7 joints) in its own scene: the demonstrations start from
    // the scene's ready pose, the constraints are learnt as on the LWR-III, and the true policy
    // wipes the held-out surface
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("panda");
    let o = nullspace(&["demo", "--robot", "panda", "--out", d.to_str().unwrap(), "--surfaces", "4", "--no-plots"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("the Franka Panda wipes from q0"), "{}", text(&o.stdout));
    let r = report(&d);
    assert_finite(&r, "report");
    assert_eq!(r["setting"]["robot"], "panda");
    let scene = nullspace::sim::Scene::for_robot(&nullspace::robot::Robot::preset("panda").unwrap()).unwrap();
    let start: Vec<f64> = r["setting"]["start_pose"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(start, scene.start);
    let data = read_npz(&d.join("data.npz")).unwrap();
    assert_eq!((data.q, data.p), (7, 9));
    assert_eq!(data.x(0)[..7], scene.start[..], "the first state is the ready pose");
    for c in r["constraints"].as_array().unwrap() {
        assert!(c["subspace_error"].as_f64().unwrap() < 1e-5, "{c}");
    }
    let truth = &r["reproduction"]["rollouts"][0];
    assert_eq!(truth["policy"], "true");
    assert_eq!(truth["metrics"]["wipes"], true, "{truth}");
    assert!((r["reproduction"]["wiping_radius_mm"].as_f64().unwrap() - scene.radius * 1e3).abs() < 1e-9);
    // a URDF file and a scene file in place of the preset: the same run
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../nullspace/presets/panda.urdf");
    let scene_file = concat!(env!("CARGO_MANIFEST_DIR"), "/../nullspace/presets/panda.scene.toml");
    let e = tmp.path().join("file");
    let args = ["--tip", "panda_hand", "--scene", scene_file, "--surfaces", "4", "--no-plots"];
    let o = nullspace(&[&["demo", "--robot", urdf, "--out", e.to_str().unwrap()][..], &args[..]].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(d.join("data.npz")).unwrap(), std::fs::read(e.join("data.npz")).unwrap());
}
