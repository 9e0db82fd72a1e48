//! `nullspace reproduce`'s readable results end to end, on the cheapest runs: the JSON's labelled
//! values, version and command; every figure a PNG of the stated size (and an SVG) whose drawn
//! numbers (its `.plot.json`) are the JSON's; `--report` with resolving image links and the
//! thesis' column in every table; bad output paths as one-line errors.

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn nullspace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nullspace")).args(args).output().expect("run nullspace")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    assert_eq!(&b[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// Checks the figure files of `name` in `dir`: PNG of `size`, an SVG, and the drawn data, which
/// it returns.
fn figure(dir: &Path, name: &str, size: (u32, u32)) -> Value {
    assert_eq!(png_size(&dir.join(format!("{name}.png"))), size, "{name}.png");
    let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
    assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"), "{name}.svg is not a whole SVG");
    let data = json(&dir.join(format!("{name}.plot.json")));
    assert_eq!(data["version"], env!("CARGO_PKG_VERSION"));
    data["figure"].clone()
}

/// The one value of `list` with these labels (`noise` None: outside any figure cell).
fn find<'a>(list: &'a Value, method: &str, metric: &str, noise: Option<f64>) -> &'a Value {
    let hits: Vec<&Value> = list
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["method"] == method && v["metric"] == metric && v["noise"].as_f64() == noise)
        .collect();
    assert_eq!(hits.len(), 1, "{method} {metric} {noise:?}: {hits:?}");
    hits[0]
}

fn same(point: &Value, value: &Value) {
    assert_eq!(point["mean"].as_f64(), value["mean"].as_f64(), "{point} vs {value}");
    assert_eq!(point["std"].as_f64(), value["std"].as_f64(), "{point} vs {value}");
}

#[test]
fn a_table_prints_ratios_and_draws_the_json_beside_the_thesis() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.json");
    let o = nullspace(&["reproduce", "table-3.2", "--trials", "1", "--seed", "2", "--json", path.to_str().unwrap()]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for word in ["ours / thesis", "thesis (mean ± std)", "why: NCPE of LWCC over LWCP", "figures: table-3.2.png"] {
        assert!(stdout.contains(word), "missing '{word}' in\n{stdout}");
    }
    let r = json(&path);
    assert_eq!(r["version"], env!("CARGO_PKG_VERSION"));
    let argv: Vec<&str> = r["command"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect();
    assert_eq!(&argv[1..5], ["reproduce", "table-3.2", "--trials", "1"]);
    assert_eq!(r["seed"], 2);
    // the thesis' values, labelled, as docs/methods.md §5 prints them
    let thesis = &r["thesis"];
    assert_eq!(thesis.as_array().unwrap().len(), 6);
    for t in thesis.as_array().unwrap() {
        let mut keys: Vec<&str> = t.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["mean", "method", "metric", "std"]);
    }
    assert_eq!(find(thesis, "lwcp", "ncpe", None)["mean"], 0.0871);
    assert_eq!(find(thesis, "lwcc", "nupe", None)["std"], 9.509);
    // ours are the rows' numbers
    let rows = r["rows"].as_array().unwrap();
    for row in rows {
        for metric in ["nupe", "ncpe", "ncce", "models", "nupe_all", "ncpe_all", "ncce_all", "ncce_floor"] {
            same(&row[metric], find(&r["ours"], row["method"].as_str().unwrap(), metric, None));
        }
    }
    // the printed ratio is ours over the thesis'
    let ours = find(&r["ours"], "lwcp", "ncpe", None)["mean"].as_f64().unwrap();
    let line = stdout.lines().find(|l| l.starts_with("LWCP ") && l.contains(" NCPE ")).unwrap();
    let printed: f64 = line.split_whitespace().last().unwrap().parse().unwrap();
    assert!((printed / (ours / 0.0871) - 1.0).abs() < 1e-2, "{line} vs {ours}");
    // the figure, next to the JSON: bars of exactly these numbers
    let fig = figure(dir.path(), "table-3.2", (1000, 680));
    let panel = &fig["panels"][0];
    let labels: Vec<&str> = panel["categories"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert_eq!(
        labels,
        ["NUPE", "NCPE", "NCCE", "NUPE (whole-data σ²)", "NCPE (whole-data σ²)", "NCCE (whole-data σ²)"]
    );
    let categories = ["nupe", "ncpe", "ncce", "nupe_all", "ncpe_all", "ncce_all"];
    let series = panel["series"].as_array().unwrap();
    let labels: Vec<&str> = series.iter().map(|s| s["label"].as_str().unwrap()).collect();
    // the table's spelling of every method ("LWCP auto" for the selected model), in the legend too
    assert_eq!(labels, ["LWCC ours", "LWCC thesis", "LWCP ours", "LWCP thesis", "LWCC auto ours", "LWCP auto ours"]);
    for name in ["LWCC auto", "LWCP auto"] {
        assert!(stdout.lines().any(|l| l.starts_with(name)), "the table lacks {name}:\n{stdout}");
    }
    for s in series {
        let label = s["label"].as_str().unwrap();
        let name = label.trim_end_matches(" ours").trim_end_matches(" thesis").to_lowercase();
        let method = match name.strip_suffix(" auto") {
            Some(objective) => format!("auto-{objective}"),
            None => name,
        };
        let list = if s["thesis"] == true { thesis } else { &r["ours"] };
        let points = s["points"].as_array().unwrap();
        // the thesis gives the test normaliser's three
        assert_eq!(points.len(), if s["thesis"] == true { 3 } else { 6 });
        for p in points {
            let metric = categories[p["x"].as_f64().unwrap() as usize];
            same(p, find(list, &method, metric, None));
        }
    }
}

/// Every `![…](link)` of `md`, resolved against `dir`, is a file; every table's heading row has a
/// thesis column. Returns the links.
fn check_report(dir: &Path) -> Vec<String> {
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let mut links = Vec::new();
    for part in md.split("![").skip(1) {
        let link = part.split("](").nth(1).and_then(|l| l.split(')').next()).unwrap();
        assert!(!Path::new(link).is_absolute(), "not relative: {link}");
        assert!(dir.join(link).is_file(), "{link} does not resolve");
        links.push(link.to_string());
    }
    let lines: Vec<&str> = md.lines().collect();
    let mut tables = 0;
    for w in lines.windows(2) {
        if w[1].starts_with("|---") {
            tables += 1;
            let experiments_index = w[0].starts_with("| experiment |");
            assert!(experiments_index || w[0].contains("thesis"), "no thesis column: {}", w[0]);
        }
    }
    assert!(tables >= 2, "{md}");
    for word in ["version: nullspace", "threads: ", "command: `", "Rerun alone: `nullspace reproduce", "Stage times"] {
        assert!(md.contains(word), "missing '{word}' in\n{md}");
    }
    links
}

#[test]
fn fig_3_8_report_draws_the_json_and_its_links_resolve() {
    let dir = tempfile::tempdir().unwrap();
    let rep = dir.path().join("report");
    let o = nullspace(&["reproduce", "fig-3.8", "--trials", "1", "--report", rep.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(check_report(&rep), ["fig-3.8.png"]);
    let r = json(&rep.join("fig-3.8.json"));
    assert!(r["thesis_statement"].as_str().unwrap().contains("1e-2"));
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("LWCP auto, the model `--model auto` selects") && md.contains("parameters"), "{md}");
    let fig = figure(&rep, "fig-3.8", (1000, 680));
    let panel = &fig["panels"][0];
    assert_eq!(panel["style"], "bands");
    assert_eq!(panel["references"][0][1], 1e-2);
    let series = panel["series"].as_array().unwrap();
    // LWCP's, then the selected model's (LWCP objective)
    let drawn = [
        ("lwcp", "ncpe"),
        ("lwcp", "ncce"),
        ("auto-lwcp", "ncpe"),
        ("auto-lwcp", "ncce"),
        ("auto-lwcp", "ncpe_all"),
        ("auto-lwcp", "ncce_all"),
        ("auto-lwcp", "ncce_floor"),
        ("auto-lwcp", "ncce_floor_all"),
    ];
    assert_eq!(series.len(), drawn.len());
    for (s, (method, metric)) in series.iter().zip(drawn) {
        let points = s["points"].as_array().unwrap();
        assert_eq!(points.len(), 11, "every noise level is drawn");
        for p in points {
            let noise = p["x"].as_f64().unwrap() / 100.0;
            let v = r["ours"]
                .as_array()
                .unwrap()
                .iter()
                .find(|v| {
                    v["method"] == method
                        && v["metric"] == metric
                        && (v["noise"].as_f64().unwrap() - noise).abs() < 1e-12
                })
                .unwrap();
            same(p, v);
        }
    }
}

#[test]
fn a_table_report_links_resolve_and_every_table_has_the_thesis_column() {
    let dir = tempfile::tempdir().unwrap();
    let plots = dir.path().join("report/figures");
    let rep = dir.path().join("report");
    std::fs::create_dir(&rep).unwrap();
    let args = ["reproduce", "table-3.2", "--trials", "1", "--report", rep.to_str().unwrap()];
    let o = nullspace(&[&args[..], &["--plot", plots.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(check_report(&rep), ["figures/table-3.2.png"]);
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("| LWCP | NCPE |") && md.contains("0.0871 ± 0.019"), "{md}");
}

#[test]
fn bad_output_directories_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("f");
    std::fs::write(&file, "x").unwrap();
    let missing = dir.path().join("no/such");
    for (flag, path, words) in [
        ("--plot", &file, "exists and is not a directory"),
        ("--report", &missing, "does not exist"),
        ("--plot", &missing, "does not exist"),
    ] {
        let o = nullspace(&["reproduce", "table-3.2", "--trials", "1", flag, path.to_str().unwrap()]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag}: {err}");
        assert!(err.trim_end().lines().count() == 1 && err.starts_with("error: ") && err.contains(words), "{err}");
        assert!(o.stdout.is_empty(), "nothing ran before the check");
    }
    let o = nullspace(&["reproduce", "table-9"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("table-3.3") && err.contains("all") && err.trim_end().lines().count() == 1, "{err}");
}

#[test]
fn a_run_stopped_part_way_writes_no_report_file() {
    // `reproduce all` stopped once its first experiment (fig-3.6) has run and printed: before
    // every experiment has run no JSON, figure or report file is written, so the directory the
    // user named holds only what it held before.
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    let rep = dir.path().join("rep");
    std::fs::create_dir(&rep).unwrap();
    std::fs::write(rep.join("notes.txt"), "mine").unwrap();
    let json = dir.path().join("all.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_nullspace"))
        .args(["reproduce", "all", "--trials", "1", "--report", rep.to_str().unwrap()])
        .args(["--json", json.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut second_started = false;
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        if line.unwrap().starts_with("fig-3.8") {
            second_started = true;
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(second_started, "reproduce all did not reach its second experiment");
    let left: Vec<String> =
        std::fs::read_dir(&rep).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(left, vec!["notes.txt".to_string()], "files written before every experiment ran");
    let beside: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(beside.iter().all(|n| !n.ends_with(".json")), "{beside:?}");
}
