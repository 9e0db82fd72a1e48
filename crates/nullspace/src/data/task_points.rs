//! Where a sample's task point is: state columns that are coordinates of a point in a plane (or
//! space) of the base frame, `c_w = o + Σ_i x[col_i] e_i` (docs/methods.md §2.4; the wiping centre is
//! `c_w = o + c_x e_x + c_y e_y`). The wiping recipes record it in the data file, so that policy
//! models that use task points (docs/methods.md §4.4) take it from the data, not from code.

use crate::error::{Error, Result};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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

    /// `c_w = o + Σ_i x[col_i] e_i` of state `x`.
    pub fn world(&self, x: &[f64]) -> Vector3<f64> {
        let mut c = Vector3::from(self.origin);
        for (&col, e) in self.columns.iter().zip(&self.axes) {
            c += Vector3::from(*e) * x[col];
        }
        c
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
}
