//! The numbers the docs quote are what the commands print: every number in README.md and docs/*.md
//! marked `<!-- num:SOURCE PATH -->VALUE` is compared with the value at PATH in the JSON that the
//! command SOURCE writes, rounded to as many digits as the docs give; every code block marked
//! `<!-- output:SOURCE -->` must be the command's standard output, line for line (numbers on time
//! lines aside).
//!
//! A source is declared once per file: `<!-- num-source NAME = ARGS… -->`, ARGS a `nullspace`
//! command line (`demo …` writes `report.json` into its `--out` directory, `nullspace-demo/` by
//! default; `reproduce …` gets `--json FILE`). Each source runs once, in a temporary directory.
//! PATH is a dotted path into that JSON; `[k=v,…]` picks the one element of an array whose fields
//! have those values, `[i]` the i-th, a trailing `#` counts the elements matched, and a trailing
//! `*F` multiplies by F (e.g. `*100` for a per cent).
//!
//! `cargo test` checks the markers of the `demo` runs (seconds); the full check of every source
//! (minutes) is `cargo test --release --workspace --locked --test docs_numbers -- --ignored`.
//! When the code changes a number, rewrite the docs from a run instead of by hand:
//! `NULLSPACE_DOCS_WRITE=1 cargo test --release --workspace --locked --test docs_numbers -- --ignored`
//! replaces every marked value by the command's, at the precision the docs give, and fails only on
//! what it cannot rewrite (an output block is rewritten whole).

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository's root (this crate is `crates/nullspace-cli`).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// The Markdown files checked: README.md and every docs/*.md.
fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// What one run of a source gave: its JSON and its standard output.
struct Run {
    json: Value,
    stdout: String,
}

/// Runs `args` (a `nullspace` command line) in a fresh temporary directory.
fn run(args: &[String]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let mut full: Vec<String> = args.to_vec();
    let json_path = match args.first().map(String::as_str) {
        Some("demo") => {
            let out = args.iter().position(|a| a == "--out").map_or("nullspace-demo".into(), |k| args[k + 1].clone());
            dir.path().join(out).join("report.json")
        }
        Some("reproduce") => {
            let p = dir.path().join("out.json");
            full.extend(["--json".into(), p.display().to_string()]);
            p
        }
        other => panic!("a num-source runs `demo` or `reproduce`, not {other:?}"),
    };
    let started = std::time::Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_nullspace"))
        .args(&full)
        .current_dir(dir.path())
        .output()
        .expect("run nullspace");
    assert!(out.status.success(), "nullspace {}: {}", full.join(" "), String::from_utf8_lossy(&out.stderr));
    eprintln!("nullspace {}: {:.1} s", full.join(" "), started.elapsed().as_secs_f64());
    let text = std::fs::read_to_string(&json_path).unwrap_or_else(|e| panic!("{}: {e}", json_path.display()));
    Run { json: serde_json::from_str(&text).unwrap(), stdout: String::from_utf8(out.stdout).unwrap() }
}

/// One step of a path: a field, then filters on the array it holds.
fn step<'a>(values: Vec<&'a Value>, seg: &str) -> Result<Vec<&'a Value>, String> {
    let (name, filters) = match seg.find('[') {
        Some(k) => (&seg[..k], &seg[k..]),
        None => (seg, ""),
    };
    let mut cur: Vec<&Value> = if name.is_empty() {
        values
    } else {
        values.into_iter().map(|v| v.get(name).ok_or_else(|| format!("no field '{name}'"))).collect::<Result<_, _>>()?
    };
    for f in filters.split_inclusive(']') {
        let f = f.trim_start_matches('[').trim_end_matches(']');
        let mut next = Vec::new();
        for &v in &cur {
            let items = v.as_array().ok_or_else(|| format!("[{f}] on a non-array"))?;
            if let Ok(i) = f.parse::<usize>() {
                next.push(items.get(i).ok_or_else(|| format!("no element {i}"))?);
                continue;
            }
            let conds: Vec<(&str, &str)> = f
                .split(',')
                .map(|c| c.split_once('=').ok_or_else(|| format!("bad filter '{c}'")))
                .collect::<Result<_, _>>()?;
            next.extend(items.iter().filter(|item| {
                conds.iter().all(|(k, want)| match item.get(*k) {
                    Some(Value::String(s)) => s.as_str() == *want,
                    Some(other) => {
                        let text = other.to_string();
                        text == *want
                    }
                    None => false,
                })
            }));
        }
        cur = next;
    }
    Ok(cur)
}

/// The number at `path` in `json` ([module docs](self) for the syntax).
fn lookup(json: &Value, path: &str) -> Result<f64, String> {
    let (path, factor) = match path.rsplit_once('*') {
        Some((p, f)) => (p, f.parse::<f64>().map_err(|_| format!("bad factor '{f}'"))?),
        None => (path, 1.0),
    };
    let (path, count) = match path.strip_suffix('#') {
        Some(p) => (p, true),
        None => (path, false),
    };
    let mut cur = vec![json];
    let mut depth = 0;
    let mut seg = String::new();
    for c in path.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            '.' if depth == 0 => {
                cur = step(cur, &seg)?;
                seg.clear();
                continue;
            }
            _ => {}
        }
        seg.push(c);
    }
    cur = step(cur, &seg)?;
    if count {
        return Ok(cur.len() as f64 * factor);
    }
    match cur.as_slice() {
        [v] => v.as_f64().map(|x| x * factor).ok_or_else(|| format!("not a number: {v}")),
        other => Err(format!("{} values match", other.len())),
    }
}

/// `actual` written as `doc` is: the same number of decimals, or of mantissa decimals in `1.5e-3`
/// notation.
fn like(doc: &str, actual: f64) -> String {
    let s = match doc.split_once(['e', 'E']) {
        Some((mantissa, _)) => {
            let d = mantissa.split_once('.').map_or(0, |(_, f)| f.len());
            format!("{actual:.d$e}")
        }
        None => {
            let d = doc.split_once('.').map_or(0, |(_, f)| f.len());
            format!("{actual:.d$}")
        }
    };
    // "-0.00" reads as "0.00"
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// The number at the start of `text`: `-`, digits, a fraction, an exponent.
fn leading_number(text: &str) -> Option<&str> {
    let b = text.as_bytes();
    let mut k = 0;
    if b.first() == Some(&b'-') {
        k = 1;
    }
    let digits = |k: &mut usize| {
        let s = *k;
        while *k < b.len() && b[*k].is_ascii_digit() {
            *k += 1;
        }
        *k > s
    };
    if !digits(&mut k) {
        return None;
    }
    if b.get(k) == Some(&b'.') && b.get(k + 1).is_some_and(u8::is_ascii_digit) {
        k += 1;
        digits(&mut k);
    }
    if matches!(b.get(k), Some(b'e') | Some(b'E')) {
        let mut e = k + 1;
        if b.get(e) == Some(&b'-') {
            e += 1;
        }
        if digits(&mut e) {
            k = e;
        }
    }
    Some(&text[..k])
}

/// A line of output as compared: the numbers of a time line masked (timings are not
/// reproducible), and numbers of 1e-6 and below written `~0` (rounding level: their digits vary
/// with the machine's vector instructions, e.g. the exact zeros of an eigenvalue spectrum).
fn masked(line: &str) -> String {
    let l = line.trim_start();
    if l.starts_with("time:") || l.contains("Time (s):") {
        return line
            .split(|c: char| c.is_ascii_digit() || c == '.')
            .filter(|p| !p.is_empty())
            .collect::<Vec<_>>()
            .join("#");
    }
    let mut out = String::new();
    let mut rest = line.trim_end();
    while !rest.is_empty() {
        let starts_number = rest.starts_with(|c: char| c.is_ascii_digit())
            || (rest.starts_with('-') && rest[1..].starts_with(|c: char| c.is_ascii_digit()));
        // a number starts here only after a non-word character
        let after_word = out.chars().last().is_some_and(|c| c.is_alphanumeric() || c == '.' || c == '_');
        if starts_number && !after_word {
            let n = leading_number(rest).unwrap_or(&rest[..1]);
            let tiny = n.split_once('e').is_some_and(|(_, e)| e.parse::<i32>().is_ok_and(|e| e <= -6));
            out.push_str(if tiny { "~0" } else { n });
            rest = &rest[n.len()..];
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    // a masked number may be wider or narrower than the one it stands for: columns re-align
    out.split(' ').filter(|w| !w.is_empty()).collect::<Vec<_>>().join(" ")
}

/// A marker's parts: `(kind, body)` for `<!-- kind:body -->` or `<!-- num-source body -->`.
fn markers(text: &str) -> Vec<(usize, usize, String, String)> {
    let mut found = Vec::new();
    let mut at = 0;
    while let Some(k) = text[at..].find("<!--") {
        let start = at + k;
        let Some(len) = text[start..].find("-->") else { break };
        let end = start + len + 3;
        let inner = text[start + 4..end - 3].trim();
        if let Some(body) = inner.strip_prefix("num-source ") {
            found.push((start, end, "num-source".into(), body.trim().to_string()));
        } else if let Some((kind, body)) = inner.split_once(':') {
            if kind == "num" || kind == "output" {
                found.push((start, end, kind.to_string(), body.trim().to_string()));
            }
        }
        at = end;
    }
    found
}

/// Whether `cargo test` always checks a source: the `demo` runs (1.7 s, 1.8 s and 4.7 s on two
/// loaded cores). `reproduce` with five trials (10 s for table-3.2, 147 s for table-3.3 there)
/// runs with `-- --ignored`.
fn fast(args: &[String]) -> bool {
    args.first().is_some_and(|a| a == "demo")
}

#[test]
fn the_numbers_of_the_demo_runs_are_what_they_print() {
    check_docs(fast);
}

#[test]
#[ignore = "minutes: runs every source, reproduce table-3.3 with 5 trials among them"]
fn the_numbers_quoted_in_the_docs_are_what_the_commands_print() {
    check_docs(|_| true);
}

/// Checks (or, with `NULLSPACE_DOCS_WRITE`, rewrites) every marker whose source's command line
/// `wanted` accepts.
fn check_docs(wanted: impl Fn(&[String]) -> bool) {
    let write = std::env::var_os("NULLSPACE_DOCS_WRITE").is_some();
    let mut runs: BTreeMap<Vec<String>, Run> = BTreeMap::new();
    let mut errors = Vec::new();
    let mut checked = 0;
    for file in doc_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        let name = file.strip_prefix(root()).unwrap().display().to_string();
        let line_of = |pos: usize| text[..pos].matches('\n').count() + 1;
        let mut sources: BTreeMap<String, Vec<String>> = BTreeMap::new();
        // (start, end, replacement) edits for write mode
        let mut edits: Vec<(usize, usize, String)> = Vec::new();
        for (start, end, kind, body) in markers(&text) {
            let at = format!("{name}:{}", line_of(start));
            if kind == "num-source" {
                let Some((alias, cmd)) = body.split_once('=') else {
                    errors.push(format!("{at}: num-source needs NAME = ARGS"));
                    continue;
                };
                sources.insert(alias.trim().into(), cmd.split_whitespace().map(String::from).collect());
                continue;
            }
            let (alias, path) = match kind.as_str() {
                "num" => match body.split_once(char::is_whitespace) {
                    Some((a, p)) => (a.to_string(), p.trim().to_string()),
                    None => {
                        errors.push(format!("{at}: num:{body} needs a source and a path"));
                        continue;
                    }
                },
                _ => (body.clone(), String::new()),
            };
            let Some(args) = sources.get(&alias) else {
                errors.push(format!(
                    "{at}: unknown source '{alias}' (declare it above: <!-- num-source {alias} = … -->)"
                ));
                continue;
            };
            if !wanted(args) {
                continue;
            }
            let r = runs.entry(args.clone()).or_insert_with(|| run(args));
            let cmd = format!("nullspace {}", args.join(" "));
            checked += 1;
            if kind == "output" {
                // the code block that follows the marker
                let Some(open) = text[end..].find("```").map(|k| end + k) else {
                    errors.push(format!("{at}: output:{alias} is not followed by a code block"));
                    continue;
                };
                let body_start = open + text[open..].find('\n').unwrap() + 1;
                let Some(close) = text[body_start..].find("\n```").map(|k| body_start + k + 1) else {
                    errors.push(format!("{at}: unterminated code block"));
                    continue;
                };
                let doc: Vec<String> = text[body_start..close].lines().map(masked).collect();
                let got: Vec<String> = r.stdout.lines().map(masked).collect();
                if doc != got {
                    if write {
                        edits.push((body_start, close, r.stdout.clone()));
                    } else {
                        let k = doc.iter().zip(&got).position(|(a, b)| a != b).unwrap_or(doc.len().min(got.len()));
                        errors.push(format!(
                            "{at}: the block differs from what `{cmd}` prints, first at its line {}:\n  docs:    {}\n  printed: {}",
                            k + 1,
                            doc.get(k).map_or("(end)", String::as_str),
                            got.get(k).map_or("(end)", String::as_str)
                        ));
                    }
                }
                continue;
            }
            let Some(doc) = leading_number(&text[end..]) else {
                errors.push(format!("{at}: num:{body} is not followed by a number"));
                continue;
            };
            match lookup(&r.json, &path) {
                Ok(actual) => {
                    let want = like(doc, actual);
                    if want != doc {
                        if write {
                            edits.push((end, end + doc.len(), want));
                        } else {
                            errors.push(format!("{at}: the docs say {doc}, `{cmd}` gives {want} ({actual}) at {path}"));
                        }
                    }
                }
                Err(e) => errors.push(format!("{at}: {path} in the JSON of `{cmd}`: {e}")),
            }
        }
        if write && !edits.is_empty() {
            let mut text = text.clone();
            edits.sort_by_key(|e| std::cmp::Reverse(e.0));
            for (a, b, with) in edits {
                text.replace_range(a..b, &with);
            }
            std::fs::write(&file, text).unwrap();
        }
    }
    assert!(
        errors.is_empty(),
        "{} of {checked} marked numbers or outputs differ:\n{}",
        errors.len(),
        errors.join("\n")
    );
    assert!(checked > 0, "no marked numbers found");
}

#[test]
fn numbers_are_compared_at_the_docs_precision() {
    assert_eq!(like("0.290", 0.29034), "0.290");
    assert_eq!(like("40", 39.6), "40");
    assert_eq!(like("1.15e-3", 0.0011532), "1.15e-3");
    assert_eq!(like("0.0", -0.01), "0.0");
    assert_eq!(leading_number("3.09 vs"), Some("3.09"));
    assert_eq!(leading_number("1.5e-3)"), Some("1.5e-3"));
    assert_eq!(leading_number("40 mm"), Some("40"));
    assert_eq!(leading_number("mm"), None);
    let json: Value = serde_json::json!({"ours": [{"method": "lwcp", "metric": "ncpe", "mean": 0.5}, {"method": "lwcc", "metric": "ncpe", "mean": 0.7}], "c": [{"d": 3}, {"d": 3}, {"d": 4}]});
    assert_eq!(lookup(&json, "ours[method=lwcc,metric=ncpe].mean"), Ok(0.7));
    assert_eq!(lookup(&json, "ours[1].mean*100"), Ok(70.0));
    assert_eq!(lookup(&json, "c[d=3]#"), Ok(2.0));
    assert!(lookup(&json, "ours[metric=ncpe].mean").is_err(), "two matches are an error");
    assert_eq!(masked("5. Time (s): simulate 0.11, total 3.39"), masked("5. Time (s): simulate 0.25, total 4.01"));
    assert_eq!(
        masked("  worst sin∠ 8.350e-7, NPPE 7.283e-22 (gap 1.5309, x2 3.5e-5)"),
        "worst sin∠ ~0, NPPE ~0 (gap 1.5309, x2 3.5e-5)"
    );
    assert_eq!(masked("   -1.503e-18   3.518e-10     1.5309"), "~0 ~0 1.5309");
    assert_eq!(masked("   -1.503e-18   3.518e-10     1.5309"), masked(" -1.5e-18  3.518e-10 1.5309"));
}
