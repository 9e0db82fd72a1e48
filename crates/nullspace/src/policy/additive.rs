//! The additive model `π̃_a(x) = b_a + Σ_{j ∈ J_a} f_aj(x_j)` (docs/policy.md "Model classes",
//! `additive:K` and `additive:K,diag`): each output a sum of one-dimensional functions of single
//! state columns, `f_aj(v) = w_aj v + Σ_k W_ajk g_jk(v̄)`, with `K` Gaussians `g_jk` on an even
//! grid over the training range of column `j` (width the grid spacing), read at `v̄`, `v` clamped
//! to that range (outside it `f_aj` is a straight line of slope `w_aj`, continuous at the ends).
//! Linear in its parameters.
//!
//! - `additive:K`: every output reads every state column, `J_a = {1 … P}`;
//!   `G(x) = I_Q ⊗ (ψ_1(x_1), …, ψ_P(x_P), 1)ᵀ`, `ψ_j(v) = (v, g_j1(v), …, g_jK(v))`.
//! - `additive:K,diag`: output `a` reads only column `a` (`P ≥ Q`; a joint-space policy whose
//!   every joint's action depends on that joint alone, e.g. joint-limit avoidance), the diagonal
//!   special case: `G(x) = [e_1 ⊗ (ψ_1(x_1), 1)ᵀ | … | e_Q ⊗ (ψ_Q(x_Q), 1)ᵀ]`.
//!
//! Which form fits, and how fine a grid, is left to `--model auto`'s cross-validation: both forms
//! at two grid sizes are in its family (for data with `P ≥ Q`).

use super::kron::KronBlock;
use super::linear::LinearModel;
use super::model_class::{self, Class, ClassSpec, ModelClass, SetUp};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The class's registry entry: tag `additive`, specs `additive:K[,diag]`, members of `--model
/// auto`'s family by [`family`].
pub const CLASS: ModelClass = ModelClass {
    name: AdditiveModel::NAME,
    prefix: "additive:",
    syntax: "additive:K[,diag]",
    parse: model_class::parse::<AdditiveSpec>,
    load,
    family,
};

/// The members in `--model auto`'s family: the diagonal form at two grid sizes where the states
/// have at least as many columns as the actions, and the full additive form on the coarser grid
/// where its normal equations stay small (at most [`FAMILY_PARAMETERS`] parameters).
pub fn family(data: &Dataset, _robot: &Robot) -> Vec<String> {
    let mut specs = Vec::new();
    if data.p >= data.q {
        specs.extend(["additive:8,diag".to_string(), "additive:16,diag".to_string()]);
    }
    let full = AdditiveSpec { k: 8, diag: false };
    if full.parameters(data.p, data.q).is_some_and(|d| d <= FAMILY_PARAMETERS) {
        specs.push(full.to_string());
    }
    specs
}

/// Most parameters of a full additive member of `--model auto`'s family.
pub const FAMILY_PARAMETERS: usize = 1_000;

/// Most parameters an additive model may have (its normal equations are dense).
pub const MAX_PARAMETERS: usize = 20_000;

/// The spec `additive:K` or `additive:K,diag`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdditiveSpec {
    /// Gaussians per state column, `K ≥ 1`.
    pub k: usize,
    /// Output `a` reads only state column `a`.
    pub diag: bool,
}

impl AdditiveSpec {
    /// The parameter count for `p` state columns and `q` actions (`None` on overflow or when the
    /// diagonal form does not apply, `p < q`).
    pub fn parameters(&self, p: usize, q: usize) -> Option<usize> {
        if self.diag {
            (p >= q).then(|| q.checked_mul(self.k.checked_add(2)?)).flatten()
        } else {
            p.checked_mul(self.k.checked_add(1)?)?.checked_add(1)?.checked_mul(q)
        }
    }
}

impl FromStr for AdditiveSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad = || Error::Invalid(format!("'{s}': an additive model is additive:K or additive:K,diag with K ≥ 1"));
        let body = s.trim().strip_prefix("additive:").ok_or_else(bad)?;
        let (k, diag) = match body.split_once(',') {
            Some((k, "diag")) => (k, true),
            Some(_) => return Err(bad()),
            None => (body, false),
        };
        match k.parse::<usize>() {
            Ok(k) if k >= 1 => Ok(AdditiveSpec { k, diag }),
            _ => Err(bad()),
        }
    }
}

impl fmt::Display for AdditiveSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "additive:{}{}", self.k, if self.diag { ",diag" } else { "" })
    }
}

impl ClassSpec for AdditiveSpec {
    /// The grids over the range of the data's state columns.
    fn build(&self, data: &Dataset, _robot: &Robot, _seed: u64) -> Result<Box<dyn SetUp>> {
        Ok(Box::new(AdditiveModel::new(*self, data.p, data.q, &data.x)?))
    }
}

/// An additive model set up on training states: the spec, the dimensions and the range of every
/// state column it reads (the first `Q` for the diagonal form, all `P` otherwise).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdditiveModel {
    /// Gaussians per column `K`.
    pub k: usize,
    /// Output `a` reads only column `a`.
    pub diag: bool,
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// Smallest training value of each column read.
    pub lo: Vec<f64>,
    /// Largest training value of each column read.
    pub hi: Vec<f64>,
}

/// Reads and checks the file's `model` object.
fn load(value: serde_json::Value) -> Result<Box<dyn SetUp>> {
    let m = model_class::load::<AdditiveModel>(value)?;
    let a = m.as_any().downcast_ref::<AdditiveModel>().expect("loaded as an additive model");
    a.check()?;
    Ok(m)
}

impl AdditiveModel {
    /// `spec` on states `x` (`N×P`, `N ≥ 1`) for actions of dimension `q`: the range of every
    /// column read.
    pub fn new(spec: AdditiveSpec, p: usize, q: usize, x: &[f64]) -> Result<Self> {
        if p == 0 || q == 0 || x.len() < p || !x.len().is_multiple_of(p) {
            return Err(Error::Invalid(format!(
                "an additive model needs P, Q ≥ 1 and states (got P = {p}, Q = {q}, {} values)",
                x.len()
            )));
        }
        let cols = if spec.diag { q } else { p };
        let (mut lo, mut hi) = (vec![f64::INFINITY; cols], vec![f64::NEG_INFINITY; cols]);
        for xi in x.chunks_exact(p) {
            for j in 0..cols.min(p) {
                lo[j] = lo[j].min(xi[j]);
                hi[j] = hi[j].max(xi[j]);
            }
        }
        let m = AdditiveModel { k: spec.k, diag: spec.diag, p, q, lo, hi };
        m.check()?;
        Ok(m)
    }

    /// Checks the dimensions, the parameter count and the ranges (after loading a file).
    fn check(&self) -> Result<()> {
        let spec = AdditiveSpec { k: self.k, diag: self.diag };
        if self.p == 0 || self.q == 0 || self.k == 0 {
            return Err(Error::Invalid(format!("an additive model needs K, P, Q ≥ 1 ({self:?})")));
        }
        match spec.parameters(self.p, self.q) {
            Some(d) if d <= MAX_PARAMETERS => {}
            None if self.diag && self.p < self.q => {
                return Err(Error::Shape(format!(
                    "{spec} pairs each of the Q = {} actions with a state column, but states have P = {}",
                    self.q, self.p
                )))
            }
            _ => {
                return Err(Error::Invalid(format!(
                    "{spec} on {} state columns for {} actions has more than {MAX_PARAMETERS} parameters",
                    self.p, self.q
                )))
            }
        }
        let cols = if self.diag { self.q } else { self.p };
        let ok = |v: &[f64]| v.len() == cols && v.iter().all(|x| x.is_finite());
        if !ok(&self.lo) || !ok(&self.hi) || self.lo.iter().zip(&self.hi).any(|(l, h)| l > h) {
            return Err(Error::Invalid(format!(
                "an additive model's column ranges must be {cols} finite pairs lo ≤ hi"
            )));
        }
        Ok(())
    }

    /// `ψ_j(v) = (v, g_j1(v̄), …, g_jK(v̄))` of column `j` into `out` (`K + 1` values): Gaussians of
    /// width `h` centred at `lo + i·h`, `h` the spacing of `K` points over `[lo, hi]` (the middle
    /// and the range's width for `K = 1`; width 1 for a constant column), read at `v̄ = v` clamped
    /// to `[lo, hi]`: beyond the training range each `f_aj` continues as a straight line of slope
    /// `w_aj` from its value at the nearer end, instead of bending back as the Gaussians decay.
    fn column_basis(&self, j: usize, v: f64, out: &mut [f64]) {
        let (lo, hi, k) = (self.lo[j], self.hi[j], self.k);
        let span = hi - lo;
        let h = if k > 1 { span / (k - 1) as f64 } else { span };
        let (first, width) = if k > 1 { (lo, h) } else { (0.5 * (lo + hi), h) };
        let width = if width > 0.0 { width } else { 1.0 };
        out[0] = v;
        // outside the training range the Gaussians keep their value at the nearer end
        let inside = v.clamp(lo, hi);
        for (i, o) in out[1..=k].iter_mut().enumerate() {
            let z = (inside - (first + i as f64 * h)) / width;
            *o = (-0.5 * z * z).exp();
        }
    }

    /// Features per output block: `K + 2` (diagonal) or `P(K + 1) + 1`.
    fn block_features(&self) -> usize {
        if self.diag {
            self.k + 2
        } else {
            self.p * (self.k + 1) + 1
        }
    }

    /// The features of output `a`'s block (the diagonal form) or of every output (the full form).
    fn features_into(&self, x: &[f64], a: usize, out: &mut [f64]) {
        let w = self.k + 1;
        if self.diag {
            self.column_basis(a, x[a], &mut out[..w]);
        } else {
            for j in 0..self.p {
                self.column_basis(j, x[j], &mut out[j * w..(j + 1) * w]);
            }
        }
        let last = out.len() - 1;
        out[last] = 1.0;
    }
}

impl Class for AdditiveModel {
    const NAME: &'static str = "additive";
    fn spec(&self) -> Box<dyn ClassSpec> {
        Box::new(AdditiveSpec { k: self.k, diag: self.diag })
    }
}

impl LinearModel for AdditiveModel {
    fn p(&self) -> usize {
        self.p
    }

    fn q(&self) -> usize {
        self.q
    }

    fn dim(&self) -> usize {
        self.q * self.block_features()
    }

    /// Row `a` of `G` holds output `a`'s features in columns `a·F … (a+1)·F − 1`.
    fn design(&self, x: &[f64], g: &mut [f64]) {
        let (f, d) = (self.block_features(), self.dim());
        g.iter_mut().for_each(|v| *v = 0.0);
        for a in 0..self.q {
            let at = a * d + a * f;
            if self.diag || a == 0 {
                self.features_into(x, a, &mut g[at..at + f]);
            } else {
                let (head, tail) = g.split_at_mut(at);
                tail[..f].copy_from_slice(&head[..f]);
            }
        }
    }

    /// The linear terms `w_aj` and the offsets `b_a`: the ridge shrinks only the Gaussians'
    /// weights, so a strong ridge flattens the bends of each `f_aj` but not its trend (which
    /// carries it beyond the training range) nor its level.
    fn unpenalised(&self) -> Vec<usize> {
        let (f, w) = (self.block_features(), self.k + 1);
        let cols = if self.diag { 1 } else { self.p };
        (0..self.q).flat_map(|a| (0..cols).map(move |j| a * f + j * w).chain(std::iter::once(a * f + f - 1))).collect()
    }

    /// `Q` blocks `e_a ⊗ (ψ_a(x_a), 1)ᵀ` (diagonal) or one block `I_Q ⊗ (ψ(x), 1)ᵀ`.
    fn kron_blocks(&self) -> Vec<KronBlock> {
        let features = self.block_features();
        if self.diag {
            vec![KronBlock { rows: 1, features, identity: false }; self.q]
        } else {
            vec![KronBlock { rows: self.q, features, identity: true }]
        }
    }

    fn kron_design(&self, x: &[f64], b: &mut [f64], phi: &mut [f64]) {
        let (q, f) = (self.q, self.block_features());
        b.fill(0.0);
        if self.diag {
            for a in 0..q {
                b[a * q + a] = 1.0;
                self.features_into(x, a, &mut phi[a * f..(a + 1) * f]);
            }
        } else {
            for a in 0..q {
                b[a * q + a] = 1.0;
            }
            self.features_into(x, 0, &mut phi[..f]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{Method, ParametricPolicy, ParametricSpec, Policy};
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn specs_round_trip_and_bad_ones_say_why() {
        for s in ["additive:1", "additive:8,diag", "additive:20"] {
            assert_eq!(s.parse::<ParametricSpec>().unwrap().to_string(), s);
        }
        for bad in ["additive:0", "additive:x", "additive:", "additive:4,full", "additive:4,diag,diag"] {
            let e = bad.parse::<ParametricSpec>().unwrap_err().to_string();
            assert!(e.contains("additive:K") && e.contains(bad), "{bad}: {e}");
        }
        let x = vec![0.0; 6];
        let e = AdditiveModel::new(AdditiveSpec { k: 3, diag: true }, 2, 3, &x).unwrap_err().to_string();
        assert!(e.contains("P = 2"), "{e}");
        let e = AdditiveModel::new(AdditiveSpec { k: 5000, diag: false }, 2, 3, &x).unwrap_err().to_string();
        assert!(e.contains("parameters"), "{e}");
    }

    /// `G(x)θ` equals `b_a + Σ_j w_aj x_j + Σ_jk W_ajk g_jk(x_j)` written out, for both forms.
    #[test]
    fn design_matches_its_definition() {
        let (p, q, k) = (3, 2, 4);
        let x: Vec<f64> = (0..30).map(|i| ((i as f64) * 0.77).sin() * 2.0).collect();
        for diag in [false, true] {
            let m = AdditiveModel::new(AdditiveSpec { k, diag }, p, q, &x).unwrap();
            let d = m.dim();
            assert_eq!(d, if diag { q * (k + 2) } else { q * (p * (k + 1) + 1) });
            let theta: Vec<f64> = (0..d).map(|i| ((i as f64) * 0.37).cos()).collect();
            let xi = [0.3, -1.1, 0.9];
            let mut g = vec![0.0; q * d];
            m.design(&xi, &mut g);
            let gauss = |j: usize, i: usize, v: f64| {
                let h = (m.hi[j] - m.lo[j]) / (k - 1) as f64;
                (-0.5 * ((v - m.lo[j] - i as f64 * h) / h).powi(2)).exp()
            };
            for a in 0..q {
                let got: f64 = (0..d).map(|c| g[a * d + c] * theta[c]).sum();
                let cols: Vec<usize> = if diag { vec![a] } else { (0..p).collect() };
                let f = if diag { k + 2 } else { p * (k + 1) + 1 };
                let t = &theta[a * f..(a + 1) * f];
                let mut want = t[f - 1];
                for (c, &j) in cols.iter().enumerate() {
                    want += t[c * (k + 1)] * xi[j];
                    want += (0..k).map(|i| t[c * (k + 1) + 1 + i] * gauss(j, i, xi[j])).sum::<f64>();
                }
                assert!((got - want).abs() < 1e-12, "diag {diag}, output {a}: {got} vs {want}");
            }
        }
    }

    /// Beyond the training range each one-dimensional function continues as a straight line of
    /// its linear slope from its value at the nearer end: a function in the span of the basis,
    /// fitted exactly on `[-1, 1]`, is predicted at `±1.6`, `-3` as `b + w v + c g(±1)` written
    /// out (the Gaussian held at the end), not as the decayed `g(v)`.
    #[test]
    fn beyond_the_training_range_the_nonlinear_part_is_held() {
        let g = |v: f64| (-0.5 * ((v - 0.5) / 0.5f64).powi(2)).exp();
        let f = |v: f64, held: f64| 0.3 - 1.2 * v + 2.0 * g(held);
        let x: Vec<f64> = (0..=40).map(|i| -1.0 + i as f64 * 0.05).collect();
        let u: Vec<f64> = x.iter().map(|&v| f(v, v)).collect();
        let data = Dataset::from_states_actions(1, 1, x, u).unwrap();
        let spec: ParametricSpec = "additive:5,diag".parse().unwrap();
        let model = spec.build(&data, &Robot::lwr3(), 0).unwrap();
        let fitted = Policy::Parametric(ParametricPolicy::fit(model, Method::Dpl, 0.0, &data, None).unwrap());
        let at = [1.6, -1.6, -3.0, 0.25];
        let got = fitted.predict_all(&at).unwrap();
        for (&v, &p) in at.iter().zip(&got) {
            let want = f(v, v.clamp(-1.0, 1.0));
            assert!((p - want).abs() < 1e-8, "at {v}: {p} vs {want} (decayed Gaussian: {})", f(v, v));
        }
        // the held value differs from the decayed one, so the check has teeth
        assert!((f(1.6, 1.0) - f(1.6, 1.6)).abs() > 0.1);
    }

    /// The ridge shrinks only the Gaussians' weights: a straight line fitted with a ridge of 10
    /// (ten times the normal equations' mean eigenvalue) is reproduced to rounding, while the
    /// same solve with every parameter penalised flattens it.
    #[test]
    fn the_ridge_leaves_the_trend_and_the_offset_alone() {
        use crate::policy::linear::{ridge_solve, ridge_solve_free, scatter, total, LinearModel, ZERO_ACTION};
        let x: Vec<f64> = (0..=40).map(|i| -1.0 + i as f64 * 0.05).collect();
        let u: Vec<f64> = x.iter().map(|&v| 0.3 - 1.2 * v).collect();
        let data = Dataset::from_states_actions(1, 1, x.clone(), u.clone()).unwrap();
        let model = AdditiveModel::new(AdditiveSpec { k: 5, diag: true }, 1, 1, &x).unwrap();
        assert_eq!(model.unpenalised(), vec![0, 6]);
        let fitted = ParametricPolicy::fit(
            "additive:5,diag".parse::<ParametricSpec>().unwrap().build(&data, &Robot::lwr3(), 0).unwrap(),
            Method::Dpl,
            10.0,
            &data,
            None,
        )
        .unwrap();
        let got = Policy::Parametric(fitted).predict_all(&x).unwrap();
        for (g, w) in got.iter().zip(&u) {
            assert!((g - w).abs() < 1e-9, "{g} vs {w}");
        }
        let t = total(&scatter(&model, Method::Dpl, &data, None, ZERO_ACTION).unwrap(), None);
        let free = ridge_solve_free(&t.h, &t.g, 10.0, &model.unpenalised());
        let all = ridge_solve(&t.h, &t.g, 10.0);
        assert!((free[0] + 1.2).abs() < 1e-9 && (free[6] - 0.3).abs() < 1e-9, "{free}");
        assert!((all[0] + 1.2).abs() > 0.1, "every parameter penalised keeps the slope? {all}");
        // the full form frees every column's linear term and each output's offset
        let full = AdditiveModel::new(AdditiveSpec { k: 2, diag: false }, 2, 2, &[0.0, 1.0, 1.0, 0.0]).unwrap();
        assert_eq!(full.unpenalised(), vec![0, 3, 6, 7, 10, 13]);
    }

    /// Fitted through the registry like every class: a separable policy (each action a function of
    /// its own column) seen through random rank-1 projections is recovered by the diagonal form
    /// under LWCP with the true `N`, and by both forms under DPL; the file round-trips, and a file
    /// with a wrong range is refused.
    #[test]
    fn a_separable_policy_is_recovered_and_its_file_round_trips() {
        let (p, q, n) = (2, 2, 400);
        // in the span of each column's basis: linear plus one of the grid's Gaussians (K = 5 on
        // [-1, 1]: spacing 0.5, a centre at 0.5)
        let g = |v: f64| (-0.5 * ((v - 0.5) / 0.5f64).powi(2)).exp();
        let truth = |x: &[f64]| [0.4 - 1.5 * x[0] + 2.0 * g(x[0]), -0.2 + 0.7 * x[1] - g(x[1])];
        let (mut x, mut u, mut pi, mut proj) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let t = i as f64;
            let mut xi = [(0.37 * t).sin(), (0.91 * t + 0.2).cos()];
            if i == 0 {
                xi = [-1.0, 1.0];
            } else if i == 1 {
                xi = [1.0, -1.0];
            }
            let a = DVector::from_vec(vec![(1.3 * t).cos(), (1.3 * t).sin()]);
            let nm = DMatrix::identity(q, q) - &a * a.transpose();
            let f = truth(&xi);
            u.extend((&nm * DVector::from_column_slice(&f)).iter());
            x.extend(xi);
            pi.extend(f);
            proj.push(nm);
        }
        let data = Dataset::from_states_actions(p, q, x.clone(), u).unwrap();
        let free = Dataset::from_states_actions(p, q, x.clone(), pi.clone()).unwrap();
        let robot = Robot::lwr3();
        for (spec, d, method, pr) in [
            ("additive:5,diag", &data, Method::Lwcp, Some(&proj[..])),
            ("additive:5", &data, Method::Lwcp, Some(&proj[..])),
            ("additive:5,diag", &free, Method::Dpl, None),
        ] {
            let spec: ParametricSpec = spec.parse().unwrap();
            let model = spec.build(d, &robot, 0).unwrap();
            assert_eq!(model.class(), "additive");
            let fitted = Policy::Parametric(ParametricPolicy::fit(model, method, 0.0, d, pr).unwrap());
            let got = fitted.predict_all(&x).unwrap();
            for (g, w) in got.iter().zip(&pi) {
                assert!((g - w).abs() < 1e-8, "{spec} {method:?}: {g} vs {w}");
            }
            let text = fitted.to_json();
            assert!(text.starts_with(r#"{"format":"additive","version":2,"#), "{text}");
            let back = Policy::from_json(&text, "t").unwrap();
            assert_eq!(back, fitted);
            assert_eq!(back.describe(), spec.to_string());
            let e = Policy::from_json(&text.replace(r#""lo":[-1.0,"#, r#""lo":[2.0,"#), "t").unwrap_err().to_string();
            assert!(e.contains("lo ≤ hi"), "{e}");
        }
    }
}
