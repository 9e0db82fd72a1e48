//! The round trip of issue 5: simulate, export as a ROS bag would (time stamps and joint
//! positions at the simulator's dt = 0.05 s), read back, learn, and compare with learning from
//! the simulator's `.npz` directly.
//!
//! Data: fig-3.8-like joint-limit avoidance under end-effector coordinate constraints. There the
//! task-space part is zero (`b = 0`), so the executed motion is the null-space action itself,
//! `u_full = N(π + ε) = u`, and velocities from positions are exactly what the learners expect.
//! (For the wiping sets, `b ≠ 0` while the arm approaches its surface, so velocities from
//! positions hold the task-space part that the `.npz`'s `u` does not; the round trip would test
//! a different problem.) Noise-free, so trajectories from one pose are identical: one per pose.

use nullspace::data::Dataset;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::pipeline::{learn, LearnOptions};
use nullspace::recording::{
    read_demonstrations, Bundle, ColumnSelection, Demonstrations, RecordingOptions, VelocityAt,
};
use nullspace::robot::Robot;
use nullspace::sim::{simulate, Recipe, RecipeOptions};
use std::path::PathBuf;

const POSES: usize = 10;
const STEPS: usize = 60;
const DT_NS: i64 = 50_000_000;

/// Writes one demonstration (the samples `idx`, in step order) as a `rostopic echo -p` export of
/// a `sensor_msgs/JointState` topic: stamps, header, joint names and positions.
fn export(d: &Dataset, idx: &[usize], path: &std::path::Path) {
    let q = d.q;
    let mut s = String::from("%time,field.header.seq,field.header.stamp,field.header.frame_id");
    for j in 0..q {
        s.push_str(&format!(",field.name{j}"));
    }
    for j in 0..q {
        s.push_str(&format!(",field.position{j}"));
    }
    s.push('\n');
    for (k, &i) in idx.iter().enumerate() {
        let t = 1_600_000_000_000_000_000 + k as i64 * DT_NS;
        s.push_str(&format!("{t},{k},{t},base"));
        for j in 0..q {
            s.push_str(&format!(",lwr_joint_{}", j + 1));
        }
        for v in &d.x(i)[..q] {
            s.push_str(&format!(",{v:?}"));
        }
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

/// NPOE of a bundle group's `Ñ` on the simulator's true actions of the samples `idx`.
fn npoe_on_truth(b: &Bundle, label: i64, d: &Dataset, idx: &[usize]) -> f64 {
    let x: Vec<f64> = idx.iter().flat_map(|&i| d.x(i).iter().copied()).collect();
    let pred = b.predict(&x, None).unwrap();
    let g = pred.groups.iter().position(|&l| l == label).unwrap();
    let pi: Vec<f64> = idx.iter().flat_map(|&i| d.pi(i).unwrap().iter().copied()).collect();
    let var = nullspace::metrics::policy_variance(&pi, d.q);
    idx.iter()
        .enumerate()
        .map(|(k, &i)| {
            let u = d.u_view(i);
            (u - pred.projection(g, k) * u).norm_squared()
        })
        .sum::<f64>()
        / (idx.len() as f64 * var)
}

#[test]
fn ros_csv_round_trip_recovers_constraint_and_policy() {
    let opts = RecipeOptions { poses: Some(POSES), trajectories: Some(1), steps: Some(STEPS), ..Default::default() };
    let data = simulate(Recipe::Fig38, &opts).unwrap();
    let groups = data.groups();
    let last_set = *groups.keys().last().unwrap();
    let last_pose = POSES as i64 - 1;
    // Held out (fig-3.8's protocol): the last set's last pose; training shares neither.
    let test: Vec<usize> = (0..data.len())
        .filter(|&i| data.labels.constraint[i] == last_set && data.labels.pose[i] == last_pose)
        .collect();
    let train: Vec<usize> = (0..data.len())
        .filter(|&i| data.labels.constraint[i] != last_set && data.labels.pose[i] != last_pose)
        .collect();
    let test_data = data.subset(&test);

    // One ROS-bag CSV per training demonstration (constraint, pose), in that order.
    let dir = tempfile::tempdir().unwrap();
    let mut files: Vec<PathBuf> = Vec::new();
    let mut demos: Vec<Vec<usize>> = Vec::new();
    for (&c, idx) in &groups {
        for pose in 0..POSES as i64 - 1 {
            if c == last_set {
                continue;
            }
            let mut d: Vec<usize> = idx.iter().copied().filter(|&i| data.labels.pose[i] == pose).collect();
            d.sort_by_key(|&i| data.labels.step[i]);
            let path = dir.path().join(format!("demo_c{c}_p{pose}.csv"));
            export(&data, &d, &path);
            files.push(path);
            demos.push(d);
        }
    }
    let positions: Vec<String> = (0..data.q).map(|j| format!("field.position{j}")).collect();
    // The simulator integrates with explicit Euler, q_{k+1} = q_k + dt·u_k: the action of sample
    // k is the slope of the interval after it, so that is where the velocity is taken (at the
    // sample itself the polyline has two slopes, whose mean violates the constraint by O(dt):
    // NPOE ≈ 2.5e-3 instead). Noise-free motion at 20 Hz changes on the scale of a few samples,
    // so the window is short.
    let ropts = RecordingOptions::default()
        .columns(ColumnSelection { time: None, states: Some(positions) })
        .savgol(7, 3)
        .velocity_at(VelocityAt::Interval);
    let recorded = read_demonstrations(&files, &ropts).unwrap();
    for f in &recorded.files {
        assert_eq!(f.dropped(), 0, "clean simulated motion has no glitches: {:?}", f.warning());
    }
    assert_eq!(recorded.dataset.len(), train.len());

    let lopts = LearnOptions {
        phi: Some(nullspace::constraint::PhiSpec::Jacobian),
        robot: Some(Robot::lwr3()),
        dim: Some(3),
        ..Default::default()
    };
    let from_csv = learn(&recorded, &lopts).unwrap();

    // The constraint of every demonstration, checked on the simulator's true actions.
    let mut worst_npoe: f64 = 0.0;
    for (k, d) in demos.iter().enumerate() {
        let npoe = npoe_on_truth(&from_csv, k as i64, &data, d);
        worst_npoe = worst_npoe.max(npoe);
    }
    let worst_own = from_csv.report.as_ref().unwrap().groups.iter().map(|g| g.npoe).fold(0.0, f64::max);
    println!("round trip: worst NPOE over {} demonstrations {worst_npoe:.3e} (on true actions), {worst_own:.3e} (on the velocities)", demos.len());
    // 2e-3 with the v2 simulator: with 10 Euler substeps a step's position difference is the mean
    // of the substeps' actions, no longer the recorded u_full the velocities stood for (1e-3 in v1)
    assert!(worst_npoe < 5e-3, "worst NPOE {worst_npoe}");
    for g in &from_csv.report.as_ref().unwrap().groups {
        assert_eq!(g.dim, 3, "group {}: every fig-3.8 set holds 3 coordinates", g.label);
    }
    // Chosen from the spectrum, S is right for most of these short (60-sample) demonstrations
    // whose constrained eigenvalues are differentiation error spread over orders of magnitude
    // (19 of 27; a cluster bound without its floor got none right).
    let auto = learn(&recorded, &LearnOptions { dim: None, ..lopts.clone() }).unwrap();
    let right = auto.report.as_ref().unwrap().groups.iter().filter(|g| g.dim == 3).count();
    println!("S chosen from the spectrum: right for {right} of {} demonstrations", demos.len());
    assert!(right * 3 >= demos.len() * 2, "automatic S right for only {right} of {}", demos.len());

    // The same training samples straight from the simulator's data.
    let direct = Demonstrations {
        dataset: data.subset(&train),
        state_names: None,
        files: Vec::new(),
        groups: groups
            .keys()
            .filter(|&&c| c != last_set)
            .map(|&c| nullspace::recording::GroupSource { label: c, file: "sim".into(), original_label: c })
            .collect(),
    };
    let from_npz = learn(&direct, &lopts).unwrap();
    let ncpe = |b: &Bundle| {
        let pred = b.predict(&test_data.x, None).unwrap();
        PolicyErrors::evaluate(&test_data, &pred.pi).unwrap().ncpe.unwrap()
    };
    let (ncpe_csv, ncpe_npz) = (ncpe(&from_csv), ncpe(&from_npz));
    println!("held-out NCPE: from ROS CSV {ncpe_csv:.4e}, from .npz {ncpe_npz:.4e} (ratio {:.3})", ncpe_csv / ncpe_npz);
    // Within 2× or 5e-3: the selected model is near exact on the simulator's actions (NCPE
    // 1.3e-3), so what is left from CSV is the velocities' differentiation error (O(dt), the
    // constraint's NPOE of 2e-3 above), which a ratio alone would magnify.
    assert!(ncpe_csv <= 2.0 * ncpe_npz + 5e-3, "NCPE {ncpe_csv} from CSV vs {ncpe_npz} from npz");
    assert!(ncpe_npz < 0.5, "the direct policy must have learnt something: NCPE {ncpe_npz}");

    // The bundle survives its directory.
    let out = dir.path().join("model");
    from_csv.save(&out).unwrap();
    let back = Bundle::load(&out).unwrap();
    assert_eq!(back.predict(&test_data.x, None).unwrap(), from_csv.predict(&test_data.x, None).unwrap());
}
