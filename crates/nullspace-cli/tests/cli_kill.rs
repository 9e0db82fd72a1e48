//! SIGKILL at random points of `simulate`, `learn` and `demo`, 50 times each: afterwards the
//! output is the old one, the new complete one, or absent (never torn), and once the next run
//! of the same command has finished no temporary is left (docs/robustness.md).

#![cfg(unix)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const KILLS: usize = 50;

fn command(args: &[String], dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_nullspace"));
    c.args(args).current_dir(dir).stdout(Stdio::null()).stderr(Stdio::null());
    c
}

/// Runs to completion; returns the seconds it took.
fn run(args: &[String], dir: &Path) -> f64 {
    let t = Instant::now();
    assert!(command(args, dir).status().unwrap().success(), "{args:?} failed");
    t.elapsed().as_secs_f64()
}

/// The output as file name → bytes (a file: its own name), without the files whose content
/// holds timings (`report.*`).
fn contents(out: &Path) -> Option<BTreeMap<String, Vec<u8>>> {
    let meta = std::fs::symlink_metadata(out).ok()?;
    let mut m = BTreeMap::new();
    if meta.is_file() {
        m.insert(String::new(), std::fs::read(out).unwrap());
        return Some(m);
    }
    for e in std::fs::read_dir(out).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        let bytes = if name.starts_with("report.") { Vec::new() } else { std::fs::read(e.path()).unwrap() };
        m.insert(name, bytes);
    }
    Some(m)
}

fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".nullspace-"))
        .collect()
}

/// Kills `KILLS` runs of the two commands `a` and `b` (alternately, so the old and the new
/// output differ) writing `out` in `dir`, at delays spread over their run time.
fn kill_test(dir: &Path, out: &str, a: &[&str], b: &[&str]) {
    let a: Vec<String> = a.iter().map(|s| s.to_string()).collect();
    let b: Vec<String> = b.iter().map(|s| s.to_string()).collect();
    let path = dir.join(out);
    let span = run(&b, dir).max(run(&a, dir)) * 1.5;
    let ref_a = contents(&path).unwrap();
    run(&b, dir);
    let ref_b = contents(&path).unwrap();
    assert_ne!(ref_a, ref_b, "the two runs must write different outputs");
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut old = &ref_b;
    // How often a kill found the output old / new / absent, and left temporaries.
    let mut seen = [0usize; 4];
    for k in 0..KILLS {
        let (args, new) = if k % 2 == 0 { (&a, &ref_a) } else { (&b, &ref_b) };
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let delay = span * ((seed >> 11) as f64 / (1u64 << 53) as f64);
        let mut child = command(args, dir).spawn().unwrap();
        std::thread::sleep(Duration::from_secs_f64(delay));
        let _ = child.kill();
        let _ = child.wait();
        match contents(&path) {
            None => seen[2] += 1,
            Some(c) if &c == old => seen[0] += 1,
            Some(c) => {
                assert!(&c == new, "run {k}: {out} is neither the old nor the new output");
                seen[1] += 1;
            }
        }
        seen[3] += usize::from(!temporaries(dir).is_empty());
        // The next run of the same command finishes and cleans up after the killed one.
        run(args, dir);
        assert_eq!(&contents(&path).unwrap(), new, "run {k}: the complete run did not write its output");
        let left = temporaries(dir);
        assert!(left.is_empty(), "run {k}: temporaries left after a complete run: {left:?}");
        old = new;
    }
    eprintln!(
        "{out}: after {KILLS} kills old {}, new {}, absent {}; temporaries left by {}",
        seen[0], seen[1], seen[2], seen[3]
    );
    assert!(seen[0] > 0, "no kill interrupted a run: the delays are too long");
}

#[test]
fn a_killed_simulate_leaves_the_old_or_the_new_file() {
    let dir = tempfile::tempdir().unwrap();
    let base = ["simulate", "table-3.2", "--constraints", "2", "--steps", "40", "--out", "s.npz", "--seed"];
    kill_test(dir.path(), "s.npz", &[&base[..], &["1"]].concat(), &[&base[..], &["2"]].concat());
}

#[test]
fn a_killed_learn_leaves_the_old_or_the_new_bundle() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for seed in ["1", "2"] {
        run(
            &[
                "simulate",
                "table-3.2",
                "--constraints",
                "2",
                "--steps",
                "40",
                "--seed",
                seed,
                "--out",
                &format!("s{seed}.npz"),
            ]
            .map(String::from),
            d,
        );
    }
    kill_test(d, "model", &["learn", "s1.npz", "--out", "model"], &["learn", "s2.npz", "--out", "model"]);
}

#[test]
fn a_killed_demo_leaves_the_old_or_the_new_directory() {
    let dir = tempfile::tempdir().unwrap();
    let base = ["demo", "--steps", "20", "--surfaces", "2", "--no-plots", "--out", "demo", "--seed"];
    kill_test(dir.path(), "demo", &[&base[..], &["1"]].concat(), &[&base[..], &["2"]].concat());
}
