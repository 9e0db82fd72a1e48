//! Recorded demonstrations: reading users' files into a [`Dataset`], and the model bundle that
//! `nullspace learn` writes and `nullspace predict MODEL_DIR` reads.
//!
//! A ROS-bag CSV ([`ros`]) holds positions over time, not actions. The states are the recorded
//! positions (quaternions normalised and made sign-continuous); the actions are their velocities,
//! the slopes of Savitzky–Golay polynomials fitted in the real time stamps ([`savgol`]), after
//! quaternion sign-flip glitches and isolated jumps are dropped ([`glitch`]).
//!
//! Velocities of positions are the full executed actions `u_full = A⁺b + Nπ` (thesis eq. 2.2).
//! They equal the null-space actions `u = Nπ` that the learners expect exactly when the task-space
//! part vanishes (`b = 0`, e.g. holding end-effector coordinates still); that is when data from a
//! recording can be learnt from as it is.

pub mod bundle;
pub mod glitch;
pub mod predict;
pub mod ros;
pub mod rosbag;
pub mod savgol;

pub use bundle::{Bundle, Prediction, DIR_FORMAT};
pub use predict::{predict_files, read_states, write_prediction};
pub use ros::ColumnSelection;
pub use rosbag::{BagOptions, StampSource, VelocitySource};
pub use savgol::{SavitzkyGolay, VelocityAt};

use crate::data::{csv as dcsv, npz, Dataset};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How recordings are turned into states and actions.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingOptions {
    /// Savitzky–Golay window and order of the velocity estimate.
    pub savgol: SavitzkyGolay,
    /// Where each sample's velocity is taken: at the sample, or over the interval after it.
    pub velocity_at: VelocityAt,
    /// A row is a jump when it lies more than this many local steps away from the line through
    /// its neighbours (see [`glitch::isolated_jumps`]).
    pub jump_factor: f64,
    /// Longest run of rows with a flipped quaternion sign still taken as a glitch.
    pub max_flip_rows: usize,
    /// Time and state columns of ROS-bag CSV files.
    pub columns: ColumnSelection,
    /// Topics, joints, stamps and task points of ROS 2 bags.
    pub bag: BagOptions,
}

impl Default for RecordingOptions {
    fn default() -> Self {
        RecordingOptions {
            savgol: SavitzkyGolay::default(),
            velocity_at: VelocityAt::Sample,
            jump_factor: 8.0,
            max_flip_rows: 3,
            columns: ColumnSelection::default(),
            bag: BagOptions::default(),
        }
    }
}

impl RecordingOptions {
    /// Sets the Savitzky–Golay window (odd) and polynomial order.
    pub fn savgol(mut self, window: usize, order: usize) -> Self {
        self.savgol = SavitzkyGolay { window, order };
        self
    }
    /// Sets where each sample's velocity is taken.
    pub fn velocity_at(mut self, at: VelocityAt) -> Self {
        self.velocity_at = at;
        self
    }
    /// Sets the jump threshold factor.
    pub fn jump_factor(mut self, f: f64) -> Self {
        self.jump_factor = f;
        self
    }
    /// Sets the longest quaternion sign-flip run taken as a glitch.
    pub fn max_flip_rows(mut self, k: usize) -> Self {
        self.max_flip_rows = k;
        self
    }
    /// Selects the time and state columns of ROS-bag CSV files.
    pub fn columns(mut self, c: ColumnSelection) -> Self {
        self.columns = c;
        self
    }
    /// Sets how ROS 2 bags are read.
    pub fn bag(mut self, b: BagOptions) -> Self {
        self.bag = b;
        self
    }
    /// Checks every option.
    pub fn check(&self) -> Result<()> {
        self.savgol.check()?;
        self.bag.check()?;
        if !(self.jump_factor > 0.0) || !self.jump_factor.is_finite() {
            return Err(Error::Invalid(format!("jump factor must be a positive number, got {}", self.jump_factor)));
        }
        Ok(())
    }
}

/// The kind of file a demonstration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FileFormat {
    /// A Dataset `.npz`.
    Npz,
    /// A Dataset CSV (columns `x0…`, `u0…`).
    DatasetCsv,
    /// A CSV exported from a ROS bag (time stamps and positions).
    RosCsv,
    /// A ROS 2 bag (MCAP or SQLite 3): joint states and task points.
    RosBag,
}

/// What reading one file found: sizes, sampling and the glitches dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileReport {
    /// The file.
    pub path: String,
    /// Its format.
    pub format: FileFormat,
    /// Data rows in the file.
    pub rows: usize,
    /// Samples kept.
    pub samples: usize,
    /// File rows (1-based, header = 1) dropped as quaternion sign-flip glitches.
    pub sign_flips: Vec<usize>,
    /// File rows dropped as isolated jumps.
    pub jumps: Vec<usize>,
    /// Quaternion hemisphere switches made continuous (not dropped).
    pub hemisphere_switches: usize,
    /// Smallest, mean and largest time step in seconds (ROS-bag CSV and bags).
    pub dt: Option<[f64; 3]>,
    /// Bags: joint-state messages naming none of the joints (another publisher's), skipped.
    #[serde(default)]
    pub skipped_messages: usize,
    /// Bags: joint states without a task point at their time (outside its recording), dropped.
    #[serde(default)]
    pub untimed: usize,
}

fn list_rows(rows: &[usize]) -> String {
    let mut s: Vec<String> = rows.iter().take(8).map(|r| r.to_string()).collect();
    if rows.len() > 8 {
        s.push(format!("… ({} more)", rows.len() - 8));
    }
    s.join(", ")
}

impl FileReport {
    /// Rows dropped as glitches.
    pub fn dropped(&self) -> usize {
        self.sign_flips.len() + self.jumps.len()
    }

    /// A one-line warning when glitches were dropped.
    pub fn warning(&self) -> Option<String> {
        let unit = if self.format == FileFormat::RosBag { "message" } else { "row" };
        let mut lines = Vec::new();
        if self.skipped_messages > 0 {
            lines.push(format!("skipped {} message(s) naming none of the joints", self.skipped_messages));
        }
        if self.untimed > 0 {
            lines.push(format!("dropped {} joint state(s) outside the task point's recording", self.untimed));
        }
        if self.dropped() > 0 {
            let mut parts = Vec::new();
            if !self.sign_flips.is_empty() {
                parts.push(format!(
                    "{} quaternion sign flip(s) at {unit}(s) {}",
                    self.sign_flips.len(),
                    list_rows(&self.sign_flips)
                ));
            }
            if !self.jumps.is_empty() {
                parts.push(format!("{} jump(s) at {unit}(s) {}", self.jumps.len(), list_rows(&self.jumps)));
            }
            lines.push(format!(
                "dropped {} of {} {unit}s as glitches: {}",
                self.dropped(),
                self.rows,
                parts.join("; ")
            ));
        }
        if lines.is_empty() {
            return None;
        }
        Some(format!("{}: {}", self.path, lines.join("; ")))
    }
}

/// One ROS-bag CSV file as states and velocity actions (one constraint group, label 0), with
/// its report and the names of the state columns.
pub fn read_ros_csv(path: &Path, opts: &RecordingOptions) -> Result<(Dataset, FileReport, Vec<String>)> {
    let bytes = crate::data::input::read_bytes(path)?;
    parse_ros_demonstration(&bytes, path, opts)
}

/// [`read_ros_csv`] on the content of a file (`path` for messages only).
pub fn parse_ros_demonstration(
    bytes: &[u8],
    path: &Path,
    opts: &RecordingOptions,
) -> Result<(Dataset, FileReport, Vec<String>)> {
    opts.check()?;
    let table = ros::parse_ros_csv(bytes, path, &opts.columns)?;
    let names = table.names.clone();
    let p = names.len();
    let (d, report) = demonstration(table, p, None, path, FileFormat::RosCsv, opts)?;
    Ok((d, report, names))
}

/// The states and velocity actions of one recorded table (one constraint group, label 0):
/// quaternion sign-flip glitches and isolated jumps dropped, the actions the velocities of the
/// first `q` state columns — their Savitzky–Golay slopes, or the rows of `velocities` (`n × q`)
/// when given.
fn demonstration(
    mut table: ros::RosTable,
    q: usize,
    velocities: Option<&[f64]>,
    path: &Path,
    format: FileFormat,
    opts: &RecordingOptions,
) -> Result<(Dataset, FileReport)> {
    let n = table.t.len();
    let p = table.names.len();
    let mut alive = vec![true; n];
    let mut flips = Vec::new();
    let mut switches = 0;
    for q in table.quaternions.clone() {
        let (f, s) = glitch::quaternion_sign_flips(&mut table.values, p, &q, opts.max_flip_rows, &mut alive);
        flips.extend(f);
        switches += s;
    }
    let scales = glitch::step_scales(&table.values, p, &alive);
    let jumps = glitch::isolated_jumps(&table.t, &table.values, p, opts.jump_factor, &scales, &mut alive);
    let kept: Vec<usize> = (0..n).filter(|&i| alive[i]).collect();
    let w = match velocities {
        Some(_) => 2,
        None => opts.savgol.window + usize::from(opts.velocity_at == VelocityAt::Interval),
    };
    if kept.len() < w {
        let need = if velocities.is_some() {
            "at least 2 are needed".to_string()
        } else {
            format!("the Savitzky–Golay window needs at least {w}")
        };
        return Err(Error::InsufficientData(format!(
            "{}: {} samples{} but {need}",
            path.display(),
            kept.len(),
            if kept.len() < n { format!(" after dropping {} glitch rows", n - kept.len()) } else { String::new() }
        )));
    }
    let t: Vec<f64> = kept.iter().map(|&i| table.t[i]).collect();
    let x: Vec<f64> = kept.iter().flat_map(|&i| table.values[i * p..(i + 1) * p].iter().copied()).collect();
    check_moves(&x, p, path)?;
    let u = match velocities {
        Some(v) => kept.iter().flat_map(|&i| v[i * q..(i + 1) * q].iter().copied()).collect(),
        None if q == p => {
            opts.savgol.derivative_at(&t, &x, p, opts.velocity_at).map_err(|e| Error::parse(path, None, e))?
        }
        None => {
            let xq: Vec<f64> = x.chunks(p).flat_map(|r| r[..q].iter().copied()).collect();
            opts.savgol.derivative_at(&t, &xq, q, opts.velocity_at).map_err(|e| Error::parse(path, None, e))?
        }
    };
    let steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let dt = [
        steps.iter().copied().fold(f64::INFINITY, f64::min),
        (t[t.len() - 1] - t[0]) / steps.len() as f64,
        steps.iter().copied().fold(0.0, f64::max),
    ];
    let mut d = Dataset::from_states_actions(p, q, x, u).map_err(|e| Error::parse(path, None, e))?;
    d.labels.step = kept.iter().map(|&i| i as i64).collect();
    let mut sorted_flips: Vec<usize> = flips.iter().map(|&i| table.rows[i]).collect();
    sorted_flips.sort_unstable();
    let report = FileReport {
        path: path.display().to_string(),
        format,
        rows: n,
        samples: kept.len(),
        sign_flips: sorted_flips,
        jumps: jumps.iter().map(|&i| table.rows[i]).collect(),
        hemisphere_switches: switches,
        dt: Some(dt),
        skipped_messages: 0,
        untimed: 0,
    };
    Ok((d, report))
}

/// The demonstrations of one ROS 2 bag (one, or one per piece with `--split-on-gap`), each with
/// its report and the names of the state columns. A piece is named `BAG [k/n]` in reports.
pub fn read_ros_bag(
    path: &Path,
    files: &rosbag::bag::BagFiles,
    opts: &RecordingOptions,
) -> Result<Vec<(Dataset, FileReport, Vec<String>)>> {
    opts.check()?;
    let demos = rosbag::read_bag(path, files, &opts.bag)?;
    let pieces = demos.len();
    let mut out = Vec::with_capacity(pieces);
    for (k, demo) in demos.into_iter().enumerate() {
        let label = if pieces > 1 {
            PathBuf::from(format!("{} [{}/{pieces}]", path.display(), k + 1))
        } else {
            path.to_path_buf()
        };
        let names = demo.table.names.clone();
        let (mut d, mut report) =
            demonstration(demo.table, demo.joints, demo.velocities.as_deref(), &label, FileFormat::RosBag, opts)?;
        d.task_points = demo.task_points;
        report.skipped_messages = demo.skipped;
        report.untimed = demo.untimed;
        out.push((d, report, names));
    }
    Ok(out)
}

/// An error when no state column of the `n×p` positions `x` changes by more than `1e-12` of the
/// positions' size: the velocities would be rounding noise of the Savitzky–Golay fit.
fn check_moves(x: &[f64], p: usize, path: &Path) -> Result<()> {
    let size = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let moves = (0..p).any(|c| {
        let col = x.iter().skip(c).step_by(p);
        let (lo, hi) = col.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        hi - lo > 1e-12 * size
    });
    if moves {
        return Ok(());
    }
    Err(Error::InsufficientData(format!(
        "{}: the recording never moves (every state column is constant): its velocities would be rounding noise; \
         record a demonstration with motion",
        path.display()
    )))
}

/// The file format of `path`: `.npz` by extension; a CSV whose header has `x0` and `u0` columns
/// is a Dataset CSV, any other CSV a ROS-bag export.
pub fn detect_format(path: &Path) -> Result<FileFormat> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npz")) {
        return Ok(FileFormat::Npz);
    }
    crate::data::input::check_file(path)?;
    // The first line is all that is looked at: never more than the longest line allowed.
    let bytes = crate::data::input::read_head(path, 4 << 20);
    if bytes.starts_with(b"PK\x03\x04") {
        return Ok(FileFormat::Npz); // a zip archive: an .npz under another name
    }
    if bytes.starts_with(b"MATLAB") || bytes.starts_with(b"\x89HDF") {
        return Err(Error::parse(
            path,
            None,
            "a MATLAB .mat (or HDF5) file: save the arrays as a Dataset .npz (numpy.savez) or as CSV",
        ));
    }
    Ok(format_of_csv(&bytes))
}

fn format_of_csv(bytes: &[u8]) -> FileFormat {
    let first = bytes.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let line = String::from_utf8_lossy(first);
    let cols: Vec<&str> = line.split(',').map(|c| c.trim().trim_matches('"').trim_start_matches('\u{feff}')).collect();
    if cols.contains(&"x0") && cols.contains(&"u0") {
        FileFormat::DatasetCsv
    } else {
        FileFormat::RosCsv
    }
}

/// Where a constraint group of the combined demonstrations came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupSource {
    /// The group's label in the combined dataset.
    pub label: i64,
    /// The file it was read from.
    pub file: String,
    /// Its constraint label in that file (0 for a ROS-bag CSV).
    pub original_label: i64,
}

/// Demonstrations read from one or more files, combined into one dataset.
#[derive(Debug, Clone)]
pub struct Demonstrations {
    /// All samples; constraint labels `0, 1, …` in file order (see [`read_demonstrations`]).
    pub dataset: Dataset,
    /// Names of the state columns, when the files were ROS-bag CSV.
    pub state_names: Option<Vec<String>>,
    /// One report per file.
    pub files: Vec<FileReport>,
    /// One entry per constraint group, in label order.
    pub groups: Vec<GroupSource>,
}

/// The demonstrations read so far, combined as [`read_demonstrations`] describes.
#[derive(Default)]
struct Combined {
    parts: Vec<Dataset>,
    files: Vec<FileReport>,
    groups: Vec<GroupSource>,
    /// The state column names of the first recording (ROS-bag CSV or bag).
    state_names: Option<Vec<String>>,
    /// Whether every file so far was a recording.
    all_ros: bool,
}

impl Combined {
    /// Adds one demonstration read from `path` (`names`: its state columns, for recordings).
    fn add(
        &mut self,
        path: &Path,
        first_path: &Path,
        mut d: Dataset,
        report: FileReport,
        names: Option<Vec<String>>,
    ) -> Result<()> {
        match names {
            Some(names) => match &self.state_names {
                Some(first) if *first != names => {
                    return Err(Error::parse(
                        path,
                        Some(1),
                        format!("state columns {} differ from the first file's {}", names.join(", "), first.join(", ")),
                    ))
                }
                _ => self.state_names = Some(names),
            },
            None => self.all_ros = false,
        }
        if let Some(f) = self.parts.first() {
            if f.p != d.p || f.q != d.q {
                return Err(Error::Shape(format!(
                    "{}: states of {} and actions of {} values, but {} has {} and {}",
                    path.display(),
                    d.p,
                    d.q,
                    first_path.display(),
                    f.p,
                    f.q
                )));
            }
        }
        let originals: Vec<i64> = d.groups().into_keys().collect();
        let base = self.groups.len() as i64;
        for (k, &orig) in originals.iter().enumerate() {
            self.groups.push(GroupSource { label: base + k as i64, file: report.path.clone(), original_label: orig });
        }
        for c in d.labels.constraint.iter_mut() {
            // `originals` is sorted, so the new label is the original's rank plus the offset.
            *c = base + originals.binary_search(c).unwrap_or(0) as i64;
        }
        if matches!(report.format, FileFormat::RosCsv | FileFormat::RosBag) {
            let demo = self.files.len() as i64;
            d.labels.pose = vec![demo; d.len()];
        }
        self.parts.push(d);
        self.files.push(report);
        Ok(())
    }
}

/// Reads demonstrations from `.npz`, Dataset CSV, ROS-bag CSV files and ROS 2 bags into one
/// dataset.
///
/// Constraint groups never merge across files and are relabelled `0, 1, …` in file order: a
/// ROS-bag CSV file or a bag is one demonstration and one group (a bag cut by `--split-on-gap`
/// one per piece); the groups of a Dataset file follow in
/// ascending order of their labels in that file. All files must share the state and action
/// dimensions (and, for ROS-bag CSV, the state column names).
pub fn read_demonstrations(paths: &[PathBuf], opts: &RecordingOptions) -> Result<Demonstrations> {
    opts.check()?;
    if paths.is_empty() {
        return Err(Error::Invalid("no data files given".into()));
    }
    let mut all = Combined { all_ros: true, ..Default::default() };
    for path in paths {
        let items: Vec<(Dataset, FileReport, Option<Vec<String>>)> = match rosbag::bag::locate(path)? {
            Some(bag) => read_ros_bag(path, &bag, opts)?.into_iter().map(|(d, r, n)| (d, r, Some(n))).collect(),
            None => match detect_format(path)? {
                FileFormat::RosCsv => {
                    let (d, report, names) = read_ros_csv(path, opts)?;
                    vec![(d, report, Some(names))]
                }
                format => {
                    let d = if format == FileFormat::Npz { npz::read_npz(path)? } else { dcsv::read_csv(path)? };
                    let report = FileReport {
                        path: path.display().to_string(),
                        format,
                        rows: d.len(),
                        samples: d.len(),
                        sign_flips: Vec::new(),
                        jumps: Vec::new(),
                        hemisphere_switches: 0,
                        dt: None,
                        skipped_messages: 0,
                        untimed: 0,
                    };
                    vec![(d, report, None)]
                }
            },
        };
        for (d, report, names) in items {
            all.add(path, &paths[0], d, report, names)?;
        }
    }
    let Combined { parts, files, groups, state_names, all_ros } = all;
    // Optional arrays survive only when every file has them; Φ_A must agree to concatenate.
    let dataset = if parts.iter().any(|d| d.phi_rows() != parts[0].phi_rows()) {
        let stripped: Vec<Dataset> = parts
            .into_iter()
            .map(|mut d| {
                d.phi_a = None;
                d
            })
            .collect();
        Dataset::concat(&stripped)?
    } else {
        Dataset::concat(&parts)?
    };
    Ok(Demonstrations { dataset, state_names: if all_ros { state_names } else { None }, files, groups })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_format_is_sniffed_from_the_header() {
        assert_eq!(format_of_csv(b"x0,x1,u0,u1\n1,2,3,4\n"), FileFormat::DatasetCsv);
        assert_eq!(format_of_csv(b"%time,field.position0\n1,2\n"), FileFormat::RosCsv);
        assert_eq!(format_of_csv(b""), FileFormat::RosCsv);
    }
}
