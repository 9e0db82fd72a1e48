//! The Dataset CSV against the Dataset `.npz`: the same data, written both ways and read back,
//! are bit for bit the dataset that was written.

use nullspace::data::csv::{read_csv, write_csv};
use nullspace::data::npz::{read_npz, write_npz};
use nullspace::data::{Dataset, Labels};
use rand::Rng;

fn random_dataset(n: usize, p: usize, q: usize, t: usize, seed: u64) -> Dataset {
    let mut rng = nullspace::rng::stream(seed, &[0]);
    // Magnitudes across the whole range, negative zero and subnormals included.
    let specials = [0.0, -0.0, 1e-310, -5e-324, 1e300, -1.7976931348623157e308, 0.1, 1.0 / 3.0];
    let mut draw = |k: usize| -> Vec<f64> {
        (0..k)
            .map(|_| {
                if rng.random_range(0..10) == 0 {
                    specials[rng.random_range(0..specials.len())]
                } else {
                    let e: i32 = rng.random_range(-30..30);
                    rng.random_range(-1.0..1.0) * 10f64.powi(e)
                }
            })
            .collect()
    };
    let (x, u, uf, pi, nn, phi) =
        (draw(n * p), draw(n * q), draw(n * q), draw(n * q), draw(n * q * q), draw(n * t * q));
    let labels = Labels {
        constraint: (0..n as i64).map(|i| i % 3 - 1).collect(),
        pose: (0..n as i64).map(|i| i64::MAX - i).collect(),
        trajectory: (0..n as i64).map(|i| i64::MIN + i).collect(),
        step: (0..n as i64).collect(),
    };
    Dataset {
        p,
        q,
        x,
        u,
        u_full: Some(uf),
        pi: Some(pi),
        n: Some(nn),
        phi_a: Some((t, phi)),
        labels,
        task_points: None,
    }
}

#[test]
fn csv_and_npz_round_trips_are_exact_and_agree() {
    let dir = tempfile::tempdir().unwrap();
    for (seed, (n, p, q, t)) in [(200, 9, 7, 9), (1, 1, 1, 1), (50, 3, 12, 2)].into_iter().enumerate() {
        let d = random_dataset(n, p, q, t, seed as u64);
        let (c, z) = (dir.path().join("d.csv"), dir.path().join("d.npz"));
        write_csv(&d, &c).unwrap();
        write_npz(&d, &z).unwrap();
        let from_csv = read_csv(&c).unwrap();
        let from_npz = read_npz(&z).unwrap();
        // Bit-level equality (PartialEq would let -0.0 == 0.0 pass).
        let bits = |v: &[f64]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&from_csv.x), bits(&d.x));
        assert_eq!(bits(&from_csv.u), bits(&d.u));
        assert_eq!(bits(&from_csv.n.clone().unwrap()), bits(d.n.as_ref().unwrap()));
        assert_eq!(bits(&from_csv.phi_a.clone().unwrap().1), bits(&d.phi_a.as_ref().unwrap().1));
        assert_eq!(from_csv, d);
        assert_eq!(from_csv, from_npz);
    }
}

#[test]
fn minimal_csv_reads_like_minimal_npz() {
    // Only x and u: one group, steps numbered, nothing else invented.
    let dir = tempfile::tempdir().unwrap();
    let d = Dataset::from_states_actions(2, 1, vec![1.0, 2.0, 3.0, 4.0], vec![0.5, -0.5]).unwrap();
    let c = dir.path().join("m.csv");
    std::fs::write(&c, "x0, x1 ,u0\n1,2,0.5\n3,4,-0.5\n").unwrap();
    let r = read_csv(&c).unwrap();
    assert_eq!(r, d);
    assert!(r.pi.is_none() && r.n.is_none() && r.phi_a.is_none() && r.u_full.is_none());
}

#[test]
fn failed_write_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut d = random_dataset(3, 2, 2, 1, 9);
    d.x[1] = f64::NAN;
    let c = dir.path().join("bad.csv");
    assert!(write_csv(&d, &c).is_err());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
