//! What the benchmarks share: where their data come from.

use nullspace::Dataset;

/// The data a benchmark runs on: the Dataset `.npz` file the environment variable `var` names,
/// else `simulated()`. With a file, two versions of the library are timed on the same samples
/// (their simulators may differ), or a benchmark runs on a recording.
pub fn bench_data(var: &str, simulated: impl FnOnce() -> Dataset) -> Dataset {
    match std::env::var_os(var) {
        Some(path) => {
            let d = nullspace::data::npz::read_npz(std::path::Path::new(&path))
                .unwrap_or_else(|e| panic!("{var}={}: {e}", path.to_string_lossy()));
            eprintln!("{var}: {} samples from {}", d.len(), path.to_string_lossy());
            d
        }
        None => simulated(),
    }
}
