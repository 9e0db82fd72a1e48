//! A deterministic mutation fuzzer over every reader of user files, run by `cargo test`: the seed
//! corpus in `tests/fuzz_corpus/` (a Dataset as `.npz` and CSV, a ROS CSV, constraint and policy
//! models, a model bundle, a DH robot, a URDF, a scene, `.npy` headers, ROS 2 bags as MCAP and
//! SQLite 3 files written by the `rosbags` package, `make_bags.py`) is mutated (bit flips,
//! interesting bytes and numbers, cut, repeated and spliced ranges, re-zipped `.npz` members) and
//! each mutant read. Every read must end in `Ok` or an error of one line, without a panic,
//! within [`CASE_SECONDS`], under an address-space limit of [`MEMORY_LIMIT`] bytes.
//!
//! Longer runs (docs/robustness.md): `NULLSPACE_FUZZ_ITERATIONS=20000 NULLSPACE_FUZZ_SEED=7 cargo
//! test --release -p nullspace --test fuzz_readers -- --nocapture`; a failing mutant is written to
//! `target/fuzz-failures/`, to be added to the corpus once fixed.

use nullspace::constraint::ConstraintModel;
use nullspace::policy::Policy;
use nullspace::recording::{Bundle, RecordingOptions};
use nullspace::robot::{ChainEnds, Robot};
use std::io::{Read, Write};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Mutants per seed file, unless `NULLSPACE_FUZZ_ITERATIONS` says otherwise.
const ITERATIONS: usize = 1000;
/// Longest a single read may take before the run counts as a hang.
const CASE_SECONDS: u64 = 20;
/// Address-space limit of the fuzzing process: a mutant that makes a reader allocate more aborts it.
const MEMORY_LIMIT: u64 = 3 << 30;

/// splitmix64: a small deterministic generator, so that a failure is reproduced by its seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Numbers and bytes that reach the edges of the readers' checks.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "inf",
    "-1",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999",
    "1.5",
    "0x10",
    "",
    "3000",
    "1e5",
];
const BYTES: &[u8] = b"\x00\xff\x7f\x80,;\t\n\r\"'{}[]()-+.e9:=# ";

/// One mutation of `data`, drawing from `corpus` for splices.
fn mutate(data: &[u8], corpus: &[Vec<u8>], rng: &mut Rng) -> Vec<u8> {
    let mut d = data.to_vec();
    for _ in 0..1 + rng.below(3) {
        let n = d.len();
        match rng.below(8) {
            0 if n > 0 => {
                let i = rng.below(n);
                d[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                d[i] = BYTES[rng.below(BYTES.len())];
            }
            2 if n > 0 => d.truncate(rng.below(n)),
            3 if n > 0 => {
                let (a, len) = (rng.below(n), 1 + rng.below(64));
                d.drain(a..(a + len).min(n));
            }
            4 if n > 0 => {
                let (a, len) = (rng.below(n), 1 + rng.below(256));
                let chunk = d[a..(a + len).min(n)].to_vec();
                let at = rng.below(n);
                d.splice(at..at, chunk.iter().copied().cycle().take(chunk.len() * (1 + rng.below(4))));
            }
            5 => {
                // a number-like token replaced by an interesting one
                let starts: Vec<usize> = (0..n).filter(|&i| d[i].is_ascii_digit()).collect();
                if let Some(&s) = starts.get(rng.below(starts.len())) {
                    let end = (s..n).find(|&i| !(d[i].is_ascii_alphanumeric() || b".-+".contains(&d[i]))).unwrap_or(n);
                    d.splice(s..end, NUMBERS[rng.below(NUMBERS.len())].bytes());
                }
            }
            6 => {
                let other = &corpus[rng.below(corpus.len())];
                if !other.is_empty() {
                    let (a, len) = (rng.below(other.len()), 1 + rng.below(128));
                    let at = rng.below(n + 1);
                    d.splice(at..at, other[a..(a + len).min(other.len())].iter().copied());
                }
            }
            _ if n > 0 => {
                // a line repeated (a header column twice, a row twice)
                let i = rng.below(n);
                let s = d[..i].iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
                let e = d[i..].iter().position(|&b| b == b'\n').map_or(n, |p| i + p + 1);
                let line = d[s..e].to_vec();
                d.splice(e..e, line);
            }
            _ => d.extend_from_slice(NUMBERS[rng.below(NUMBERS.len())].as_bytes()),
        }
    }
    d
}

/// The members of a stored or deflated zip archive.
fn unzip(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes)).expect("a seed archive");
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut v = Vec::new();
            f.read_to_end(&mut v).unwrap();
            (f.name().to_string(), v)
        })
        .collect()
}

/// A stored zip archive of `members`, as `np.savez` writes.
fn rezip(members: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, data) in members {
        z.start_file(name.as_str(), opts).unwrap();
        z.write_all(data).unwrap();
    }
    z.finish().unwrap().into_inner()
}

/// What went wrong with one mutant.
struct Failure {
    reader: &'static str,
    case: String,
    what: String,
    input: Vec<u8>,
}

/// Runs `read` on `input`, catching a panic; an error must be one line.
fn check(
    reader: &'static str,
    case: String,
    input: Vec<u8>,
    read: impl FnOnce(&[u8]) -> Option<String>,
) -> Option<Failure> {
    match std::panic::catch_unwind(AssertUnwindSafe(|| read(&input))) {
        Ok(None) => None,
        Ok(Some(message)) if !message.contains('\n') => None,
        Ok(Some(message)) => {
            Some(Failure { reader, case, what: format!("an error of several lines: {message}"), input })
        }
        Err(p) => {
            let m = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned());
            Some(Failure { reader, case, what: format!("panic: {}", m.unwrap_or_default()), input })
        }
    }
}

/// The error message of a result, `None` for `Ok`.
fn message<T>(r: nullspace::Result<T>) -> Option<String> {
    r.err().map(|e| e.to_string())
}

/// A reader of one kind of user file, given the mutated bytes written to `path`.
type Reader = fn(&Path, &[u8]) -> Option<String>;

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

fn read_npz(p: &Path, b: &[u8]) -> Option<String> {
    write(p, b);
    message(nullspace::data::npz::read_npz(p))
}

fn read_dataset_csv(p: &Path, b: &[u8]) -> Option<String> {
    write(p, b);
    message(nullspace::data::csv::read_csv(p))
}

fn read_ros_csv(p: &Path, b: &[u8]) -> Option<String> {
    write(p, b);
    let ros = message(nullspace::recording::read_ros_csv(p, &RecordingOptions::default()));
    ros.or_else(|| message(nullspace::recording::read_states(p)))
}

/// A bag file as `learn` reads it: joint states by name, with task points from `/tf`.
fn read_bag(p: &Path, b: &[u8]) -> Option<String> {
    use nullspace::recording::rosbag::{bag, read_bag, tf::TaskSource};
    write(p, b);
    let joints = (1..=7).map(|k| format!("joint{k}")).collect();
    let task = TaskSource::Frame { target: "target".into(), reference: Some("surface".into()), axes: vec![0, 1] };
    let opts = nullspace::recording::BagOptions { joints: Some(joints), task: Some(task), ..Default::default() };
    let read = bag::locate(p).and_then(|files| match files {
        Some(files) => read_bag(p, &files, &opts).map(|_| ()),
        None => Err(nullspace::Error::Invalid(format!("{}: not a bag", p.display()))),
    });
    message(read).or_else(|| {
        message(nullspace::recording::read_demonstrations(&[p.to_path_buf()], &RecordingOptions::default().bag(opts)))
    })
}

fn read_constraint(p: &Path, b: &[u8]) -> Option<String> {
    write(p, b);
    message(ConstraintModel::load(p))
}

fn read_policy(p: &Path, b: &[u8]) -> Option<String> {
    write(p, b);
    match Policy::load(p) {
        // a policy that loads predicts at a state without panicking
        Ok(policy) => message(policy.predict_all(&vec![0.5; policy.p()])),
        Err(e) => Some(e.to_string()),
    }
}

fn read_robot_toml(_: &Path, b: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(b);
    message(Robot::from_toml_str(&text))
}

fn read_urdf(_: &Path, b: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(b);
    message(Robot::from_urdf_str(&text, "fuzz.urdf", &ChainEnds::default()))
}

fn read_scene(_: &Path, b: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(b);
    message(nullspace::sim::Scene::from_toml_str(&text, &Robot::lwr3(), "fuzz.scene.toml"))
}

fn read_npy_header(_: &Path, b: &[u8]) -> Option<String> {
    // as a reader reports it: inside the library's error
    nullspace::data::npy::parse_header(b).err().map(|e| nullspace::Error::Invalid(e).to_string())
}

/// `bundle.json`, `constraint.json` or `policy.json` of a bundle mutated, the others as seeded.
fn read_bundle(dir: &Path, seeds: &[(String, Vec<u8>)], which: usize, b: &[u8]) -> Option<String> {
    for (k, (name, seed)) in seeds.iter().enumerate() {
        write(&dir.join(name), if k == which { b } else { seed });
    }
    message(Bundle::load(dir))
}

#[cfg(unix)]
fn limit_memory() {
    let limit = libc::rlimit { rlim_cur: MEMORY_LIMIT, rlim_max: libc::RLIM_INFINITY };
    // SAFETY: setrlimit with a valid struct; only this test process is limited.
    unsafe {
        let mut old = std::mem::zeroed::<libc::rlimit>();
        if libc::getrlimit(libc::RLIMIT_AS, &mut old) == 0 {
            let limit = libc::rlimit { rlim_max: old.rlim_max, ..limit };
            if old.rlim_max == libc::RLIM_INFINITY || old.rlim_max >= MEMORY_LIMIT {
                libc::setrlimit(libc::RLIMIT_AS, &limit);
            }
        }
    }
}

#[cfg(not(unix))]
fn limit_memory() {}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

#[test]
fn every_reader_survives_mutated_files() {
    limit_memory();
    let iterations = env_or("NULLSPACE_FUZZ_ITERATIONS", ITERATIONS as u64) as usize;
    let seed = env_or("NULLSPACE_FUZZ_SEED", 1);
    let corpus_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_corpus");
    let seed_of = |name: &str| std::fs::read(corpus_dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let tmp = tempfile::tempdir().unwrap();

    // A watchdog: a read that takes longer than CASE_SECONDS ends the run as a hang.
    static STARTED: AtomicU64 = AtomicU64::new(0);
    let epoch = Instant::now();
    std::thread::spawn(move || loop {
        std::thread::sleep(Duration::from_millis(500));
        let started = STARTED.load(Ordering::Relaxed);
        if started > 0 && (epoch.elapsed().as_millis() as u64).saturating_sub(started) > CASE_SECONDS * 1000 {
            eprintln!("fuzz: a read has run for more than {CASE_SECONDS} s: a hang");
            std::process::exit(1);
        }
    });

    let npy_headers: Vec<Vec<u8>> = unzip(&seed_of("data.npz"))
        .into_iter()
        .map(|(_, v)| {
            let len = 10 + u16::from_le_bytes([v[8], v[9]]) as usize;
            v[..len.min(v.len())].to_vec()
        })
        .collect();
    let files: Vec<(&'static str, &str, Reader)> = vec![
        ("npz", "data.npz", read_npz),
        ("dataset csv", "data.csv", read_dataset_csv),
        ("ros csv", "ros.csv", read_ros_csv),
        ("constraint model", "constraint.json", read_constraint),
        ("policy", "policy.json", read_policy),
        ("policy", "policy-rbf.json", read_policy),
        ("robot toml", "ur5.toml", read_robot_toml),
        ("urdf", "panda.urdf", read_urdf),
        ("scene", "lwr3.scene.toml", read_scene),
        ("rosbag2 mcap", "joints.mcap", read_bag),
        ("rosbag2 sqlite3", "joints.db3", read_bag),
    ];
    let corpus: Vec<Vec<u8>> = files.iter().map(|(_, f, _)| seed_of(f)).chain(npy_headers.iter().cloned()).collect();
    let mut rng = Rng(seed);
    let mut failures = Vec::new();
    let mut cases = 0usize;
    let mut run =
        |reader: &'static str, case: String, input: Vec<u8>, read: &mut dyn FnMut(&[u8]) -> Option<String>| {
            STARTED.store(epoch.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
            failures.extend(check(reader, case, input, read));
            STARTED.store(0, Ordering::Relaxed);
            cases += 1;
        };
    for (reader, file, read) in &files {
        let seed_bytes = seed_of(file);
        let path = tmp.path().join(file);
        for i in 0..iterations {
            let input = mutate(&seed_bytes, &corpus, &mut rng);
            run(reader, format!("{file} #{i}"), input, &mut |b| read(&path, b));
        }
    }
    // `.npz` members mutated inside an intact archive (the zip's CRCs no longer stop them)
    let members = unzip(&seed_of("data.npz"));
    let path = tmp.path().join("members.npz");
    for i in 0..iterations {
        let mut m = members.clone();
        let k = rng.below(m.len());
        let body = &m[k].1;
        // mostly the header, where the shapes and types are declared
        let cut = (10 + u16::from_le_bytes([body[8], body[9]]) as usize).min(body.len());
        let (head, rest) = body.split_at(if rng.below(4) == 0 { body.len() } else { cut });
        let mut mutated = mutate(head, &corpus, &mut rng);
        mutated.extend_from_slice(rest);
        if rng.below(8) == 0 {
            m.remove(rng.below(m.len())); // a member missing
        }
        if let Some(member) = m.get_mut(k) {
            member.1 = mutated;
        }
        run("npz member", format!("members #{i}"), rezip(&m), &mut |b| read_npz(&path, b));
    }
    for (h, header) in npy_headers.iter().enumerate() {
        for i in 0..iterations {
            let input = mutate(header, &corpus, &mut rng);
            run("npy header", format!("header {h} #{i}"), input, &mut |b| read_npy_header(Path::new(""), b));
        }
    }
    // a model bundle, one file at a time
    let bundle = tmp.path().join("bundle");
    std::fs::create_dir(&bundle).unwrap();
    let seeds: Vec<(String, Vec<u8>)> = ["bundle.json", "constraint.json", "policy.json", "report.json"]
        .iter()
        .map(|n| (n.to_string(), seed_of(&format!("bundle/{n}"))))
        .collect();
    for i in 0..iterations {
        let which = rng.below(seeds.len());
        let input = mutate(&seeds[which].1, &corpus, &mut rng);
        run("bundle", format!("bundle/{} #{i}", seeds[which].0), input, &mut |b| {
            read_bundle(&bundle, &seeds, which, b)
        });
    }

    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-failures");
    for (k, f) in failures.iter().enumerate() {
        let _ = std::fs::create_dir_all(&out);
        let _ = std::fs::write(out.join(format!("{k}-{}", f.case.replace(['/', ' ', '#'], "_"))), &f.input);
        eprintln!("fuzz: {} ({}): {}", f.reader, f.case, f.what);
    }
    eprintln!("fuzz: {cases} mutants read, seed {seed}, {} failures", failures.len());
    assert!(failures.is_empty(), "{} of {cases} mutants failed (written to {})", failures.len(), out.display());
}
