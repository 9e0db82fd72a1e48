//! Malformed user data and options, as found by `tests/fuzz/fuzz.py`: each class of defect it
//! found has a case here. Every failure is one line `error: …` with exit code 2 (never a panic,
//! 101), leaves no output behind and never overwrites an input; files as numpy, pandas and other
//! tools write them are read like the float64 files `simulate` writes.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).current_dir(dir).output().unwrap()
}

/// Runs a command that must succeed.
fn ok(args: &[&str], dir: &Path) -> String {
    let o = nullspace(args, dir);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{args:?} failed: {err}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs a command that must fail cleanly: exit code 2, one line `error: …` that contains every
/// one of `words`; returns the line.
fn fails(args: &[&str], dir: &Path, words: &[&str]) -> String {
    let o = nullspace(args, dir);
    let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: exit {:?}, stderr: {err}", o.status.code());
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning:")).collect();
    assert!(lines.len() == 1 && lines[0].starts_with("error: "), "{args:?}: not one error line: {err}");
    for w in words {
        assert!(lines[0].contains(w), "{args:?}: '{w}' not in: {err}");
    }
    lines[0].to_string()
}

/// One `.npy` member as numpy writes it (format 1.0): the header dict padded to 64 bytes, then
/// the raw element bytes (written by hand, so the readers are tested against the format itself).
fn npy(descr: &str, fortran: bool, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let shape = match shape {
        [n] => format!("({n},)"),
        s => format!("({})", s.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let order = if fortran { "True" } else { "False" };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// A zip of `.npy` members, stored or deflated (`np.savez` / `np.savez_compressed`).
fn npz(path: &Path, members: &[(&str, Vec<u8>)], deflate: bool) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let method = if deflate { zip::CompressionMethod::Deflated } else { zip::CompressionMethod::Stored };
    let opts = zip::write::SimpleFileOptions::default().compression_method(method);
    for (name, bytes) in members {
        z.start_file(format!("{name}.npy"), opts).unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap();
}

/// Two demonstrations of three joints, each constrained along one axis (u_k = 0 for joint k),
/// 20 samples each, all values small integers: exact in float32 and in every integer type.
/// Returns (X, U, labels), row-major, N = 40, P = Q = 3.
fn integer_data() -> (Vec<f64>, Vec<f64>, Vec<i64>) {
    let (mut x, mut u, mut labels) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..40usize {
        let g = i / 20;
        let w = [(i % 5) as f64 - 2.0, ((3 * i) % 7) as f64 - 3.0, ((2 * i + 1) % 5) as f64 - 2.0];
        let mut ui = w;
        ui[g] = 0.0;
        x.extend_from_slice(&[i as f64, (i % 3) as f64, 2.0]);
        u.extend_from_slice(&ui);
        labels.push(g as i64);
    }
    (x, u, labels)
}

/// Values as raw bytes of type `descr` in C or Fortran order of a `rows × cols` matrix.
fn encode(v: &[f64], rows: usize, cols: usize, descr: &str, fortran: bool) -> Vec<u8> {
    let order: Vec<f64> =
        if fortran { (0..cols).flat_map(|c| (0..rows).map(move |r| v[r * cols + c])).collect() } else { v.to_vec() };
    order
        .iter()
        .flat_map(|&a| match descr {
            "<f8" => a.to_le_bytes().to_vec(),
            ">f8" => a.to_be_bytes().to_vec(),
            "<f4" => (a as f32).to_le_bytes().to_vec(),
            "<i8" => (a as i64).to_le_bytes().to_vec(),
            "<i4" => (a as i32).to_le_bytes().to_vec(),
            "|u1" => vec![a as u8],
            "|i1" => vec![a as i8 as u8],
            "<c16" => [a.to_le_bytes(), 0f64.to_le_bytes()].concat(),
            "|b1" => vec![(a != 0.0) as u8],
            d => panic!("no encoder for {d}"),
        })
        .collect()
}

#[test]
fn npz_files_from_numpy_read_like_float64() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (x, u, labels) = integer_data();
    let l: Vec<f64> = labels.iter().map(|&v| v as f64).collect();
    let file = |name: &str, xd: &str, ud: &str, ld: &str, fortran: bool, deflate: bool| {
        let members = vec![
            ("X", npy(xd, fortran, &[40, 3], &encode(&x, 40, 3, xd, fortran))),
            ("U", npy(ud, fortran, &[40, 3], &encode(&u, 40, 3, ud, fortran))),
            ("constraint", npy(ld, false, &[40], &encode(&l, 40, 1, ld, false))),
        ];
        npz(&d.join(name), &members, deflate);
    };
    let learn = |data: &str| {
        let out = format!("{data}.json");
        ok(&["learn-constraint", data, "--phi", "identity", "--dim", "1", "--out", &out], d);
        std::fs::read_to_string(d.join(out)).unwrap()
    };
    file("ref.npz", "<f8", "<f8", "<i8", false, false);
    let reference = learn("ref.npz");
    assert!(reference.contains("\"constraint\": 1"), "both groups are learnt: {reference}");
    // savez_compressed, Fortran order, big-endian, float32, integers, int32 / uint8 / float labels
    for (name, xd, ud, ld, fortran, deflate) in [
        ("compressed.npz", "<f8", "<f8", "<i8", false, true),
        ("fortran.npz", "<f8", "<f8", "<i8", true, false),
        ("bigendian.npz", ">f8", ">f8", "<i8", false, false),
        ("float32.npz", "<f4", "<f4", "<i4", false, false),
        ("integers.npz", "<i8", "<i4", "|u1", true, true),
        ("int8.npz", "|i1", "|i1", "<f8", false, false),
    ] {
        file(name, xd, ud, ld, fortran, deflate);
        assert_eq!(learn(name), reference, "{name} is not read as the same data");
    }
    // what cannot be converted is named, with its type
    file("complex.npz", "<c16", "<f8", "<i8", false, false);
    fails(&["learn-constraint", "complex.npz", "--out", "c.json"], d, &["complex.npz", "'X'", "<c16", "float64"]);
    file("bool.npz", "<f8", "<f8", "|b1", false, false);
    fails(&["learn-constraint", "bool.npz", "--out", "b.json"], d, &["'constraint'", "b1"]);
    let mut half = l.clone();
    half[7] = 0.5;
    let members = vec![
        ("X", npy("<f8", false, &[40, 3], &encode(&x, 40, 3, "<f8", false))),
        ("U", npy("<f8", false, &[40, 3], &encode(&u, 40, 3, "<f8", false))),
        ("constraint", npy("<f8", false, &[40], &encode(&half, 40, 1, "<f8", false))),
    ];
    npz(&d.join("half.npz"), &members, false);
    fails(&["learn-constraint", "half.npz", "--out", "h.json"], d, &["label 'constraint'", "entry 7", "0.5"]);
    for out in ["c.json", "b.json", "h.json"] {
        assert!(!d.join(out).exists(), "{out} left behind");
    }
}

/// A Dataset file and a policy learnt from it, in `d`.
fn data_and_policy(d: &Path) {
    let (x, u, labels) = integer_data();
    let mut data = nullspace::Dataset::from_states_actions(3, 3, x, u).unwrap();
    data.labels.constraint = labels;
    nullspace::data::npz::write_npz(&data, &d.join("data.npz")).unwrap();
    ok(&["learn-policy", "data.npz", "--method", "lwcc", "--model", "local", "--out", "policy.json"], d);
}

#[test]
fn an_output_never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    let data = std::fs::read(d.join("data.npz")).unwrap();
    let policy = std::fs::read(d.join("policy.json")).unwrap();
    let same = ["would overwrite the input", "choose another output path"];
    fails(&["learn-policy", "data.npz", "--method", "lwcc", "--out", "data.npz"], d, &same);
    fails(&["learn-policy", "data.npz", "--method", "lwcc", "--out", "./data.npz"], d, &same);
    fails(&["learn-constraint", "data.npz", "--out", "data.npz"], d, &same);
    fails(&["predict", "policy.json", "data.npz", "--out", "policy.json"], d, &same);
    fails(&["evaluate", "policy.json", "data.npz", "--json", "data.npz"], d, &same);
    fails(&["learn", "data.npz", "--out", "m", "--json", "data.npz"], d, &same);
    assert_eq!(std::fs::read(d.join("data.npz")).unwrap(), data);
    assert_eq!(std::fs::read(d.join("policy.json")).unwrap(), policy);
    assert!(!d.join("m").exists());
}

#[test]
fn huge_counts_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let max = u64::MAX.to_string();
    for (recipe, opt) in [
        ("fig-3.8", "--steps"),
        ("fig-3.8", "--poses"),
        ("fig-3.8", "--trajectories"),
        ("table-3.1", "--poses"),
        ("table-3.2", "--constraints"),
    ] {
        fails(&["simulate", recipe, opt, &max, "--out", "s.npz"], d, &["samples", "ask for fewer"]);
    }
    // a plan just over the cap is refused too, before any simulation
    fails(&["simulate", "table-3.2", "--constraints", "1000", "--steps", "10001", "--out", "s.npz"], d, &["10000000"]);
    fails(&["demo", "--surfaces", "100000000", "--no-plots", "--out", "demo"], d, &["samples"]);
    // an experiment of minutes whose report could not be written fails at once
    fails(&["reproduce", "table-3.3", "--json", "no/such/r.json"], d, &["'no/such' does not exist"]);
    assert!(!d.join("s.npz").exists());
    assert!(!d.join("demo").exists(), "a failed demo leaves its directory behind");
}

#[test]
fn values_whose_squares_overflow_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (x, u, labels) = integer_data();
    let scaled = |v: &[f64], s: f64| v.iter().map(|a| a * s).collect::<Vec<f64>>();
    let mut big_u = nullspace::Dataset::from_states_actions(3, 3, x.clone(), scaled(&u, 1e200)).unwrap();
    big_u.labels.constraint = labels.clone();
    nullspace::data::npz::write_npz(&big_u, &d.join("big_u.npz")).unwrap();
    fails(&["learn-constraint", "big_u.npz", "--phi", "identity", "--out", "c.json"], d, &["group 0", "overflows"]);
    fails(&["learn", "big_u.npz", "--out", "m"], d, &["overflows", "rescale"]);
    let big_x = nullspace::Dataset::from_states_actions(3, 3, scaled(&x, 1e200), u).unwrap();
    nullspace::data::npz::write_npz(&big_x, &d.join("big_x.npz")).unwrap();
    fails(&["learn-policy", "big_x.npz", "--method", "lwcc", "--out", "p.json"], d, &["too large", "rescale X"]);
    fails(&["learn-constraint", "big_x.npz", "--phi", "rbf:3", "--out", "c.json"], d, &["states are too large"]);
    assert!(!d.join("c.json").exists() && !d.join("m").exists() && !d.join("p.json").exists());
}

#[test]
fn states_too_large_to_evaluate_are_an_error_not_nan() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    let far = nullspace::Dataset::from_states_actions(3, 3, vec![1e300, 0.0, 0.0], vec![0.0; 3]).unwrap();
    nullspace::data::npz::write_npz(&far, &d.join("far.npz")).unwrap();
    fails(&["predict", "policy.json", "far.npz", "--out", "pred.npz"], d, &["π̃ at state 0", "too large"]);
    // local models (--scale): an RBF-based model evaluates far states (to its bias), local
    // linear models cannot
    ok(&["learn", "data.npz", "--scale", "1", "--out", "model"], d);
    std::fs::write(d.join("far.csv"), "x0,x1,x2\n0,1,2\n1e300,-1e300,1e300\n").unwrap();
    fails(&["predict", "model", "far.csv", "--out", "pred.csv"], d, &["state 1", "too large"]);
    assert!(!d.join("pred.npz").exists() && !d.join("pred.csv").exists());
}

/// A Dataset CSV of the integer data with `sep` between cells and `end` at the end of each line.
fn dataset_csv(sep: &str, end: &str) -> String {
    let (x, u, labels) = integer_data();
    let mut s = ["x0", "x1", "x2", "u0", "u1", "u2", "constraint"].join(sep) + end + "\n";
    for i in 0..40 {
        let cells: Vec<String> =
            x[3 * i..3 * i + 3].iter().chain(&u[3 * i..3 * i + 3]).map(|v| v.to_string()).collect();
        s += &(cells.join(sep) + sep + &labels[i].to_string() + end + "\n");
    }
    s
}

#[test]
fn csv_as_spreadsheets_and_pandas_write_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("plain.csv"), dataset_csv(",", "")).unwrap();
    std::fs::write(d.join("trailing.csv"), dataset_csv(",", ",")).unwrap();
    ok(&["learn", "plain.csv", "--dim", "1", "--out", "a"], d);
    ok(&["learn", "trailing.csv", "--dim", "1", "--out", "b"], d);
    // labels written as floats, as MATLAB and pandas (with missing values) do
    let float_labels: String = dataset_csv(",", "").lines().map(|l| l.to_string() + ".0\n").collect();
    std::fs::write(d.join("floats.csv"), float_labels.replacen("constraint.0", "constraint", 1)).unwrap();
    ok(&["learn", "floats.csv", "--dim", "1", "--out", "e"], d);
    for (other, what) in [("b", "a trailing comma"), ("e", "labels written as floats")] {
        for f in ["constraint.json", "policy.json"] {
            let a = std::fs::read_to_string(d.join("a").join(f)).unwrap();
            assert_eq!(a, std::fs::read_to_string(d.join(other).join(f)).unwrap(), "{what} change {f}");
        }
    }
    std::fs::write(d.join("semicolon.csv"), dataset_csv(";", "")).unwrap();
    fails(&["learn", "semicolon.csv", "--out", "c"], d, &["semicolon.csv", "row 1", "';'", "not by commas"]);
    let pandas: String = dataset_csv(",", "")
        .lines()
        .enumerate()
        .map(|(i, l)| if i == 0 { format!(",{l}\n") } else { format!("{},{l}\n", i - 1) })
        .collect();
    std::fs::write(d.join("pandas.csv"), pandas).unwrap();
    fails(&["learn", "pandas.csv", "--out", "c"], d, &["column 1 of the header has no name", "index=False"]);
    assert!(!d.join("c").exists());
}

#[test]
fn usage_errors_are_one_line_and_negative_values_reach_their_checks() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    let lp = ["learn-policy", "data.npz", "--method", "lwcc", "--out", "p.json"];
    for (opt, words) in [
        ("--scale", &["scale", "-1"][..]),
        ("--min-weight", &["minimum weight", "-1"][..]),
        ("--rtol", &["cut-off", "-1"][..]),
        ("--ridge", &["ridge", "-1"][..]),
    ] {
        let args: Vec<&str> = lp.iter().copied().chain([opt, "-1"]).collect();
        fails(&args, d, words);
    }
    fails(&["learn", "data.npz", "--out", "m", "--scale", "-2"], d, &["scale", "-2"]);
    fails(&["simulate", "fig-3.8", "--bogus", "--out", "s.npz"], d, &["'--bogus'", "nullspace simulate --help"]);
    fails(
        &["learn-constraint", "data.npz", "--out", "c.json", "--groups", "a"],
        d,
        &["--groups", "learn-constraint --help"],
    );
    fails(&["learn", "data.npz", "--out", "m", "--jacobian", "axes"], d, &["--robot", "nullspace learn --help"]);
    assert!(!d.join("p.json").exists() && !d.join("m").exists() && !d.join("c.json").exists());
}

#[test]
fn inconsistent_or_mistaken_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    // a bundle whose constraint model lost a group that bundle.json lists
    ok(&["learn", "data.npz", "--out", "model"], d);
    let path = d.join("model/constraint.json");
    let mut c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    c["groups"].as_array_mut().unwrap().pop();
    std::fs::write(&path, c.to_string()).unwrap();
    std::fs::write(d.join("states.csv"), "x0,x1,x2\n0,1,2\n").unwrap();
    fails(&["predict", "model", "states.csv", "--out", "pred.csv"], d, &["bundle.json", "constraint.json", "[0, 1]"]);
    // a binary file where a JSON policy belongs
    fails(&["predict", "data.npz", "data.npz", "--out", "pred.npz"], d, &["data.npz", "not a text file", "policy"]);
    // a state column selected twice
    let mut ros = String::from("%time,j1,j2\n");
    for i in 0..30 {
        ros += &format!("{},{},{}\n", i * 10_000_000, (i as f64 * 0.1).sin(), (i as f64 * 0.1).cos());
    }
    std::fs::write(d.join("ros.csv"), ros).unwrap();
    fails(&["learn", "ros.csv", "--columns", "j1,j1", "--out", "m2"], d, &["'j1' twice"]);
    // time stamps in seconds or with an exponent, as bagpy and spreadsheets write them
    for (stamp, hint) in
        [("1600000000.020000", "seconds? multiply by 10^9"), ("1.60000000002e18", "without an exponent")]
    {
        std::fs::write(d.join("sec.csv"), format!("time,j1\n{stamp},0.5\n")).unwrap();
        fails(&["learn", "sec.csv", "--out", "m3"], d, &["sec.csv", "row 2", "nanoseconds", hint]);
    }
    // files of other tools, named for what they are
    std::fs::write(d.join("arm.mat"), b"MATLAB 5.0 MAT-file, Platform: GLNXA64\x00\x01\xff").unwrap();
    fails(&["learn", "arm.mat", "--out", "m4"], d, &["arm.mat", "MATLAB", "numpy.savez"]);
    fails(&["learn-constraint", "arm.mat", "--out", "c.json"], d, &["not an .npz file", "MATLAB"]);
    std::fs::write(d.join("numbers.csv"), "0.1,0.2,0.3\n0.4,0.5,0.6\n").unwrap();
    // every command reads Dataset CSV: a CSV without a header row is named as such
    fails(&["learn-constraint", "numbers.csv", "--out", "c.json"], d, &["row 1", "header row"]);
    fails(&["learn", "numbers.csv", "--out", "m4"], d, &["row 1", "header row"]);
    std::fs::copy(d.join("data.npz"), d.join("data.zip")).unwrap();
    ok(&["learn", "data.zip", "--out", "m5"], d);
    // receptive fields given by hand that miss every training state
    std::fs::write(d.join("far.csv"), "1e6,1e6,1e6\n").unwrap();
    let far = ["learn-policy", "data.npz", "--method", "lwcc", "--centres", "far.csv", "--var", "1", "--out", "p.json"];
    fails(&far, d, &["given receptive fields", "miss the data"]);
    // an output directory that does not exist is named as such
    fails(
        &["learn-policy", "data.npz", "--method", "lwcc", "--out", "no/such/p.json"],
        d,
        &["'no/such' does not exist"],
    );
    assert!(!d.join("pred.csv").exists() && !d.join("pred.npz").exists() && !d.join("m2").exists());
}

/// The names in `d` of what the tool leaves behind when interrupted: `.nullspace-*` entries.
fn temporaries(d: &Path) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".nullspace-"))
        .collect()
}

/// Every file under `d` with its content, to show that nothing was changed.
fn snapshot(d: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(d).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            v.extend(snapshot(&p).into_iter().map(|(n, b)| (format!("{}/{n}", p.display()), b)));
        } else if p.is_file() {
            v.push((p.display().to_string(), std::fs::read(&p).unwrap()));
        }
    }
    v.sort();
    v
}

#[test]
fn outputs_replace_only_what_the_tool_owns() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    ok(&["learn", "data.npz", "--out", "model"], d);
    // A demonstration kept inside a bundle: neither deleted nor learnt into its own directory.
    std::fs::copy(d.join("data.npz"), d.join("model/mydemo.npz")).unwrap();
    let before = snapshot(d);
    fails(&["learn", "model/mydemo.npz", "--out", "model"], d, &["not part of a model bundle (mydemo.npz)"]);
    fails(&["learn", "data.npz", "--out", "model"], d, &["not part of a model bundle (mydemo.npz)", "would be lost"]);
    std::fs::remove_file(d.join("model/mydemo.npz")).unwrap();
    fails(&["learn", "model/bundle.json", "--out", "model"], d, &["contains the input"]);
    std::fs::copy(d.join("data.npz"), d.join("model/mydemo.npz")).unwrap();
    assert_eq!(snapshot(d), before);
    std::fs::remove_file(d.join("model/mydemo.npz")).unwrap();
    // A directory with a bundle.json the tool did not write, with and without other files.
    std::fs::create_dir(d.join("u")).unwrap();
    std::fs::write(d.join("u/bundle.json"), "{}").unwrap();
    fails(&["learn", "data.npz", "--out", "u"], d, &["not a model bundle written by nullspace"]);
    std::fs::write(d.join("u/notes.txt"), "x").unwrap();
    fails(&["learn", "data.npz", "--out", "u"], d, &["not part of a model bundle (notes.txt)"]);
    assert_eq!(std::fs::read_to_string(d.join("u/notes.txt")).unwrap(), "x");
    // A file inside an input bundle is refused as an output: the bundle stays whole.
    let policy = std::fs::read(d.join("model/policy.json")).unwrap();
    fails(&["predict", "model", "data.npz", "--out", "model/policy.json"], d, &["inside the input 'model'"]);
    fails(&["predict", "model", "data.npz", "--out", "model/extra.csv"], d, &["inside the input 'model'"]);
    assert_eq!(std::fs::read(d.join("model/policy.json")).unwrap(), policy);
    assert!(!d.join("model/extra.csv").exists());
    // Two outputs on one path: refused before anything is written.
    fails(&["learn", "data.npz", "--out", "b3", "--json", "b3"], d, &["same output path"]);
    fails(&["learn", "data.npz", "--out", "b3", "--json", "b3/r.json"], d, &["same output path"]);
    assert!(!d.join("b3").exists());
    // Replacing an own bundle is allowed, and said.
    let o = nullspace(&["learn", "data.npz", "--out", "model"], d);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("note: replaced the existing 'model'"));
    assert!(temporaries(d).is_empty(), "{:?}", temporaries(d));
}

#[cfg(unix)]
#[test]
fn special_files_are_refused_as_outputs_and_inputs() {
    use std::os::unix::fs::{FileTypeExt, PermissionsExt};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    assert!(Command::new("mkfifo").arg(d.join("fifo")).status().unwrap().success());
    fails(&["predict", "policy.json", "data.npz", "--out", "fifo"], d, &["is a FIFO, not a regular file"]);
    fails(&["learn-constraint", "data.npz", "--out", "/dev/null"], d, &["is a device, not a regular file"]);
    fails(&["simulate", "table-3.2", "--steps", "20", "--constraints", "1", "--out", "."], d, &["is a directory"]);
    assert!(std::fs::metadata(d.join("fifo")).unwrap().file_type().is_fifo());
    assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
    // Inputs: a device or FIFO would be read forever (or block).
    let not_file = ["not a regular file"];
    fails(&["learn", "/dev/zero", "--out", "m"], d, &not_file);
    fails(&["learn", "fifo", "--out", "m"], d, &not_file);
    fails(&["learn-constraint", "/dev/zero", "--out", "c.json"], d, &not_file);
    fails(&["evaluate", "/dev/zero", "data.npz"], d, &not_file);
    fails(
        &["learn-policy", "data.npz", "--method", "lwcc", "--centres", "/dev/zero", "--var", "1", "--out", "p.json"],
        d,
        &not_file,
    );
    fails(&["simulate", "fig-3.8", "--robot", "/dev/zero", "--out", "s.npz"], d, &not_file);
    // An overwritten output keeps its mode; stale temporaries of dead runs are removed (those
    // the tool made: their names record their inodes; an empty one was never tagged).
    use std::os::unix::fs::MetadataExt;
    std::fs::set_permissions(d.join("policy.json"), std::fs::Permissions::from_mode(0o640)).unwrap();
    std::fs::write(d.join("x"), "stale").unwrap();
    let tagged = format!(".nullspace-2000000000-x-i{}.tmp", std::fs::metadata(d.join("x")).unwrap().ino());
    std::fs::rename(d.join("x"), d.join(tagged)).unwrap();
    std::fs::write(d.join(".nullspace-2000000000-z.tmp"), "").unwrap();
    std::fs::create_dir(d.join(".nullspace-2000000000-y.tmpdir")).unwrap();
    let o = nullspace(&["learn-policy", "data.npz", "--method", "lwcc", "--model", "local", "--out", "policy.json"], d);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("note: replaced the existing 'policy.json'"));
    assert_eq!(std::fs::metadata(d.join("policy.json")).unwrap().permissions().mode() & 0o777, 0o640);
    assert!(temporaries(d).is_empty(), "{:?}", temporaries(d));
}

/// Runs `nullspace ARGS` with files limited to `kib` KiB (SIGXFSZ ignored, so a write fails
/// with EFBIG as on a full disk).
#[cfg(unix)]
fn with_small_disk(args: &[&str], dir: &Path, kib: u32) -> Output {
    let script = format!("trap '' XFSZ; ulimit -f {}; exec \"$0\" \"$@\"", kib * 2);
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_nullspace"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

#[cfg(unix)]
#[test]
fn a_full_disk_leaves_nothing_partial() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for args in [
        &["demo", "--steps", "20", "--surfaces", "2", "--no-plots", "--out", "demo"][..],
        &["simulate", "table-3.2", "--steps", "40", "--constraints", "2", "--out", "s.npz"][..],
    ] {
        let o = with_small_disk(args, d, 16);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: ") && !err.contains("ZipWriter"), "{err}");
        let left: Vec<_> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

#[test]
fn crafted_sizes_are_refused_before_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let u = npy("<f8", false, &[2, 2], &[0; 32]);
    // A header declaring 216 GB in a 64-byte member.
    npz(&d.join("huge.npz"), &[("X", npy("<f8", false, &[100_000, 270_000], &[0; 64])), ("U", u.clone())], false);
    fails(&["learn", "huge.npz", "--out", "m"], d, &["declares shape (100000, 270000)", "holds 64 bytes"]);
    fails(&["learn-constraint", "huge.npz", "--out", "c.json"], d, &["declares shape"]);
    // A shape that is no tuple of integers: one line, not the parser's six.
    let mut star = npy("<f8", false, &[9], &[0; 72]);
    let at = star.windows(6).position(|w| w == b"(9,), ").unwrap();
    star[at..at + 6].copy_from_slice(b"(3*3),");
    npz(&d.join("star.npz"), &[("X", star), ("U", u.clone())], false);
    fails(&["learn-constraint", "star.npz", "--out", "c.json"], d, &["shape (3*3) is not a tuple"]);
    // 24 MiB of zeros deflate to a few KiB: beyond 100× the file size.
    let n = 3 << 20;
    npz(&d.join("bomb.npz"), &[("X", npy("<f8", false, &[n, 1], &vec![0; 8 * n])), ("U", u)], true);
    fails(&["learn", "bomb.npz", "--out", "m"], d, &["inflates to 24.0 MiB", "NULLSPACE_MAX_INFLATION"]);
    // Wide CSV: a 1 M-column header, and a line beyond the limit.
    let wide: String = (0..1_000_000).map(|i| format!("x{i},")).collect::<String>() + "u0\n";
    std::fs::write(d.join("wide.csv"), &wide).unwrap();
    fails(&["learn", "wide.csv", "--out", "m"], d, &["NULLSPACE_MAX_LINE_KB"]);
    let wide: String = (0..20_000).map(|i| format!("c{i},")).collect::<String>() + "time\n";
    std::fs::write(d.join("ros.csv"), &wide).unwrap();
    fails(&["learn", "ros.csv", "--out", "m"], d, &["20001 columns", "NULLSPACE_MAX_COLUMNS"]);
    // A bad --columns on a wide file: a short message, found without quadratic search.
    let header: String = (0..5000).map(|i| format!("c{i},")).collect::<String>() + "time\n";
    let row: String = (0..5000).map(|_| "0,").collect::<String>() + "1\n";
    std::fs::write(d.join("ros.csv"), header + &row).unwrap();
    let line = fails(
        &["learn", "ros.csv", "--columns", "nope", "--out", "m"],
        d,
        &["unknown column 'nope'", "(5001 columns)"],
    );
    assert!(line.len() < 300, "{line}");
    assert!(!d.join("m").exists());
    // Counts: bounded with a message, never a capacity-overflow panic.
    let max = u64::MAX.to_string();
    fails(&["reproduce", "fig-3.8", "--trials", &max], d, &["--trials must be from 1 to 1000"]);
    fails(&["reproduce", "table-3.2", "--trials", "1001"], d, &["--trials must be from 1 to 1000"]);
    fails(&["reproduce", "fig-3.6", "--baseline-trials", &max], d, &["--baseline-trials"]);
}

#[test]
fn meaningless_numbers_are_refused_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    let stamps = |i: usize| 1_000_000_000i64 + 10_000_000 * i as i64;
    // A recording that never moves.
    let still: String = (0..40).map(|i| format!("{},0.5,0.2\n", stamps(i))).collect();
    std::fs::write(d.join("still.csv"), format!("time,j0,j1\n{still}")).unwrap();
    fails(&["learn", "still.csv", "--out", "m"], d, &["never moves", "record a demonstration with motion"]);
    // A gap of 1e18 ns is a gap, not stamps "too close".
    let gap: String = (0..40)
        .map(|i| {
            format!(
                "{},{},{}\n",
                stamps(i) + if i >= 20 { 1_000_000_000_000_000_000 } else { 0 },
                (i as f64 / 5.0).sin(),
                i
            )
        })
        .collect();
    std::fs::write(d.join("gap.csv"), format!("time,j0,j1\n{gap}")).unwrap();
    fails(&["learn", "gap.csv", "--out", "m"], d, &["too unevenly spaced", "1.000e9 s", "split the file at the gap"]);
    // Quaternions of 1e300 are normalised, not zeroed.
    let quat: String = (0..40)
        .map(|i| {
            format!("{},{:e},0,0,{:e}\n", stamps(i), 1e300 * (i as f64 / 9.0).sin(), 1e300 * (i as f64 / 9.0).cos())
        })
        .collect();
    std::fs::write(d.join("quat.csv"), format!("time,qx,qy,qz,qw\n{quat}")).unwrap();
    ok(&["learn", "quat.csv", "--out", "mq"], d);
    // Data scaled by 1e-160: refused rather than learnt from subnormal squares.
    let (x, u, labels) = integer_data();
    let scaled = |v: &[f64]| v.iter().map(|a| a * 1e-160).collect::<Vec<_>>();
    let mut tiny = nullspace::Dataset::from_states_actions(3, 3, scaled(&x), scaled(&u)).unwrap();
    tiny.labels.constraint = labels.clone();
    nullspace::data::npz::write_npz(&tiny, &d.join("tiny.npz")).unwrap();
    fails(&["learn", "tiny.npz", "--out", "m"], d, &["magnitude 3.9e-159", "rescale them"]);
    fails(
        &["learn-constraint", "tiny.npz", "--phi", "identity", "--out", "c.json"],
        d,
        &["underflows", "rescale them"],
    );
    // Pi all zero: the report is not normalised by a zero σ²_π.
    let mut zero_pi = nullspace::Dataset::from_states_actions(3, 3, x.clone(), u.clone()).unwrap();
    zero_pi.labels.constraint = labels;
    zero_pi.pi = Some(vec![0.0; u.len()]);
    nullspace::data::npz::write_npz(&zero_pi, &d.join("zpi.npz")).unwrap();
    ok(&["learn", "zpi.npz", "--out", "mz"], d);
    let report = std::fs::read_to_string(d.join("mz/report.json")).unwrap();
    assert!(report.contains("\"normalised_by\": \"u\""), "{report}");
    fails(&["evaluate", "policy.json", "zpi.npz"], d, &["σ²_π = 0", "cannot be normalised"]);
    // A policy coefficient of 1e308: the errors overflow; an error, not `inf` and `null`.
    let policy = std::fs::read_to_string(d.join("policy.json")).unwrap();
    let at = policy.find("\"B\":[[[").unwrap() + 7;
    let end = at + policy[at..].find(',').unwrap();
    for (b, message) in [("1e308", "π̃ at state 2 is inf"), ("1e200", "the policy errors overflow")] {
        std::fs::write(d.join("big.json"), format!("{}{b}{}", &policy[..at], &policy[end..])).unwrap();
        fails(&["evaluate", "big.json", "data.npz", "--json", "e.json"], d, &[message, "overflow"]);
        assert!(!d.join("e.json").exists());
    }
    // A constraint model whose Λ is all zero or has dependent rows.
    ok(&["learn-constraint", "data.npz", "--phi", "identity", "--dim", "2", "--out", "c.json"], d);
    let model: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("c.json")).unwrap()).unwrap();
    for (name, rows) in [("zero.json", vec![vec![0.0; 3], vec![0.0; 3]]), ("twice.json", vec![vec![1.0, 0.0, 0.0]; 2])]
    {
        let mut m = model.clone();
        m["groups"][0]["lambda"] = serde_json::json!(rows);
        std::fs::write(d.join(name), m.to_string()).unwrap();
        let args = ["learn-policy", "data.npz", "--method", "lwcp", "--constraint-model", name, "--out", "p.json"];
        fails(&args, d, &["rank-deficient", "independent"]);
    }
    // rbf:K with K near 2^64: no wrapped T.
    let line =
        fails(&["learn", "data.npz", "--state-dependent", "rbf:18446744073709551615", "--out", "m"], d, &["overflows"]);
    assert!(!line.contains("T = 1"), "{line}");
    assert!(!d.join("m").exists() && !d.join("p.json").exists());
}

/// Sizes taken from files and options are budgets checked before anything is allocated for
/// them, and an archive member is inflated no further than its directory declares.
#[test]
fn untrusted_sizes_are_budgets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let u = npy("<f8", false, &[2, 2], &[0; 32]);
    // `shape` twice: checked by one value, read by the other, once.
    let mut twice = npy("<f8", false, &[2, 2], &[0; 32]);
    let at = twice.windows(9).position(|w| w == b"'shape': ").unwrap();
    twice.splice(at..at, b"'shape': (100000, 100000), ".iter().copied());
    twice[8] += 27; // the header length (the padding newline stays last)
    npz(&d.join("twice.npz"), &[("X", twice), ("U", u.clone())], false);
    fails(&["learn-constraint", "twice.npz", "--out", "c.json"], d, &["'shape' twice"]);
    // Types without a fixed item size are refused before their shape is believed.
    for descr in ["|O", "<U10"] {
        npz(&d.join("obj.npz"), &[("X", npy(descr, false, &[100_000_000_000], &[0; 40])), ("U", u.clone())], false);
        fails(&["learn-constraint", "obj.npz", "--out", "c.json"], d, &[descr, "float64 expected"]);
    }
    // A deflate stream holding 64 MiB more than the 160 bytes its directory entry declares.
    let x = npy("<f8", false, &[2, 2], &[0; 32]);
    let mut body = x.clone();
    body.resize(x.len() + (64 << 20), 0);
    npz(&d.join("past.npz"), &[("X", body.clone()), ("U", u.clone())], true);
    let mut zip = std::fs::read(d.join("past.npz")).unwrap();
    let real = (body.len() as u32).to_le_bytes();
    for (sig, off) in [(&b"PK\x03\x04"[..], 22), (&b"PK\x01\x02"[..], 24)] {
        let i = zip.windows(4).position(|w| w == sig).unwrap();
        assert_eq!(zip[i + off..i + off + 4], real);
        zip[i + off..i + off + 4].copy_from_slice(&(x.len() as u32).to_le_bytes());
    }
    std::fs::write(d.join("past.npz"), zip).unwrap();
    fails(&["learn-constraint", "past.npz", "--out", "c.json"], d, &["inflates past the 160 bytes"]);
    // Header indices of a CSV: no 10 GB table of flags for `Phi_A_10000000000_0`.
    std::fs::write(d.join("phi.csv"), "x0,u0,Phi_A_10000000000_0\n1,2,3\n").unwrap();
    fails(&["learn-constraint", "phi.csv", "--out", "c.json"], d, &["Phi_A_0_0 is missing"]);
    std::fs::write(d.join("phi.csv"), "x0,u0,Phi_A_18446744073709551615_18446744073709551615\n1,2,3\n").unwrap();
    fails(&["learn-constraint", "phi.csv", "--out", "c.json"], d, &["Phi_A"]);
    // A robot of 3000 joints, a file of 5001 centres.
    let joint = "\n[[joint]]\nd = 0.1\na = 0.1\nalpha = 0.5\nlimit = 1.0\n";
    std::fs::write(d.join("big.toml"), format!("name = \"big\"\n{}", joint.repeat(3000))).unwrap();
    let args = ["simulate", "fig-3.8", "--poses", "1", "--trajectories", "1", "--robot", "big.toml", "--out", "s.npz"];
    fails(&args, d, &["3000 joints is more than"]);
    data_and_policy(d);
    std::fs::write(d.join("centres.csv"), "1,0,2\n".repeat(5001)).unwrap();
    let args =
        ["learn-policy", "data.npz", "--method", "lwcc", "--centres", "centres.csv", "--var", "1", "--out", "c.json"];
    fails(&args, d, &["row 5001", "more than 5000 centres"]);
    // Savitzky–Golay window and order near the recording's length; rollout steps.
    let ros: String = (0..600).map(|i| format!("{},{}\n", 10_000_000 * i, (i as f64 / 9.0).sin())).collect();
    std::fs::write(d.join("ros.csv"), format!("time,j0\n{ros}")).unwrap();
    fails(&["learn", "ros.csv", "--window", "599", "--order", "597", "--out", "m"], d, &["beyond the budget"]);
    let args = ["rollout", "policy.json", "--surface", "10,-5,0.1,0.05", "--steps", "1000000000", "--out", "r.npz"];
    fails(&args, d, &["--steps must be from 2 to 100000"]);
    for out in ["c.json", "s.npz", "m", "r.npz"] {
        assert!(!d.join(out).exists(), "{out} left behind");
    }
}

/// A FIFO given as any input is refused at once by the one shared open, never read (which
/// would block until a writer comes).
#[cfg(unix)]
#[test]
fn fifos_are_refused_on_every_input_path() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    data_and_policy(d);
    for name in ["f.csv", "f.npz", "f.json", "f.toml"] {
        let c = std::ffi::CString::new(d.join(name).to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    }
    let fifo = ["not a regular file"];
    fails(&["learn-constraint", "f.csv", "--out", "c.json"], d, &fifo);
    fails(&["learn-policy", "f.csv", "--method", "lwcc", "--out", "p.json"], d, &fifo);
    fails(&["learn-policy", "f.npz", "--method", "lwcc", "--out", "p.json"], d, &fifo);
    fails(&["evaluate", "policy.json", "f.csv"], d, &fifo);
    fails(&["evaluate", "f.json", "data.npz"], d, &fifo);
    fails(&["learn", "f.csv", "--out", "m"], d, &fifo);
    fails(&["predict", "policy.json", "f.csv", "--out", "p.csv"], d, &fifo);
    fails(
        &["simulate", "fig-3.8", "--poses", "1", "--trajectories", "1", "--robot", "f.toml", "--out", "s.npz"],
        d,
        &fifo,
    );
}

/// Runs a command that must end within `secs` seconds (killed and failed otherwise).
fn within(args: &[&str], dir: &Path, secs: u64) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nullspace"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed().as_secs() >= secs {
            child.kill().unwrap();
            panic!("{args:?} still running after {secs} s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// A rollout that diverges (a start of 1e308 rad, a policy coefficient of 1e308, noise of 1e300 %,
/// a surface centre of 1e308 m) stops with one line or a "diverged" row, never hangs in the SVD
/// and never panics on "Singular value was NaN".
#[test]
fn diverging_rollouts_stop_and_never_hang() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["demo", "--out", "dm", "--steps", "20", "--surfaces", "3", "--no-plots"], d);
    let rollout = |policy: &str, more: &[&str]| {
        let mut args = vec!["rollout", policy, "--steps", "20", "--no-plot", "--out", "r.npz", "--json", "r.json"];
        args.extend_from_slice(more);
        args.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let run = |args: Vec<String>| within(&args.iter().map(String::as_str).collect::<Vec<_>>(), d, 60);
    let one_line = |o: &Output, words: &[&str]| {
        let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.lines().count() == 1 && err.starts_with("error: "), "{err}");
        assert!(words.iter().all(|w| err.contains(w)), "{words:?} not in {err}");
        assert!(!d.join("r.npz").exists() && !d.join("r.json").exists());
    };
    let start = ["--surface", "10,-5,0.1,0.05", "--start", "1e308,0,0,1.5,0,-1.5,0"];
    one_line(&run(rollout("dm/policy-lwcp.json", &start)), &["start joint 1 is 1e308 rad"]);
    one_line(&run(rollout("dm/policy-lwcp.json", &["--surface", "10,-5,1e308,0.05"])), &["within 1000 m"]);
    // A policy coefficient of 1e308: the rollout diverges within a few steps; the run says so
    // and its paths are NaN, as documented.
    let policy = std::fs::read_to_string(d.join("dm/policy-lwcp.json")).unwrap();
    let at = policy.find("\"B\":[[[").expect("a local linear policy") + 7;
    let end = at + policy[at..].find(',').unwrap();
    std::fs::write(d.join("big.json"), format!("{}1e308{}", &policy[..at], &policy[end..])).unwrap();
    let o = run(rollout("big.json", &["--surface", "10,-5,0.1,0.05"]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("r.json")).unwrap()).unwrap();
    assert_eq!(summary["finished"], 0);
    assert!(summary["runs"][0]["error"].as_str().unwrap().contains("diverged at step"), "{summary}");
    let (_, q) = nullspace::data::npz::read_array(&d.join("r.npz"), "q").unwrap();
    assert!(q.iter().skip(7).all(|v| v.is_nan()), "a diverged path is NaN after its start");
    // Noise of 1e300 %: the rollouts of `simulate` stop at the first substep out of range.
    for (recipe, kind) in [("fig-3.8", "policy"), ("table-3.2", "policy"), ("fig-3.8", "observation")] {
        let args = ["simulate", recipe, "--noise", "1e300", "--noise-kind", kind, "--out", "s.npz"];
        let o = within(&args, d, 60);
        let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
        if kind == "observation" && o.status.success() {
            // sensor noise is not executed: the arm moves as without it, the data are finite
            let (_, u) = nullspace::data::npz::read_array(&d.join("s.npz"), "U").unwrap();
            assert!(u.iter().all(|v| v.is_finite()));
            continue;
        }
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.lines().count() == 1 && err.contains("diverged at step 0"), "{args:?}: {err}");
        assert!(!d.join("s.npz").exists());
    }
}

/// Standard output on a full device is one line and exit code 2 (std's `println!` panics);
/// standard error on a full device does not change the outcome (it exited with 101); a panic on
/// any thread is one line `error: internal: …` and exit code 70.
#[cfg(target_os = "linux")]
#[test]
fn a_full_terminal_and_a_panic_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let run = |args: &[&str], stdout_full: bool, stderr_full: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_nullspace"));
        c.args(args).current_dir(d);
        c.stdout(if stdout_full { full().into() } else { std::process::Stdio::piped() });
        c.stderr(if stderr_full { full().into() } else { std::process::Stdio::piped() });
        c.output().unwrap()
    };
    let sim = ["simulate", "fig-3.8", "--poses", "1", "--trajectories", "1", "--out", "s.npz"];
    for args in [
        &sim[..],
        &["--help"],
        &["simulate", "--help"],
        &["learn-policy", "no.npz", "--method", "lwcc", "--out", "p.json"],
    ] {
        let o = run(args, true, false);
        let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.lines().count() == 1 && err.starts_with("error: "), "{args:?}: {err}");
        let wanted =
            if args[0] == "learn-policy" { "no.npz" } else { "cannot write to standard output: no space left" };
        assert!(err.contains(wanted), "{args:?}: {err}");
    }
    // stderr full: the command's own outcome (a success with its note, an error) decides
    assert_eq!(run(&sim, false, true).status.code(), Some(0));
    assert_eq!(run(&sim, false, true).status.code(), Some(0), "the 'replaced' note cannot be shown");
    assert_eq!(run(&sim, true, true).status.code(), Some(2));
    assert_eq!(
        run(&["learn-policy", "no.npz", "--method", "lwcc", "--out", "p.json"], false, true).status.code(),
        Some(2)
    );
    assert_eq!(run(&["simulate", "--nope"], false, true).status.code(), Some(2));
    let o = Command::new(env!("CARGO_BIN_EXE_nullspace"))
        .arg("--version")
        .env("NULLSPACE_PANIC_FOR_TEST", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).trim_end().to_string();
    assert_eq!(o.status.code(), Some(70), "{err}");
    assert!(
        err.lines().count() == 1 && err.starts_with("error: internal: a panic on a worker thread, as asked"),
        "{err}"
    );
}

/// Files that would give a wrong answer with exit code 0: unknown keys in a model file, version
/// 0, `state_names` of the wrong length, and actions whose scatter vanishes (subnormal actions,
/// an all-zero `Phi_A`).
#[test]
fn model_files_and_data_that_mean_nothing_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["simulate", "fig-3.8", "--poses", "2", "--trajectories", "2", "--out", "f.npz"], d);
    ok(&["learn", "f.npz", "--out", "b"], d);
    let read = |p: &str| -> serde_json::Value { serde_json::from_slice(&std::fs::read(d.join(p)).unwrap()).unwrap() };
    let write = |p: &str, v: &serde_json::Value| std::fs::write(d.join(p), v.to_string()).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 6] = [
        ("bundle.json", |v| v["extra"] = 1.into(), "unknown field `extra`"),
        ("bundle.json", |v| v["groups"][0]["extra"] = 1.into(), "unknown field `extra`"),
        ("bundle.json", |v| v["state_names"] = serde_json::json!(["a", "b"]), "names 2 state columns but P = 7"),
        ("constraint.json", |v| v["extra"] = 1.into(), "unknown field `extra`"),
        ("constraint.json", |v| v["groups"][0]["extra"] = 1.into(), "unknown field `extra`"),
        ("policy.json", |v| v["version"] = 0.into(), "version 0"),
    ];
    for (file, edit, message) in edits {
        let _ = std::fs::remove_dir_all(d.join("e"));
        std::fs::create_dir(d.join("e")).unwrap();
        for f in ["bundle.json", "constraint.json", "policy.json", "report.json"] {
            std::fs::copy(d.join("b").join(f), d.join("e").join(f)).unwrap();
        }
        let mut v = read(&format!("b/{file}"));
        edit(&mut v);
        write(&format!("e/{file}"), &v);
        fails(&["predict", "e", "f.npz", "--out", "p.csv"], d, &[message]);
        assert!(!d.join("p.csv").exists());
    }
    // a parametric policy of version 0
    ok(&["learn-policy", "f.npz", "--method", "lwcc", "--model", "rbf:5", "--out", "rbf.json"], d);
    let mut v = read("rbf.json");
    v["version"] = 0.into();
    write("rbf0.json", &v);
    fails(&["evaluate", "rbf0.json", "f.npz"], d, &["version 0"]);
    // actions of 1e-320 (their squares are 0) and an all-zero Phi_A: a zero scatter, no model
    let (shape, u) = nullspace::data::npz::read_array(&d.join("f.npz"), "U").unwrap();
    let mut data = nullspace::data::npz::read_npz(&d.join("f.npz")).unwrap();
    assert_eq!(shape[0] * shape[1], u.len());
    data.u.iter_mut().for_each(|v| *v *= 1e-320);
    data.u_full.as_mut().unwrap().iter_mut().for_each(|v| *v *= 1e-320);
    assert!(data.u.iter().any(|&v| v != 0.0), "subnormal, not zero");
    nullspace::data::npz::write_npz(&data, &d.join("sub.npz")).unwrap();
    for phi in ["data", "identity"] {
        fails(&["learn-constraint", "sub.npz", "--phi", phi, "--out", "c.json"], d, &["scatter D", "is zero"]);
    }
    let mut data = nullspace::data::npz::read_npz(&d.join("f.npz")).unwrap();
    data.phi_a.as_mut().unwrap().1.iter_mut().for_each(|v| *v = 0.0);
    nullspace::data::npz::write_npz(&data, &d.join("zphi.npz")).unwrap();
    let line = fails(&["learn-constraint", "zphi.npz", "--phi", "data", "--dim", "1", "--out", "c.json"], d, &[]);
    assert!(line.contains("is zero") || line.contains("rank 0"), "{line}");
    assert!(!d.join("c.json").exists());
}

/// The clean-up of killed runs' temporaries removes only what the tool made: a user's file
/// named like a temporary (with the pid of no running process), even the command's own input,
/// is kept; a figure goes through the atomic writer too (a FIFO at its path is refused, left as
/// it is, and no other output is written).
#[cfg(unix)]
#[test]
fn only_the_tools_own_temporaries_are_removed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["simulate", "fig-3.8", "--poses", "2", "--trajectories", "2", "--out", "f.npz"], d);
    let input = ".nullspace-2000000000-abc.tmp";
    std::fs::copy(d.join("f.npz"), d.join(input)).unwrap();
    std::fs::write(d.join(".nullspace-2000000001-xyz.tmp"), "notes").unwrap();
    std::fs::create_dir(d.join(".nullspace-2000000002-xyz.tmpdir")).unwrap();
    std::fs::write(d.join(".nullspace-2000000002-xyz.tmpdir/notes"), "notes").unwrap();
    let users = [input, ".nullspace-2000000001-xyz.tmp", ".nullspace-2000000002-xyz.tmpdir/notes"];
    let before: Vec<Vec<u8>> = users.iter().map(|f| std::fs::read(d.join(f)).unwrap()).collect();
    ok(&["learn", input, "--out", "b"], d);
    ok(&["learn-policy", input, "--method", "lwcc", "--out", "p.json"], d);
    for (name, bytes) in users.iter().zip(&before) {
        assert_eq!(std::fs::read(d.join(name)).ok().as_ref(), Some(bytes), "{name} changed or removed");
    }
    ok(&["demo", "--out", "dm", "--steps", "20", "--surfaces", "3", "--no-plots"], d);
    let c = std::ffi::CString::new(d.join("fig.png").to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    let args = ["rollout", "dm/policy-lwcp.json", "--surface", "0,0,0,0", "--steps", "5", "--out", "r.npz"];
    let with_plot = [&args[..], &["--plot", "fig.png"]].concat();
    fails(&with_plot, d, &["fig.png", "FIFO"]);
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::symlink_metadata(d.join("fig.png")).unwrap().file_type().is_fifo());
    assert!(!d.join("r.npz").exists());
    ok(&[&args[..], &["--plot", "r.png"]].concat(), d);
    assert_eq!(&std::fs::read(d.join("r.png")).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let left: Vec<String> = temporaries(d).into_iter().filter(|n| !n.starts_with(".nullspace-200000000")).collect();
    assert!(left.is_empty(), "{left:?}");
}
