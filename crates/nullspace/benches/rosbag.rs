//! Criterion benchmark of reading a ROS 2 bag: a 1 000 Hz, 10-minute recording of a 7-joint arm
//! (600 000 `sensor_msgs/msg/JointState` messages, joint order permuted on every other message,
//! zstd-compressed MCAP chunks, beside a 10 Hz unrelated topic), read into joint positions, then
//! into states and Savitzky–Golay velocities with glitch detection (`read_demonstrations`, what
//! `nullspace learn` does before learning). Target: under 2 s (docs/recordings.md).
//!
//! `NULLSPACE_BENCH_BAG=FILE cargo bench -p nullspace --bench rosbag` only writes the bag to FILE
//! (to time `nullspace learn FILE` on it) and measures nothing.

use criterion::{criterion_group, Criterion};
use nullspace::recording::rosbag::{bag, read_bag, BagOptions};
use nullspace::recording::{read_demonstrations, RecordingOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

const JOINTS: [&str; 7] = ["A1", "A2", "E1", "A3", "A4", "A5", "A6"];
const MESSAGES: u64 = 600_000;

/// A little-endian CDR JointState message (the layout rmw writes).
fn joint_state(stamp: u64, names: &[&str], pos: &[f64]) -> Vec<u8> {
    fn pad(b: &mut Vec<u8>, a: usize) {
        while !(b.len() - 4).is_multiple_of(a) {
            b.push(0);
        }
    }
    fn u32(b: &mut Vec<u8>, v: u32) {
        pad(b, 4);
        b.extend(v.to_le_bytes());
    }
    let mut b = vec![0, 1, 0, 0];
    u32(&mut b, (stamp / 1_000_000_000) as u32);
    u32(&mut b, (stamp % 1_000_000_000) as u32);
    u32(&mut b, 1);
    b.push(0);
    u32(&mut b, names.len() as u32);
    for n in names {
        u32(&mut b, n.len() as u32 + 1);
        b.extend(n.as_bytes());
        b.push(0);
    }
    u32(&mut b, pos.len() as u32);
    for &v in pos {
        pad(&mut b, 8);
        b.extend(v.to_le_bytes());
    }
    u32(&mut b, 0);
    u32(&mut b, 0);
    b
}

fn write_bag(path: &Path) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).create(f).unwrap();
    let js = w.add_schema("sensor_msgs/msg/JointState", "ros2msg", b"").unwrap();
    let js = w.add_channel(js, "/joint_states", "cdr", &BTreeMap::new()).unwrap();
    let other = w.add_schema("std_msgs/msg/String", "ros2msg", b"").unwrap();
    let other = w.add_channel(other, "/chatter", "cdr", &BTreeMap::new()).unwrap();
    let reversed: Vec<&str> = JOINTS.iter().rev().copied().collect();
    for i in 0..MESSAGES {
        let stamp = 1_700_000_000_000_000_000 + i * 1_000_000;
        let t = i as f64 * 1e-3;
        let mut q: Vec<f64> = (0..7).map(|j| (0.3 * t + j as f64).sin() * 0.8).collect();
        let names = if i % 2 == 0 {
            JOINTS.to_vec()
        } else {
            q.reverse();
            reversed.clone()
        };
        let h =
            mcap::records::MessageHeader { channel_id: js, sequence: i as u32, log_time: stamp, publish_time: stamp };
        w.write_to_known_channel(&h, &joint_state(stamp, &names, &q)).unwrap();
        if i % 100 == 0 {
            let h =
                mcap::records::MessageHeader { channel_id: other, sequence: 0, log_time: stamp, publish_time: stamp };
            w.write_to_known_channel(&h, &[0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]).unwrap();
        }
    }
    w.finish().unwrap();
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path: PathBuf = dir.path().join("big.mcap");
    write_bag(&path);
    let joints: Vec<String> = JOINTS.iter().map(|s| s.to_string()).collect();
    let opts = BagOptions { joints: Some(joints), ..Default::default() };
    let files = bag::locate(&path).unwrap().unwrap();
    let mut g = c.benchmark_group("rosbag");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("read 600 000 JointState messages (MCAP, zstd)", |b| {
        b.iter(|| {
            let d = read_bag(&path, &files, &opts).unwrap();
            assert_eq!(d[0].table.stamps.len(), MESSAGES as usize);
        })
    });
    let ropts = RecordingOptions::default().bag(opts.clone());
    g.bench_function("read_demonstrations: positions, glitches, velocities", |b| {
        b.iter(|| {
            let d = read_demonstrations(std::slice::from_ref(&path), &ropts).unwrap();
            assert_eq!(d.dataset.len(), MESSAGES as usize);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    if let Some(path) = std::env::var_os("NULLSPACE_BENCH_BAG") {
        write_bag(Path::new(&path));
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
