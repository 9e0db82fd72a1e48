//! Every validation rule of the readers, each with a malformed file: the error is one line that
//! names the file, the row (where there is one) and the problem.

use nullspace::data::csv::read_csv;
use nullspace::recording::{read_demonstrations, read_ros_csv, ColumnSelection, RecordingOptions};
use std::path::PathBuf;

fn file(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Asserts the error message names the file, the row (if given) and contains `what`.
fn check(err: nullspace::Error, name: &str, row: Option<usize>, what: &str) {
    let m = err.to_string();
    assert!(!m.contains('\n'), "not one line: {m}");
    assert!(m.contains(name), "does not name the file {name}: {m}");
    if let Some(r) = row {
        assert!(m.contains(&format!("row {r}:")), "does not name row {r}: {m}");
    }
    assert!(m.contains(what), "does not say '{what}': {m}");
}

fn dataset_err(text: &str) -> nullspace::Error {
    let dir = tempfile::tempdir().unwrap();
    read_csv(&file(&dir, "data.csv", text)).unwrap_err()
}

#[test]
fn dataset_csv_rules() {
    check(dataset_err("x0,u0\n1,2\nnan,3\n"), "data.csv", Some(3), "finite");
    check(dataset_err("x0,u0\n1,2\n4,inf\n"), "data.csv", Some(3), "finite");
    check(dataset_err("x0,u0\n1,2\n4,5,6\n"), "data.csv", Some(3), "ragged row");
    check(dataset_err("x0,u0\n1,2\n4\n"), "data.csv", Some(3), "ragged row");
    check(dataset_err("x0,u0,speed\n1,2,3\n"), "data.csv", Some(1), "unknown column 'speed'");
    check(dataset_err("u0,u1\n1,2\n"), "data.csv", Some(1), "no state columns");
    check(dataset_err("x0,x1\n1,2\n"), "data.csv", Some(1), "no action columns");
    check(dataset_err("x0,x2,u0\n1,2,3\n"), "data.csv", Some(1), "x1 is missing");
    check(dataset_err("x0,u0,u1,pi0\n1,2,3,4\n"), "data.csv", Some(1), "1 pi columns but 2 u columns");
    check(
        dataset_err("x0,u0,u1,Phi_A_0_0,Phi_A_0_1,Phi_A_1_0\n1,2,3,4,5,6\n"),
        "data.csv",
        Some(1),
        "Phi_A_1_1 is missing",
    );
    check(dataset_err("x0,u0\n1,2\n3,abc\n"), "data.csv", Some(3), "'abc', not a number");
    check(dataset_err("x0,u0\n1,\n"), "data.csv", Some(2), "empty cell");
    check(dataset_err("x0,u0,constraint\n1,2,0.5\n"), "data.csv", Some(2), "not an integer");
    check(dataset_err(""), "data.csv", None, "empty file");
    check(dataset_err("x0,u0\n"), "data.csv", None, "no data rows");
    let dir = tempfile::tempdir().unwrap();
    check(read_csv(&dir.path().join("absent.csv")).unwrap_err(), "absent.csv", None, "");
}

fn ros_err(text: &str, opts: &RecordingOptions) -> nullspace::Error {
    let dir = tempfile::tempdir().unwrap();
    read_ros_csv(&file(&dir, "demo.csv", text), opts).unwrap_err()
}

/// A clean recording of `n` rows at 50 Hz with two joints.
fn ros_rows(n: usize) -> String {
    let mut s = String::from("time,j1,j2\n");
    for i in 0..n {
        let t = i as f64 * 0.02;
        s.push_str(&format!("{},{},{}\n", 1_000_000_000 + i as i64 * 20_000_000, t.sin(), t.cos()));
    }
    s
}

#[test]
fn ros_csv_rules() {
    let o = RecordingOptions::default();
    let good = ros_rows(20);
    assert!(read_ros_csv(&file(&tempfile::tempdir().unwrap(), "ok.csv", &good), &o).is_ok());
    let lines: Vec<&str> = good.lines().collect();
    let with = |row: usize, line: &str| {
        let mut l = lines.clone();
        l[row - 1] = line;
        l.join("\n") + "\n"
    };
    check(ros_err(&with(5, "1060000000,nan,1"), &o), "demo.csv", Some(5), "finite");
    check(ros_err(&with(5, "1060000000,1,-inf"), &o), "demo.csv", Some(5), "finite");
    check(ros_err(&with(5, "1060000000,1"), &o), "demo.csv", Some(5), "ragged row");
    check(ros_err(&with(5, "1060000000,1,2,3"), &o), "demo.csv", Some(5), "ragged row");
    check(ros_err(&with(7, "1080000000,1,2"), &o), "demo.csv", Some(7), "strictly increase"); // equal to row 6
    check(ros_err(&with(7, "1000000000,1,2"), &o), "demo.csv", Some(7), "strictly increase"); // earlier
    check(ros_err(&with(5, "1.06e9,1,2"), &o), "demo.csv", Some(5), "integer number of nanoseconds");
    check(ros_err(&with(5, "1060000000,one,2"), &o), "demo.csv", Some(5), "not a number");
    check(ros_err(&with(1, "t,j1,j2"), &o), "demo.csv", Some(1), "no time stamp column");
    check(ros_err(&with(1, "time,j1,j1"), &o), "demo.csv", Some(1), "appears twice");
    check(ros_err(&with(1, "time,qx,qy"), &o), "demo.csv", Some(1), "lack the component");
    check(ros_err("time\n1\n2\n", &o), "demo.csv", Some(1), "no position");
    check(ros_err("", &o), "demo.csv", None, "empty file");
    check(ros_err("time,j1\n", &o), "demo.csv", None, "no data rows");
    // Fewer samples than the Savitzky–Golay window needs.
    check(ros_err(&ros_rows(8), &o), "demo.csv", None, "window needs at least 9");
    // A selected column that is not in the file.
    let sel = o.clone().columns(ColumnSelection { time: None, states: Some(vec!["j1".into(), "j7".into()]) });
    check(ros_err(&good, &sel), "demo.csv", Some(1), "unknown column 'j7'");
    let sel = o.clone().columns(ColumnSelection { time: Some("stamp_ns".into()), states: None });
    check(ros_err(&good, &sel), "demo.csv", Some(1), "no time column named 'stamp_ns'");
    // Bad options are errors too, before any file is read.
    assert!(ros_err(&good, &o.clone().savgol(8, 3)).to_string().contains("odd"));
}

#[test]
fn several_files_must_agree() {
    let dir = tempfile::tempdir().unwrap();
    let a = file(&dir, "a.csv", &ros_rows(20));
    let b = file(&dir, "b.csv", &ros_rows(20).replacen("j2", "j3", 1));
    check(
        read_demonstrations(&[a.clone(), b], &RecordingOptions::default()).unwrap_err(),
        "b.csv",
        Some(1),
        "differ from the first file",
    );
    let c = file(&dir, "c.csv", "x0,u0\n1,2\n");
    check(read_demonstrations(&[a, c], &RecordingOptions::default()).unwrap_err(), "c.csv", None, "actions of 1");
}

#[test]
fn one_file_per_demonstration_gives_one_group_each_in_file_order() {
    let dir = tempfile::tempdir().unwrap();
    let paths: Vec<PathBuf> = (0..3).map(|k| file(&dir, &format!("demo{k}.csv"), &ros_rows(20 + k))).collect();
    let d = read_demonstrations(&paths, &RecordingOptions::default()).unwrap();
    let g = d.dataset.groups();
    assert_eq!(g.keys().copied().collect::<Vec<_>>(), vec![0, 1, 2]);
    assert_eq!([g[&0].len(), g[&1].len(), g[&2].len()], [20, 21, 22]);
    assert_eq!(d.groups[2].file, paths[2].display().to_string());
    assert_eq!(d.state_names.as_deref(), Some(&["j1".to_string(), "j2".to_string()][..]));
}
