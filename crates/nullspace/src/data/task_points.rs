//! Where a sample's task point is: state columns that are coordinates of a point in a plane (or
//! space) of the base frame, `c_w = o + Σ_i x[col_i] e_i` (docs/methods.md §2.4; the wiping centre is
//! `c_w = o + c_x e_x + c_y e_y`). The wiping recipes record it in the data file, so that policy
//! models that use task points (docs/methods.md §4.4) take it from the data, not from code; other
//! data (recordings) take it from a spec `COLS[:FRAME]` ([`TaskPoints::from_str`]) or a scene
//! file ([`TaskPoints::from_scene`]; docs/recordings.md, "Task points").

use crate::error::{Error, Result};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::str::FromStr;

/// The frames a task-point spec can name: the map is always to the base frame, from its origin
/// or from a point given in it.
pub const TASK_POINT_FRAMES: &str = "base or base@X,Y,Z";

/// A scene file (JSON): the task-point map of the data it describes.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Scene {
    task_points: TaskPoints,
}

/// The map from state columns to a task point in the base frame, one for the whole data set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskPoints {
    /// State columns (0-based) holding the point's coordinates `c_i`.
    pub columns: Vec<usize>,
    /// Origin `o` in the base frame (m).
    pub origin: [f64; 3],
    /// Axis `e_i` (base frame) of each coordinate, one per column.
    pub axes: Vec<[f64; 3]>,
}

impl TaskPoints {
    /// The wiping recipes' mapping: columns `q, q+1` are `(c_x, c_y)` in the frame at `origin`
    /// with the base frame's `x` and `y` axes.
    pub fn planar(first_column: usize, origin: [f64; 3]) -> Self {
        TaskPoints {
            columns: vec![first_column, first_column + 1],
            origin,
            axes: vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        }
    }

    /// The map from a Dataset file's three arrays, `task_point_columns` (shape `[K]`, whole
    /// numbers), `task_point_origin` (`[3]`) and `task_point_axes` (`[K, 3]`), each as its shape
    /// and row-major values; an error names what is wrong.
    pub fn from_arrays(
        (cs, c): (&[usize], &[f64]),
        (os, o): (&[usize], &[f64]),
        (axs, a): (&[usize], &[f64]),
    ) -> std::result::Result<Self, String> {
        if cs.len() != 1 || os != [3] || axs != [c.len(), 3] || o.len() != 3 || a.len() != 3 * c.len() {
            return Err(format!("task point arrays have shapes {cs:?}, {os:?}, {axs:?}; expected [K], [3], [K, 3]"));
        }
        if let Some(v) = c.iter().find(|v| !(v.fract() == 0.0 && **v >= 0.0 && **v < 1e9)) {
            return Err(format!("task_point_columns holds {v}, not a column index"));
        }
        Ok(TaskPoints {
            columns: c.iter().map(|&v| v as usize).collect(),
            origin: [o[0], o[1], o[2]],
            axes: a.chunks_exact(3).map(|r| [r[0], r[1], r[2]]).collect(),
        })
    }

    /// Checks the mapping against states of dimension `p`: at least one column, every column
    /// inside the state, one axis per column, all values finite.
    pub fn check(&self, p: usize) -> Result<()> {
        if self.columns.is_empty() || self.columns.len() != self.axes.len() {
            return Err(Error::Invalid(format!(
                "a task point needs one axis per state column: {} column(s), {} axis/axes",
                self.columns.len(),
                self.axes.len()
            )));
        }
        if let Some(&c) = self.columns.iter().find(|&&c| c >= p) {
            return Err(Error::Invalid(format!(
                "the task point names state column {c} but states have {p} columns (0 to {})",
                p.saturating_sub(1)
            )));
        }
        if self.origin.iter().chain(self.axes.iter().flatten()).any(|v| !v.is_finite()) {
            return Err(Error::NonFinite("the task point's origin or axes hold NaN or infinite values".into()));
        }
        Ok(())
    }

    /// The map of a scene file: JSON `{"task_points": {"columns": [7, 8], "origin": [x, y, z],
    /// "axes": [[1, 0, 0], [0, 1, 0]]}}` (the layout a Dataset file's map has), checked against
    /// states of dimension `p`; errors name the file.
    pub fn from_scene(path: &Path, p: usize) -> Result<Self> {
        let text = crate::data::read_text(path, "a JSON scene file")?;
        let scene: Scene = serde_json::from_str(&text).map_err(|e| Error::parse(path, Some(e.line()), e))?;
        scene.task_points.check(p).map_err(|e| Error::parse(path, None, e))?;
        Ok(scene.task_points)
    }

    /// `c_w = o + Σ_i x[col_i] e_i` of state `x`.
    pub fn world(&self, x: &[f64]) -> Vector3<f64> {
        let mut c = Vector3::from(self.origin);
        for (&col, e) in self.columns.iter().zip(&self.axes) {
            c += Vector3::from(*e) * x[col];
        }
        c
    }
}

/// Parses a spec `COLS[:FRAME]`: `COLS` one to three state columns, comma-separated, each a
/// 0-based index `7` or a Dataset CSV column name `x7`, the point's coordinates along the base
/// frame's `x`, `y`, `z` axes in that order; `FRAME` `base` (the default; origin at the base) or
/// `base@X,Y,Z` (origin at that base-frame point, m). Example: the wiping data's
/// `7,8:base@0.4,0,0.2`. Check the columns against the data with [`TaskPoints::check`].
impl FromStr for TaskPoints {
    type Err = Error;
    fn from_str(spec: &str) -> Result<Self> {
        let bad = |why: String| Error::Invalid(format!("task points '{spec}': {why}"));
        let (cols, frame) = spec.split_once(':').unwrap_or((spec, "base"));
        let columns: Vec<usize> = cols
            .split(',')
            .map(|c| {
                let c = c.trim();
                c.strip_prefix('x').unwrap_or(c).parse::<usize>().map_err(|_| {
                    bad(format!("'{c}' is not a state column (a 0-based index such as 7, or a CSV name such as x7)"))
                })
            })
            .collect::<Result<_>>()?;
        if columns.len() > 3 {
            return Err(bad(format!("{} columns; a point has at most 3 coordinates", columns.len())));
        }
        if let Some((i, c)) = columns.iter().enumerate().find(|(i, c)| columns[..*i].contains(c)) {
            return Err(bad(format!("column {c} is named twice (coordinate {})", i + 1)));
        }
        let frame = frame.trim();
        let origin = match frame.split_once('@') {
            None if frame == "base" => [0.0; 3],
            Some(("base", o)) => {
                let v: Vec<f64> = o
                    .split(',')
                    .map(|v| v.trim().parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .ok()
                    .filter(|v: &Vec<f64>| v.len() == 3 && v.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| bad(format!("origin '{o}' is not three finite numbers X,Y,Z")))?;
                [v[0], v[1], v[2]]
            }
            _ => {
                let name = frame.split('@').next().unwrap_or(frame);
                return Err(bad(format!(
                    "unknown frame '{name}': task points map to the base frame ({TASK_POINT_FRAMES}); give other axes \
                     in a scene file"
                )));
            }
        };
        let unit = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        Ok(TaskPoints { axes: unit[..columns.len()].to_vec(), columns, origin })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_map_and_bad_columns() {
        let t = TaskPoints::planar(7, [0.4, 0.0, 0.2]);
        let mut x = vec![0.0; 9];
        x[7] = 0.1;
        x[8] = -0.3;
        assert_eq!(t.world(&x), Vector3::new(0.5, -0.3, 0.2));
        assert!(t.check(9).is_ok());
        let e = t.check(8).unwrap_err().to_string();
        assert!(e.contains("column 8") && e.contains("8 columns"), "{e}");
        let bad = TaskPoints { axes: vec![[1.0, 0.0, 0.0]], ..t };
        assert!(bad.check(9).is_err());
    }

    #[test]
    fn specs_parse_to_the_map_they_name() {
        // the wiping recipes' own map, by index or by CSV name
        let planar = TaskPoints::planar(7, [0.4, 0.0, 0.2]);
        assert_eq!("7,8:base@0.4,0,0.2".parse::<TaskPoints>().unwrap(), planar);
        assert_eq!("x7, x8 : base@0.4, 0, 0.2".parse::<TaskPoints>().unwrap(), planar);
        // base frame from its origin, three coordinates
        let t: TaskPoints = "3,1,2".parse().unwrap();
        let x = [0.0, 2.0, 3.0, 1.0];
        assert_eq!(t.world(&x), Vector3::new(1.0, 2.0, 3.0));
        assert!(t.check(4).is_ok());
        // a column the data lack is named by check
        let e = "7,9".parse::<TaskPoints>().unwrap().check(9).unwrap_err().to_string();
        assert!(e.contains("column 9") && e.contains("9 columns"), "{e}");
        for (spec, says) in [
            ("7,8:tool", "unknown frame 'tool'"),
            ("7,8:table@0,0,0", "unknown frame 'table'"),
            ("7,y", "'y' is not a state column"),
            ("7,8:base@1,2", "origin '1,2'"),
            ("1,2,3,4", "at most 3"),
            ("7,7", "named twice"),
        ] {
            let e = spec.parse::<TaskPoints>().unwrap_err().to_string();
            assert!(e.contains(says) && !e.contains('\n'), "{spec}: {e}");
        }
    }

    #[test]
    fn scene_files_give_any_axes_and_bad_ones_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("scene.json");
        std::fs::write(&f, r#"{"task_points": {"columns": [2], "origin": [0, 0, 1], "axes": [[0, 0.6, 0.8]]}}"#)
            .unwrap();
        let t = TaskPoints::from_scene(&f, 3).unwrap();
        assert_eq!(t.world(&[0.0, 0.0, 5.0]), Vector3::new(0.0, 3.0, 5.0));
        let e = TaskPoints::from_scene(&f, 2).unwrap_err().to_string();
        assert!(e.contains("scene.json") && e.contains("column 2"), "{e}");
        std::fs::write(&f, r#"{"task_point": {}}"#).unwrap();
        assert!(TaskPoints::from_scene(&f, 3).unwrap_err().to_string().contains("scene.json"));
    }
}
