//! `learn-policy` without `--model` is `--model auto`: on data a linear policy determines exactly
//! (one state direction a thousand times narrower than the other), it prints every candidate,
//! chooses local linear models with the exact solve, and reproduces the actions to rounding;
//! `--model local` chooses its width and cut-off by the same cross-validation and reproduces them
//! too, while `--model local --rtol 1e-3` (the thesis' cut-off, given) does not.

use nullspace::data::{Dataset, Labels};
use nullspace::policy::Policy;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn auto_is_the_default_and_reproduces_an_exact_policy() {
    let n = 200;
    let mut x = Vec::new();
    let mut u = Vec::new();
    for i in 0..n {
        let t = i as f64;
        let s = [(0.37 * t).sin(), 1e-3 * (1.3 * t + 0.4).cos()];
        x.extend_from_slice(&s);
        u.extend_from_slice(&[s[0] + s[1] + 0.5, -2.0 * s[0] + s[1] + 0.25]);
    }
    let mut d = Dataset::from_states_actions(2, 2, x, u).unwrap();
    d.labels = Labels {
        constraint: (0..n as i64).map(|i| i % 4).collect(),
        pose: vec![0; n],
        trajectory: vec![0; n],
        step: (0..n as i64).collect(),
    };
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("d.npz");
    nullspace::data::npz::write_npz(&d, &data).unwrap();
    let pol = tmp.path().join("p.json");
    let err_of = |args: &[&str]| {
        let o = nullspace(args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let p = Policy::load(&pol).unwrap();
        let pred = p.predict_all(&d.x).unwrap();
        (text(&o.stdout), pred.iter().zip(&d.u).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max))
    };
    let (p, dp) = (pol.to_str().unwrap(), data.to_str().unwrap());
    let (out, auto) = err_of(&["learn-policy", dp, "--method", "dpl", "--out", p]);
    let chosen: Vec<&str> = out.lines().filter(|l| l.starts_with('*')).collect();
    assert!(chosen.len() == 1 && chosen[0].contains("local") && chosen[0].contains("rtol 1e-12"), "{out}");
    assert!(out.contains("rbf:20") && out.contains("chosen by cross-validation"), "{out}");
    assert!(auto < 1e-9, "{auto}");
    let (out, local) = err_of(&["learn-policy", dp, "--method", "dpl", "--model", "local", "--out", p]);
    assert!(local < 1e-9, "{local}: {out}");
    let chosen: Vec<&str> = out.lines().filter(|l| l.starts_with('*')).collect();
    assert!(chosen.len() == 1 && chosen[0].contains("rtol 1e-12") && out.contains("local s=4"), "{out}");
    let (_, thesis) =
        err_of(&["learn-policy", dp, "--method", "dpl", "--model", "local", "--rtol", "1e-3", "--out", p]);
    assert!(thesis > 5e-4, "{thesis}");
    // --ridge with --model auto: the regulariser is auto's to choose
    let o = nullspace(&["learn-policy", dp, "--method", "dpl", "--model", "auto", "--ridge", "1e-3", "--out", p]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--ridge fixes the regulariser"));
}
