//! Every reader fed random bytes and random CSV text returns an error or a valid dataset, and
//! never panics.

use nullspace::data::{csv::parse_csv, csv::parse_states_csv, npz::read_npz};
use nullspace::recording::{parse_ros_demonstration, read_demonstrations, read_states, Bundle, RecordingOptions};
use proptest::prelude::*;
use std::path::Path;

/// Header names the readers know, plus some they do not.
const NAMES: [&str; 22] = [
    "x0",
    "x1",
    "u0",
    "u1",
    "u_full0",
    "pi0",
    "N_0_0",
    "Phi_A_0_0",
    "Phi_A_1_0",
    "constraint",
    "step",
    "%time",
    "time",
    "field.header.seq",
    "field.header.frame_id",
    "j1",
    "qx",
    "qy",
    "qz",
    "qw",
    "x01",
    "",
];
/// Cells: numbers of every kind, specials and junk.
const CELLS: [&str; 18] = [
    "0",
    "1",
    "-1",
    "2.5",
    "1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    "",
    "abc",
    "1000000000",
    "1000000001",
    "9223372036854775807",
    "-9223372036854775808",
    "\"1,2\"",
    "0x10",
    "  3 ",
];

fn csv_text() -> impl Strategy<Value = String> {
    let header = proptest::collection::vec(proptest::sample::select(&NAMES[..]), 0..8);
    let rows = proptest::collection::vec(proptest::collection::vec(proptest::sample::select(&CELLS[..]), 0..9), 0..30);
    (header, rows).prop_map(|(h, rows)| {
        let mut s = h.join(",");
        s.push('\n');
        for r in rows {
            s.push_str(&r.join(","));
            s.push('\n');
        }
        s
    })
}

/// A valid-looking ROS recording with random values, so the glitch and derivative code runs.
fn ros_text() -> impl Strategy<Value = String> {
    (proptest::collection::vec((1i64..50_000_000, -1e3f64..1e3, -1.0f64..1.0, -1.0f64..1.0), 0..60), any::<bool>())
        .prop_map(|(rows, quat)| {
            let mut s = String::from(if quat { "time,a,qx,qy,qz,qw\n" } else { "time,a,b\n" });
            let mut t = 0i64;
            for (dt, a, b, c) in rows {
                t += dt;
                if quat {
                    s.push_str(&format!("{t},{a},{b},{c},{},{}\n", b * c, c - b));
                } else {
                    s.push_str(&format!("{t},{a},{b}\n"));
                }
            }
            s
        })
}

fn all_readers(bytes: &[u8]) {
    let path = Path::new("fuzz.csv");
    if let Ok(d) = parse_csv(bytes, path) {
        d.validate().unwrap();
    }
    if let Ok(s) = parse_states_csv(bytes, path) {
        assert_eq!(s.x.len() % s.p, 0);
    }
    for opts in [RecordingOptions::default(), RecordingOptions::default().savgol(3, 1)] {
        if let Ok((d, report, _)) = parse_ros_demonstration(bytes, path, &opts) {
            d.validate().unwrap();
            assert_eq!(d.len(), report.samples);
            assert_eq!(report.rows, report.samples + report.dropped());
        }
    }
    let dir = tempfile::tempdir().unwrap();
    for name in ["f.npz", "f.csv"] {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        if name.ends_with("npz") {
            let _ = read_npz(&p);
        }
        let _ = read_states(&p);
        let _ = read_demonstrations(&[p], &RecordingOptions::default());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        all_readers(&bytes);
    }

    #[test]
    fn random_csv_never_panics(text in csv_text()) {
        all_readers(text.as_bytes());
    }

    #[test]
    fn random_recordings_never_panic(text in ros_text()) {
        all_readers(text.as_bytes());
    }

    #[test]
    fn corrupted_npz_never_panics(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6)) {
        // A valid Dataset .npz with a few bytes changed.
        let d = nullspace::Dataset::from_states_actions(2, 2, vec![0.0, 1.0, 2.0, 3.0], vec![1.0, 0.0, 0.0, 1.0]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.npz");
        nullspace::data::npz::write_npz(&d, &p).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        for (at, b) in edits {
            let k = at.index(bytes.len());
            bytes[k] = b;
        }
        std::fs::write(&p, &bytes).unwrap();
        if let Ok(r) = read_npz(&p) {
            r.validate().unwrap();
        }
    }

    #[test]
    fn broken_bundles_never_panic(which in 0usize..3, bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        // A bundle directory whose bundle.json, constraint.json or policy.json is garbage.
        let dir = tempfile::tempdir().unwrap();
        let b = dir.path().join("model");
        std::fs::create_dir(&b).unwrap();
        let meta = r#"{"format":"nullspace-model-bundle","version":1,"p":1,"q":1,"phi":{"kind":"identity"},"state_names":null,"groups":[]}"#;
        std::fs::write(b.join("bundle.json"), meta).unwrap();
        let name = ["bundle.json", "constraint.json", "policy.json"][which];
        std::fs::write(b.join(name), &bytes).unwrap();
        prop_assert!(Bundle::load(&b).is_err());
    }

    #[test]
    fn zip_like_bytes_never_panic(tail in proptest::collection::vec(any::<u8>(), 0..300)) {
        // Starts like a zip archive, so the npz reader gets past its first check.
        let mut bytes = b"PK\x03\x04".to_vec();
        bytes.extend(tail);
        all_readers(&bytes);
    }
}
