//! No `unwrap` on the paths that read user data, and every `expect` there states an invariant the
//! code has just established (a fixed-width slice, a shape already checked), listed here with
//! its message. A new `unwrap`, or an `expect` with a message not listed, fails this test: turn
//! it into an error (`?`) or, if it is an invariant, add its message below.

use std::path::{Path, PathBuf};

/// The readers of files, recordings, robots and models (relative to the crate root).
const READERS: &[&str] =
    &["src/data", "src/recording", "src/robot", "src/sim/scene.rs", "src/policy/file.rs", "src/constraint/model.rs"];

/// The `expect` messages of invariants on those paths.
const INVARIANTS: &[&str] = &[
    "shape checked by Dataset::validate",
    "4 bytes",
    "8 bytes",
    "set above",
    "task topics are numbered only with a task source",
    "selected by topic id",
    "non-empty",
    "on the chain",
    "the LWR-III scene parses",
    "a policy always serialises",
    // Scene::derived: its candidates are the ranked poses (checked non-empty) × the drops
    "at least one candidate",
];

fn rust_files(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_dir() {
        let mut entries: Vec<_> = std::fs::read_dir(p).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for e in entries {
            rust_files(&e, out);
        }
    } else if p.extension().is_some_and(|e| e == "rs") {
        out.push(p.to_path_buf());
    }
}

#[test]
fn readers_of_user_data_neither_unwrap_nor_expect_without_an_invariant() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for r in READERS {
        rust_files(&root.join(r), &mut files);
    }
    assert!(files.len() > 20, "the readers moved: {} files found", files.len());
    let mut bad = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        // the unit tests at the end of a file may unwrap
        let body = text.split("#[cfg(test)]").next().unwrap_or("");
        for (i, line) in body.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            let at = format!("{}:{}", f.strip_prefix(root).unwrap().display(), i + 1);
            if code.contains(".unwrap()") {
                bad.push(format!("{at}: unwrap: {}", line.trim()));
            }
            if let Some(k) = code.find(".expect(\"") {
                let msg = &code[k + 9..];
                let msg = &msg[..msg.find('"').unwrap_or(msg.len())];
                if !INVARIANTS.contains(&msg) {
                    bad.push(format!("{at}: expect(\"{msg}\") is not a listed invariant"));
                }
            }
        }
    }
    assert!(bad.is_empty(), "on user-data paths:\n{}", bad.join("\n"));
}
