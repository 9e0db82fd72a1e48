//! `nullspace simulate`: what it writes and prints, and how it refuses bad input.

use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn writes_the_dataset_and_says_what_it_made() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("wipe.npz");
    let o = nullspace(&["simulate", "table-3.2", "--out", out.to_str().unwrap(), "--seed", "3", "--noise", "2"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("1200 samples") && stdout.contains("8 constraint groups"), "{stdout}");
    assert!(stdout.contains("P = 9") && stdout.contains("Q = 7") && stdout.contains("T = 9"), "{stdout}");
    assert!(stdout.contains("2% policy") && stdout.contains("simulated in"), "{stdout}");
    let d = nullspace::data::npz::read_npz(&out).unwrap();
    assert_eq!((d.len(), d.p, d.q, d.phi_rows()), (1200, 9, 7, Some(9)));
    assert!(d.u_full.is_some() && d.pi.is_some() && d.n.is_some());
    assert_eq!(d.groups().len(), 8);
    // The same command again gives the same bytes.
    let again = dir.path().join("again.npz");
    let o = nullspace(&["simulate", "table-3.2", "--out", again.to_str().unwrap(), "--seed", "3", "--noise", "2"]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn options_shape_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f38.npz");
    let o = nullspace(&[
        "simulate",
        "fig-3.8",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "rx, ry, rz",
        "--poses",
        "3",
        "--trajectories",
        "2",
        "--steps",
        "5",
        "--noise",
        "10",
        "--noise-kind",
        "observation",
        "--robot",
        "ur5",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let d = nullspace::data::npz::read_npz(&out).unwrap();
    assert_eq!((d.len(), d.p, d.q, d.phi_rows()), (3 * 2 * 5, 6, 6, Some(6)));
    assert!(d.labels.constraint.iter().all(|&c| c == 1));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("robot ur5") && stdout.contains("10% observation"), "{stdout}");
    // A robot file.
    let arm = Path::new(env!("CARGO_MANIFEST_DIR")).join("../nullspace/presets/lwr3.toml");
    let out2 = dir.path().join("t.npz");
    let o = nullspace(&[
        "simulate",
        "fig-3.6",
        "--out",
        out2.to_str().unwrap(),
        "--robot",
        arm.to_str().unwrap(),
        "--poses",
        "1",
        "--trajectories",
        "1",
        "--steps",
        "2",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(nullspace::data::npz::read_npz(&out2).unwrap().len(), 5 * 2);
}

/// Runs `args` with `--out` in a fresh directory; expects exit 2, one line on stderr naming
/// `needle`, and no output file.
fn refuses(args: &[&str], needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.npz");
    let mut all: Vec<&str> = vec!["simulate"];
    all.extend_from_slice(args);
    let out_s = out.to_str().unwrap().to_string();
    if !args.contains(&"--out") {
        all.extend_from_slice(&["--out", &out_s]);
    }
    let o = nullspace(&all);
    let stderr = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: not one line: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: '{needle}' not in: {stderr}");
    assert!(!out.exists(), "{args:?}: left an output file");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{args:?}: left a file behind");
}

#[test]
fn bad_input_is_one_line_exit_2_and_no_file() {
    refuses(&["fig-3.9"], "unknown recipe 'fig-3.9'");
    refuses(&["fig-3.6", "--set", "x,w"], "'w'");
    refuses(&["table-3.3", "--steps", "0"], "--steps");
    refuses(&["fig-3.8", "--poses", "0"], "--poses");
    refuses(&["table-3.1", "--noise-kind", "loud"], "noise kind 'loud'");
    refuses(&["table-3.1", "--noise", "-3"], "--noise");
    refuses(&["fig-3.8", "--robot", "puma560"], "unknown robot preset");
    let dir = tempfile::tempdir().unwrap();
    let arm = dir.path().join("arm.toml");
    std::fs::write(
        &arm,
        "name = \"two\"\n[[joint]]\nd = 0.1\na = 0.2\nlimit = 1\n[[joint]]\nd = 0\na = 0.3\nalpha = 0\nlimit = 1\n",
    )
    .unwrap();
    refuses(&["fig-3.8", "--robot", arm.to_str().unwrap()], "missing field 'alpha'");
    refuses(&["fig-3.8", "--robot", arm.to_str().unwrap()], "arm.toml");
    refuses(&["table-3.2", "--out", "/nonexistent-dir-for-nullspace/x.npz"], "does not exist");
    refuses(&["table-3.2", "--out", dir.path().to_str().unwrap()], "directory");
}

#[test]
fn help_explains_every_option() {
    let o = nullspace(&["simulate", "--help"]);
    assert!(o.status.success());
    let h = text(&o.stdout);
    for opt in [
        "--out",
        "--seed",
        "--noise",
        "--noise-kind",
        "--set",
        "--poses",
        "--trajectories",
        "--steps",
        "--constraints",
        "--robot",
        "table-3.3",
        "fig-3.6",
    ] {
        assert!(h.contains(opt), "--help lacks {opt}");
    }
}
