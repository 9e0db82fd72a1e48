//! The polynomial model `π̃(x) = W m(x)` (docs/policy.md "Model classes", `poly:D`): `m(x)` every
//! monomial of the state's columns of degree `0 … D` (`C(P+D, D)` of them, in graded
//! lexicographic order: `1, x_1, …, x_P, x_1², x_1x_2, …`), linear in `θ = vec Wᵀ`. It takes no
//! part in `--model auto`'s family; it is also the worked example of docs/policy.md "Adding a
//! model class": this file and one line of [`super::classes`].

use super::linear::LinearModel;
use super::model_class::{self, Class, ClassSpec, ModelClass, SetUp};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The class's registry entry: tag `polynomial`, specs `poly:D`, not in the auto family.
pub const CLASS: ModelClass = ModelClass {
    name: PolynomialModel::NAME,
    prefix: "poly:",
    syntax: "poly:D",
    parse: model_class::parse::<PolynomialSpec>,
    load: model_class::load::<PolynomialModel>,
    family: |_, _| Vec::new(),
};

/// Most parameters a polynomial model may have: its normal equations are a dense `D×D` matrix.
pub const MAX_PARAMETERS: usize = 20_000;

/// The spec `poly:D`: monomials up to degree `D ≥ 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PolynomialSpec {
    /// Highest degree `D`.
    pub degree: usize,
}

impl FromStr for PolynomialSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().strip_prefix("poly:").map(str::parse::<usize>) {
            Some(Ok(degree)) if degree >= 1 => Ok(PolynomialSpec { degree }),
            _ => Err(Error::Invalid(format!("'{s}': a polynomial model is poly:D with a degree D ≥ 1"))),
        }
    }
}

impl fmt::Display for PolynomialSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "poly:{}", self.degree)
    }
}

impl ClassSpec for PolynomialSpec {
    /// The monomials of the data's `P` state columns, for its `Q` actions.
    fn build(&self, data: &Dataset, _robot: &Robot, _seed: u64) -> Result<Box<dyn SetUp>> {
        Ok(Box::new(PolynomialModel::new(self.degree, data.p, data.q)?))
    }
}

/// A polynomial model of degree `degree` for states of dimension `p` and actions of dimension
/// `q`; `G(x) = I_Q ⊗ m(x)ᵀ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolynomialModel {
    /// Highest degree `D`.
    pub degree: usize,
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
}

/// `C(p + d, d)`, the number of monomials of degree ≤ `d` in `p` variables (`None` on overflow).
fn monomials(p: usize, d: usize) -> Option<usize> {
    (1..=d).try_fold(1usize, |c, k| c.checked_mul(p + k).map(|v| v / k))
}

impl PolynomialModel {
    /// Checks the dimensions and the parameter count `Q · C(P+D, D)` (at most [`MAX_PARAMETERS`]).
    pub fn new(degree: usize, p: usize, q: usize) -> Result<Self> {
        if degree == 0 || p == 0 || q == 0 {
            return Err(Error::Invalid(format!(
                "a polynomial model needs D, P, Q ≥ 1 (got D = {degree}, P = {p}, Q = {q})"
            )));
        }
        match monomials(p, degree).and_then(|m| m.checked_mul(q)) {
            Some(n) if n <= MAX_PARAMETERS => Ok(PolynomialModel { degree, p, q }),
            n => Err(Error::Invalid(format!(
                "poly:{degree} on {p} state columns for {q} actions has {} parameters, more than {MAX_PARAMETERS}",
                n.map_or("too many".to_string(), |n| n.to_string())
            ))),
        }
    }

    /// `m(x)`, graded lexicographic: each monomial of degree `d` is one of degree `d − 1` times
    /// a variable at or after its last one.
    pub fn features(&self, x: &[f64]) -> Vec<f64> {
        let mut m = Vec::with_capacity(self.dim() / self.q);
        let mut last = Vec::with_capacity(m.capacity());
        m.push(1.0);
        last.push(0);
        let mut block = 0..1;
        for _ in 0..self.degree {
            let start = m.len();
            for j in block.clone() {
                for (v, &xv) in x.iter().enumerate().skip(last[j]) {
                    m.push(m[j] * xv);
                    last.push(v);
                }
            }
            block = start..m.len();
        }
        m
    }
}

impl Class for PolynomialModel {
    const NAME: &'static str = "polynomial";
    fn spec(&self) -> Box<dyn ClassSpec> {
        Box::new(PolynomialSpec { degree: self.degree })
    }
}

impl LinearModel for PolynomialModel {
    fn p(&self) -> usize {
        self.p
    }

    fn q(&self) -> usize {
        self.q
    }

    fn dim(&self) -> usize {
        self.q * monomials(self.p, self.degree).expect("checked in new")
    }

    /// Row `a` of `G` holds `m(x)` in columns `a·M … (a+1)·M − 1`.
    fn design(&self, x: &[f64], g: &mut [f64]) {
        let m = self.features(x);
        let (k, d) = (m.len(), self.dim());
        g.iter_mut().for_each(|v| *v = 0.0);
        for a in 0..self.q {
            g[a * d + a * k..a * d + (a + 1) * k].copy_from_slice(&m);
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
        for s in ["poly:1", "poly:2", "poly:5"] {
            assert_eq!(s.parse::<ParametricSpec>().unwrap().to_string(), s);
        }
        for bad in ["poly:0", "poly:x", "poly:", "poly:-1"] {
            let e = bad.parse::<ParametricSpec>().unwrap_err().to_string();
            assert!(e.contains("poly:D") && e.contains(bad), "{bad}: {e}");
        }
        let e = PolynomialModel::new(6, 9, 7).unwrap_err().to_string();
        assert!(e.contains("35035 parameters"), "{e}");
        assert!(PolynomialModel::new(2, 0, 1).is_err());
    }

    /// `m(x)` for `P = 2`, `D = 3` against its definition, and the count `C(P+D, D)`.
    #[test]
    fn monomials_are_every_product_up_to_the_degree() {
        let m = PolynomialModel::new(3, 2, 1).unwrap();
        let (a, b) = (0.7, -1.3);
        let want = [1.0, a, b, a * a, a * b, b * b, a * a * a, a * a * b, a * b * b, b * b * b];
        let got = m.features(&[a, b]);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-15, "{got:?}");
        }
        assert_eq!(monomials(9, 2), Some(55));
        assert_eq!(PolynomialModel::new(2, 9, 7).unwrap().dim(), 385);
    }

    /// Fitted through the registry (spec, set-up, objectives, file) like every class: data of an
    /// exactly quadratic policy, seen through random rank-1 projections (LWCP with the true `N`)
    /// or directly (DPL), give the policy back; the file round-trips.
    #[test]
    fn a_quadratic_policy_is_recovered_and_its_file_round_trips() {
        let (p, q, n) = (2, 2, 80);
        let truth = |x: &[f64]| [1.0 - 2.0 * x[0] * x[1] + 0.5 * x[1] * x[1], 0.3 * x[0] + x[0] * x[0] - x[1]];
        let mut x = Vec::new();
        let (mut u, mut pi, mut proj) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let t = i as f64;
            let xi = [(0.37 * t).sin() * 1.5, (0.91 * t + 0.2).cos()];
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
        let spec: ParametricSpec = "poly:2".parse().unwrap();
        let robot = Robot::lwr3();
        for (d, method, pr) in [(&data, Method::Lwcp, Some(&proj[..])), (&free, Method::Dpl, None)] {
            let model = spec.build(d, &robot, 0).unwrap();
            assert_eq!(model.class(), "polynomial");
            assert!(model.downcast_ref::<PolynomialModel>().is_some());
            let fitted = Policy::Parametric(ParametricPolicy::fit(model, method, 0.0, d, pr).unwrap());
            let got = fitted.predict_all(&x).unwrap();
            for (g, w) in got.iter().zip(&pi) {
                assert!((g - w).abs() < 1e-9, "{method:?}: {g} vs {w}");
            }
            let text = fitted.to_json();
            assert!(text.starts_with(r#"{"format":"polynomial","version":2,"#), "{text}");
            assert!(text.contains(r#""model":{"class":"polynomial","degree":2,"p":2,"q":2}"#), "{text}");
            let back = Policy::from_json(&text, "t").unwrap();
            assert_eq!(back, fitted);
            assert_eq!(back.to_json(), text);
            assert_eq!(back.describe(), "poly:2");
            let e = Policy::from_json(&text.replace(r#""degree":2"#, r#""degree":3"#), "t").unwrap_err().to_string();
            assert!(e.contains("parameters"), "{e}");
        }
    }
}
