//! Velocities from recorded positions: a circle sampled at 50 Hz with ±4 ms time stamp jitter,
//! with and without inserted glitches, read back through the ROS-bag CSV reader.

use nullspace::recording::{parse_ros_demonstration, RecordingOptions};
use rand::Rng;
use std::path::Path;

const R: f64 = 0.1;
const OMEGA: f64 = 2.0 * std::f64::consts::PI / 3.0; // the wiping circle's rate (docs/methods.md §2.2)
const CX: f64 = 0.5;
const CY: f64 = 0.2;

/// Time stamps (ns) at 50 Hz with uniform jitter of ±4 ms, starting at a ROS-like epoch.
fn stamps(n: usize, seed: u64) -> Vec<i64> {
    let mut rng = nullspace::rng::stream(seed, &[0]);
    (0..n)
        .map(|i| 1_700_000_000_000_000_000 + i as i64 * 20_000_000 + rng.random_range(-4_000_000..=4_000_000))
        .collect()
}

/// Rows (x, y, z, qx, qy, qz, qw) of a circle, the tool yawing with the phase.
fn circle(stamps: &[i64]) -> Vec<[f64; 7]> {
    stamps
        .iter()
        .map(|&s| {
            let t = (s - stamps[0]) as f64 * 1e-9;
            let a = OMEGA * t;
            [CX + R * a.cos(), CY + R * a.sin(), 0.3, 0.0, 0.0, (a / 2.0).sin(), (a / 2.0).cos()]
        })
        .collect()
}

fn to_csv(stamps: &[i64], rows: &[[f64; 7]]) -> String {
    let mut s = String::from("%time,field.header.seq,field.header.frame_id,ee.x,ee.y,ee.z,ee.qx,ee.qy,ee.qz,ee.qw\n");
    for (k, (t, r)) in stamps.iter().zip(rows).enumerate() {
        s.push_str(&format!("{t},{k},base"));
        for v in r {
            s.push_str(&format!(",{v:?}"));
        }
        s.push('\n');
    }
    s
}

/// Largest relative error of the planar speed against the truth `R·ω`.
fn worst_speed_error(d: &nullspace::Dataset) -> f64 {
    (0..d.len())
        .map(|i| {
            let u = d.u(i);
            ((u[0].hypot(u[1]) - R * OMEGA) / (R * OMEGA)).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn jittered_circle_gives_speeds_within_one_percent() {
    let t = stamps(400, 1);
    let csv = to_csv(&t, &circle(&t));
    let (d, report, names) =
        parse_ros_demonstration(csv.as_bytes(), Path::new("circle.csv"), &RecordingOptions::default()).unwrap();
    assert_eq!(names, ["ee.x", "ee.y", "ee.z", "ee.qx", "ee.qy", "ee.qz", "ee.qw"]);
    assert_eq!((d.len(), report.dropped()), (400, 0));
    let worst = worst_speed_error(&d);
    println!("worst relative speed error {worst:.3e}");
    assert!(worst < 0.01, "worst relative speed error {worst}");
    // Against the independent uniform-spacing assumption the same data are far off: the jitter
    // matters, and the fit in real time is what removes it.
    let naive = (1..d.len() - 1)
        .map(|i| {
            let dx = d.x(i + 1)[0] - d.x(i - 1)[0];
            let dy = d.x(i + 1)[1] - d.x(i - 1)[1];
            ((dx.hypot(dy) / 0.04 - R * OMEGA) / (R * OMEGA)).abs()
        })
        .fold(0.0, f64::max);
    assert!(naive > 0.1, "uniform-spacing differences should be off by the jitter, got {naive}");
    // The quaternion's rate: |dq/dt| = ω/2 for a rotation about one axis at rate ω.
    for i in 0..d.len() {
        let dq: f64 = d.u(i)[3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((dq - OMEGA / 2.0).abs() < 0.01 * OMEGA / 2.0, "row {i}: |dq/dt| = {dq}");
    }
}

#[test]
fn inserted_sign_flip_glitches_are_all_found_and_no_clean_row_dropped() {
    for seed in 0..SEEDS {
        glitches_found(seed);
    }
}

/// Independent recordings (jitter and glitch rows) checked by the glitch test.
const SEEDS: u64 = 5;

fn glitches_found(seed: u64) {
    let n = 500;
    let t = stamps(n, 100 + seed);
    let mut rows = circle(&t);
    // The recorder switches quaternion hemisphere for good at row 300: not a glitch.
    for r in rows.iter_mut().skip(300) {
        for v in &mut r[3..7] {
            *v = -*v;
        }
    }
    // Glitches at random rows, at least 4 apart, including both ends. None next to the
    // switch: a flipped row 299 (or 301) with the switch at 300 is the same data as a switch at
    // 299 (or a flipped row 300 with the switch at 301), so nothing could tell them apart.
    let mut rng = nullspace::rng::stream(7, &[seed]);
    let mut glitch_rows: Vec<usize> = vec![0, n - 1];
    while glitch_rows.len() < 40 {
        let k = rng.random_range(0..n);
        if glitch_rows.iter().all(|&g| g.abs_diff(k) >= 4) && k.abs_diff(300) >= 2 {
            glitch_rows.push(k);
        }
    }
    glitch_rows.sort_unstable();
    let mut kinds = [0usize; 3];
    for (m, &k) in glitch_rows.iter().enumerate() {
        match m % 3 {
            0 => {
                for v in &mut rows[k][3..7] {
                    *v = -*v; // quaternion q → −q
                }
            }
            1 => rows[k][0] = -rows[k][0], // position sign flip x → −x
            _ => rows[k][1] = -rows[k][1], // y → −y
        }
        kinds[m % 3] += 1;
    }
    let csv = to_csv(&t, &rows);
    let (d, report, _) =
        parse_ros_demonstration(csv.as_bytes(), Path::new("glitchy.csv"), &RecordingOptions::default()).unwrap();
    // File rows are 1-based with the header as row 1.
    let expected_flips: Vec<usize> =
        glitch_rows.iter().enumerate().filter(|(m, _)| m % 3 == 0).map(|(_, &k)| k + 2).collect();
    let expected_jumps: Vec<usize> =
        glitch_rows.iter().enumerate().filter(|(m, _)| m % 3 != 0).map(|(_, &k)| k + 2).collect();
    assert_eq!(report.sign_flips, expected_flips);
    assert_eq!(report.jumps, expected_jumps);
    assert_eq!(report.hemisphere_switches, 1);
    assert_eq!(d.len(), n - glitch_rows.len());
    let kept: Vec<i64> = (0..n).filter(|k| !glitch_rows.contains(k)).map(|k| k as i64).collect();
    assert_eq!(d.labels.step, kept, "the kept rows are exactly the clean ones");
    let w = report.warning().unwrap();
    assert!(w.contains(&format!("dropped {} of {n}", glitch_rows.len())) && w.contains("glitchy.csv"), "{w}");
    let worst = worst_speed_error(&d);
    println!("with {} glitches dropped: worst relative speed error {worst:.3e}", glitch_rows.len());
    assert!(worst < 0.01, "worst relative speed error {worst}");
    // Sign-continuous quaternions: no sign change between consecutive kept samples.
    for i in 1..d.len() {
        let dot: f64 = (3..7).map(|c| d.x(i)[c] * d.x(i - 1)[c]).sum();
        assert!(dot > 0.9, "sample {i}: dot {dot}");
    }
}

#[test]
fn clean_noisy_recording_loses_no_rows() {
    // Sensor noise of 0.1 mm on a slow, stop-and-go motion must not be mistaken for jumps.
    let n = 1000;
    let t = stamps(n, 3);
    let mut rng = nullspace::rng::stream(9, &[2]);
    let noise = rand_distr::Normal::new(0.0, 1e-4).unwrap();
    let mut s = String::from("time,j1,j2\n");
    for &st in &t {
        let tt = (st - t[0]) as f64 * 1e-9;
        let j1 = if tt < 5.0 { 0.0 } else { (tt - 5.0).powi(2).min(4.0) };
        let j2 = (0.7 * tt).sin();
        s.push_str(&format!("{st},{:?},{:?}\n", j1 + rng.sample(noise), j2 + rng.sample(noise)));
    }
    let (d, report, _) =
        parse_ros_demonstration(s.as_bytes(), Path::new("noisy.csv"), &RecordingOptions::default()).unwrap();
    assert_eq!(report.dropped(), 0, "{:?}", report.warning());
    assert_eq!(d.len(), n);
}
