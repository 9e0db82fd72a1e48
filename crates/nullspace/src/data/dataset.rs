//! The `Dataset`: samples of state, observed null-space action and, when simulated, the ground
//! truth (clean policy `π`, true projection `N`, constraint features `Φ_A`) with their labels.

use super::task_points::TaskPoints;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVectorView};
use std::collections::BTreeMap;

/// Per-sample labels (docs/methods.md §2.4); all four have one entry per sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Labels {
    /// Constraint group: samples recorded under the same constraint share it.
    pub constraint: Vec<i64>,
    /// Start-pose index.
    pub pose: Vec<i64>,
    /// Trajectory index (within a start pose).
    pub trajectory: Vec<i64>,
    /// Time step within the trajectory.
    pub step: Vec<i64>,
}

impl Labels {
    /// Labels for `n` samples from elsewhere: one constraint group 0, pose 0, trajectory 0,
    /// step = sample index.
    pub fn single_group(n: usize) -> Self {
        Labels { constraint: vec![0; n], pose: vec![0; n], trajectory: vec![0; n], step: (0..n as i64).collect() }
    }
}

/// A label stored as a float (MATLAB and pandas write them so), when it is a whole number within
/// the i64 range; 2^63 is exact in f64, so `< 2^63` keeps every accepted value representable.
pub(crate) fn label_from_float(x: f64) -> Option<i64> {
    (x.fract() == 0.0 && x >= -(2f64.powi(63)) && x < 2f64.powi(63)).then_some(x as i64)
}

/// A set of demonstrations: `N` samples with states `x ∈ R^P` and observed actions
/// `u = N(x)π(x) ∈ R^Q` (thesis eq. 2.2, null-space part), stored row-major, sample after sample.
///
/// Only `x` and `u` are required; the optional arrays are ground truth from the simulator
/// (`u_full`, `pi`, `n`) or known constraint features (`phi_a`, `T×Q` per sample).
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// States, `N×P` row-major.
    pub x: Vec<f64>,
    /// Observed null-space actions, `N×Q` row-major.
    pub u: Vec<f64>,
    /// Full executed actions `A⁺b + N(π+ε)`, `N×Q`, when known.
    pub u_full: Option<Vec<f64>>,
    /// Clean unconstrained policy `π(x)`, `N×Q`, when known (evaluation only).
    pub pi: Option<Vec<f64>>,
    /// True null-space projections `N(x)`, `N×Q×Q` row-major, when known (evaluation only).
    pub n: Option<Vec<f64>>,
    /// Constraint features `Φ_A(x)` (thesis eq. 3.12), `N×T×Q` row-major, with `T` rows each.
    pub phi_a: Option<(usize, Vec<f64>)>,
    /// Labels of every sample.
    pub labels: Labels,
    /// Which state columns are a task point and how they map to the base frame, when known
    /// (the wiping recipes record it, docs/methods.md §2.4).
    pub task_points: Option<TaskPoints>,
}

impl Dataset {
    /// A dataset from states `x` (`N×P`) and actions `u` (`N×Q`) alone, in one constraint group.
    pub fn from_states_actions(p: usize, q: usize, x: Vec<f64>, u: Vec<f64>) -> Result<Self> {
        if p == 0 || q == 0 {
            return Err(Error::Shape(format!("state dimension {p} and action dimension {q} must be positive")));
        }
        if !x.len().is_multiple_of(p) || !u.len().is_multiple_of(q) || x.len() / p != u.len() / q {
            return Err(Error::Shape(format!(
                "X holds {} values ({} per state) but U holds {} ({} per action): sample counts differ",
                x.len(),
                p,
                u.len(),
                q
            )));
        }
        let n = x.len() / p;
        let d = Dataset {
            p,
            q,
            x,
            u,
            u_full: None,
            pi: None,
            n: None,
            phi_a: None,
            labels: Labels::single_group(n),
            task_points: None,
        };
        d.validate()?;
        Ok(d)
    }

    /// Number of samples `N`.
    pub fn len(&self) -> usize {
        self.x.len().checked_div(self.p).unwrap_or(0)
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of rows `T` of `Φ_A`, when the dataset holds it.
    pub fn phi_rows(&self) -> Option<usize> {
        self.phi_a.as_ref().map(|(t, _)| *t)
    }

    /// State of sample `i`.
    pub fn x(&self, i: usize) -> &[f64] {
        &self.x[i * self.p..(i + 1) * self.p]
    }

    /// Observed action of sample `i`.
    pub fn u(&self, i: usize) -> &[f64] {
        &self.u[i * self.q..(i + 1) * self.q]
    }

    /// Observed action of sample `i` as a vector view.
    pub fn u_view(&self, i: usize) -> DVectorView<'_, f64> {
        DVectorView::from_slice(self.u(i), self.q)
    }

    /// Full executed action of sample `i`, if recorded.
    pub fn u_full(&self, i: usize) -> Option<&[f64]> {
        self.u_full.as_ref().map(|v| &v[i * self.q..(i + 1) * self.q])
    }

    /// Clean policy of sample `i`, if recorded.
    pub fn pi(&self, i: usize) -> Option<&[f64]> {
        self.pi.as_ref().map(|v| &v[i * self.q..(i + 1) * self.q])
    }

    /// True projection `N(x_i)` (Q×Q), if recorded.
    pub fn projection(&self, i: usize) -> Option<DMatrix<f64>> {
        let qq = self.q * self.q;
        self.n.as_ref().map(|v| DMatrix::from_row_slice(self.q, self.q, &v[i * qq..(i + 1) * qq]))
    }

    /// Constraint features `Φ_A(x_i)` (T×Q), if recorded.
    pub fn phi_a(&self, i: usize) -> Option<DMatrix<f64>> {
        self.phi_a.as_ref().map(|(t, v)| {
            let tq = t * self.q;
            DMatrix::from_row_slice(*t, self.q, &v[i * tq..(i + 1) * tq])
        })
    }

    /// Sample indices of every constraint group, in ascending label order.
    pub fn groups(&self) -> BTreeMap<i64, Vec<usize>> {
        let mut g: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
        for (i, &c) in self.labels.constraint.iter().enumerate() {
            g.entry(c).or_default().push(i);
        }
        g
    }

    /// The samples at `idx`, in that order, with all their arrays and labels.
    pub fn subset(&self, idx: &[usize]) -> Dataset {
        fn pick<T: Copy>(v: &[T], w: usize, idx: &[usize]) -> Vec<T> {
            let mut out = Vec::with_capacity(idx.len() * w);
            for &i in idx {
                out.extend_from_slice(&v[i * w..(i + 1) * w]);
            }
            out
        }
        let (p, q) = (self.p, self.q);
        Dataset {
            p,
            q,
            x: pick(&self.x, p, idx),
            u: pick(&self.u, q, idx),
            u_full: self.u_full.as_ref().map(|v| pick(v, q, idx)),
            pi: self.pi.as_ref().map(|v| pick(v, q, idx)),
            n: self.n.as_ref().map(|v| pick(v, q * q, idx)),
            phi_a: self.phi_a.as_ref().map(|(t, v)| (*t, pick(v, t * q, idx))),
            labels: Labels {
                constraint: pick(&self.labels.constraint, 1, idx),
                pose: pick(&self.labels.pose, 1, idx),
                trajectory: pick(&self.labels.trajectory, 1, idx),
                step: pick(&self.labels.step, 1, idx),
            },
            task_points: self.task_points.clone(),
        }
    }

    /// Concatenates datasets of equal dimensions; optional arrays survive only if all have them.
    pub fn concat(parts: &[Dataset]) -> Result<Dataset> {
        let first = parts.first().ok_or_else(|| Error::InsufficientData("no datasets to concatenate".into()))?;
        let (p, q) = (first.p, first.q);
        for (k, d) in parts.iter().enumerate() {
            if d.p != p || d.q != q || d.phi_rows() != first.phi_rows() {
                return Err(Error::Shape(format!(
                    "dataset {k} has P={}, Q={}, T={:?} but dataset 0 has P={p}, Q={q}, T={:?}",
                    d.p,
                    d.q,
                    d.phi_rows(),
                    first.phi_rows()
                )));
            }
        }
        // every column joined by `concat`, which reserves the whole length first
        fn joined<T: Copy>(parts: &[Dataset], f: impl Fn(&Dataset) -> &[T]) -> Vec<T> {
            parts.iter().map(f).collect::<Vec<_>>().concat()
        }
        fn joined_optional(parts: &[Dataset], f: impl Fn(&Dataset) -> Option<&Vec<f64>>) -> Option<Vec<f64>> {
            parts.iter().map(|d| f(d).map(Vec::as_slice)).collect::<Option<Vec<_>>>().map(|c| c.concat())
        }
        let labels = Labels {
            constraint: joined(parts, |d| &d.labels.constraint),
            pose: joined(parts, |d| &d.labels.pose),
            trajectory: joined(parts, |d| &d.labels.trajectory),
            step: joined(parts, |d| &d.labels.step),
        };
        Ok(Dataset {
            p,
            q,
            x: joined(parts, |d| &d.x),
            u: joined(parts, |d| &d.u),
            u_full: joined_optional(parts, |d| d.u_full.as_ref()),
            pi: joined_optional(parts, |d| d.pi.as_ref()),
            n: joined_optional(parts, |d| d.n.as_ref()),
            phi_a: first
                .phi_rows()
                .and_then(|t| joined_optional(parts, |d| d.phi_a.as_ref().map(|(_, v)| v)).map(|v| (t, v))),
            labels,
            // kept only when every part maps its task points the same way
            task_points: first.task_points.clone().filter(|t| parts.iter().all(|d| d.task_points.as_ref() == Some(t))),
        })
    }

    /// Checks every array's length against `N`, `P`, `Q`, `T` and that all values are finite.
    pub fn validate(&self) -> Result<()> {
        let n = self.len();
        if self.p == 0 || self.q == 0 {
            return Err(Error::Shape("state and action dimensions must be positive".into()));
        }
        if self.x.len() != n * self.p {
            return Err(Error::Shape(format!("X holds {} values, not a multiple of P = {}", self.x.len(), self.p)));
        }
        let check = |name: &str, v: &[f64], width: usize| -> Result<()> {
            if v.len() != n * width {
                return Err(Error::Shape(format!(
                    "{name} has {} rows of {width} but X has {n} samples",
                    v.len() as f64 / width as f64
                )));
            }
            if let Some(k) = v.iter().position(|a| !a.is_finite()) {
                return Err(Error::NonFinite(format!("{name} sample {} holds {}", k / width, v[k])));
            }
            Ok(())
        };
        check("X", &self.x, self.p)?;
        check("U", &self.u, self.q)?;
        if let Some(v) = &self.u_full {
            check("U_full", v, self.q)?;
        }
        if let Some(v) = &self.pi {
            check("Pi", v, self.q)?;
        }
        if let Some(v) = &self.n {
            check("N", v, self.q * self.q)?;
        }
        if let Some((t, v)) = &self.phi_a {
            if *t == 0 {
                return Err(Error::Shape("Phi_A has zero rows per sample".into()));
            }
            check("Phi_A", v, t * self.q)?;
        }
        for (name, l) in [
            ("constraint", &self.labels.constraint),
            ("pose", &self.labels.pose),
            ("trajectory", &self.labels.trajectory),
            ("step", &self.labels.step),
        ] {
            if l.len() != n {
                return Err(Error::Shape(format!("label '{name}' has {} entries but X has {n} samples", l.len())));
            }
        }
        if let Some(t) = &self.task_points {
            t.check(self.p)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy() -> Dataset {
        let mut d =
            Dataset::from_states_actions(2, 2, vec![0., 1., 2., 3., 4., 5.], vec![1., 0., 0., 1., 1., 1.]).unwrap();
        d.labels.constraint = vec![3, 1, 3];
        d
    }

    #[test]
    fn groups_subset_concat() {
        let d = toy();
        let g = d.groups();
        assert_eq!(g[&3], vec![0, 2]);
        assert_eq!(g[&1], vec![1]);
        let s = d.subset(&[2, 0]);
        assert_eq!(s.x, vec![4., 5., 0., 1.]);
        assert_eq!(s.labels.constraint, vec![3, 3]);
        let c = Dataset::concat(&[s.clone(), d.clone()]).unwrap();
        assert_eq!(c.len(), 5);
        assert_eq!(c.x(2), d.x(0));
    }

    #[test]
    fn validation_rejects_nan_and_mismatch() {
        assert!(matches!(
            Dataset::from_states_actions(2, 2, vec![0., f64::NAN], vec![1., 0.]),
            Err(Error::NonFinite(_))
        ));
        assert!(matches!(Dataset::from_states_actions(2, 2, vec![0., 1., 2., 3.], vec![1., 0.]), Err(Error::Shape(_))));
        let mut d = toy();
        d.n = Some(vec![0.0; 5]);
        assert!(matches!(d.validate(), Err(Error::Shape(_))));
    }
}
