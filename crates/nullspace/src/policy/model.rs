//! A learnt policy: local linear models on receptive fields, prediction (thesis eq. 2.18), and the
//! policy file.
//!
//! Policy file (JSON): `{"format": "local-linear", "version": 2, "method": "lwcc"|"lwcp"|"dpl", "centres": [[…]] (M×P), "var": v,
//! "weights": "gaussian"|"normalised", "B": [[[…]]] (M×Q×(P+1), B_m row by row, last column the
//! bias)}`.

use super::fields::{ReceptiveFields, Weighting};
use super::objective::Method;
use crate::error::{Error, Result};
use crate::linalg::pairwise_dist2;
use nalgebra::DVector;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Models whose weight relative to the nearest centre falls below this are skipped in prediction;
/// their share of the weighted mean is below 1e-12.
const PREDICT_CUTOFF: f64 = 1e-12;

/// A fitted policy `π̃(x) = Σ_m w_m(x) B_m x̄ / Σ_m w_m(x)` (thesis eq. 2.18).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalLinearPolicy {
    /// Objective the models were fitted with.
    pub method: Method,
    /// Receptive fields (centres, width, weighting).
    pub fields: ReceptiveFields,
    /// Action dimension `Q`.
    pub q: usize,
    /// `B_m` for every model, `M×Q×(P+1)` row-major; the last column is the bias.
    pub b: Vec<f64>,
}

/// The policy file's JSON layout.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PolicyFile {
    /// `"local-linear"` (files written before the tag have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    format: Option<String>,
    /// File version ([`super::file::VERSION`]; absent in version-1 files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    version: Option<u32>,
    method: Method,
    centres: Vec<Vec<f64>>,
    var: f64,
    weights: Weighting,
    #[serde(rename = "B")]
    b: Vec<Vec<Vec<f64>>>,
}

impl LocalLinearPolicy {
    /// A policy from its parts; checks that `b` holds `M×Q×(P+1)` finite values.
    pub fn new(method: Method, fields: ReceptiveFields, q: usize, b: Vec<f64>) -> Result<Self> {
        let (m, p) = (fields.len(), fields.p);
        if q == 0 || b.len() != m * q * (p + 1) {
            return Err(Error::Shape(format!(
                "{} model coefficients do not fit {m} models of {q}×{} (Q×(P+1))",
                b.len(),
                p + 1
            )));
        }
        if let Some(k) = b.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("model {} holds coefficient {}", k / (q * (p + 1)), b[k])));
        }
        Ok(LocalLinearPolicy { method, fields, q, b })
    }

    /// State dimension `P`.
    pub fn p(&self) -> usize {
        self.fields.p
    }

    /// Number of local models `M`.
    pub fn models(&self) -> usize {
        self.fields.len()
    }

    /// `B_m`, `Q×(P+1)` row-major.
    pub fn model(&self, m: usize) -> &[f64] {
        let w = self.q * (self.fields.p + 1);
        &self.b[m * w..(m + 1) * w]
    }

    /// Adds `Σ_m w_m B_m x̄` to `out` and returns `Σ_m w_m`, with weights relative to the nearest
    /// centre (exact for eq. 2.18, which is invariant to a common factor, and never 0/0).
    fn accumulate(&self, x: &[f64], d2: impl Iterator<Item = f64> + Clone, out: &mut [f64]) -> f64 {
        let dmin = d2.clone().fold(f64::INFINITY, f64::min);
        let inv = 1.0 / (2.0 * self.fields.var);
        let cut = -PREDICT_CUTOFF.ln();
        let p = self.fields.p;
        let mut total = 0.0;
        for (m, dm) in d2.enumerate() {
            let e = (dm - dmin) * inv;
            if e > cut {
                continue;
            }
            let w = (-e).exp();
            total += w;
            let bm = self.model(m);
            for (i, o) in out.iter_mut().enumerate() {
                let row = &bm[i * (p + 1)..(i + 1) * (p + 1)];
                *o += w * (row[..p].iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + row[p]);
            }
        }
        total
    }

    /// `π̃(x)` for one state (thesis eq. 2.18). Panics if `x.len() != P`; use
    /// [`LocalLinearPolicy::predict_all`] for checked input.
    pub fn predict(&self, x: &[f64]) -> DVector<f64> {
        assert_eq!(x.len(), self.fields.p, "state has the wrong dimension");
        let mut out = vec![0.0; self.q];
        let d2 = self.fields.centres.chunks_exact(self.fields.p).map(|c| crate::linalg::dist2(c, x));
        let total = self.accumulate(x, d2, &mut out);
        DVector::from_vec(out) / total
    }

    /// `π̃` for every row of `x` (`N×P` row-major), `N×Q` row-major; in parallel, same numbers as
    /// one at a time.
    pub fn predict_all(&self, x: &[f64]) -> Result<Vec<f64>> {
        let p = self.fields.p;
        if !x.len().is_multiple_of(p) {
            return Err(Error::Shape(format!("{} state values are not whole states of dimension {p}", x.len())));
        }
        if let Some(k) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!("state {} holds {}", k / p, x[k])));
        }
        const BLOCK: usize = 256;
        let q = self.q;
        let out: Vec<f64> = x
            .par_chunks(BLOCK * p)
            .flat_map_iter(|block| {
                let d = pairwise_dist2(block, &self.fields.centres, p);
                let mut out = vec![0.0; block.len() / p * q];
                for (i, o) in out.chunks_exact_mut(q).enumerate() {
                    let total = self.accumulate(&block[i * p..(i + 1) * p], d.row(i).iter().copied(), o);
                    o.iter_mut().for_each(|v| *v /= total);
                }
                out
            })
            .collect();
        // Finite states can still overflow: ‖x − c‖² = inf for every centre (0/0 weights) or B x̄.
        if let Some(k) = out.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite(format!(
                "π̃ at state {} is {}: the policy overflows there (the state is too large for its receptive fields, \
                 or its local models' coefficients are too large)",
                k / q,
                out[k]
            )));
        }
        Ok(out)
    }

    /// Checks that data of state dimension `p` and action dimension `q` suit this policy.
    pub fn check_dimensions(&self, p: usize, q: usize) -> Result<()> {
        if p != self.fields.p || q != self.q {
            return Err(Error::Shape(format!(
                "the policy maps states of dimension {} to actions of dimension {}, but the data have P = {p}, Q = {q}",
                self.fields.p, self.q
            )));
        }
        Ok(())
    }

    /// The policy file's JSON text.
    pub fn to_json(&self) -> String {
        let p = self.fields.p;
        let file = PolicyFile {
            format: Some(super::file::LOCAL_LINEAR.to_string()),
            version: Some(super::file::VERSION),
            method: self.method,
            centres: self.fields.centres.chunks_exact(p).map(|c| c.to_vec()).collect(),
            var: self.fields.var,
            weights: self.fields.weighting,
            b: (0..self.models()).map(|m| self.model(m).chunks_exact(p + 1).map(|r| r.to_vec()).collect()).collect(),
        };
        serde_json::to_string(&file).expect("a policy always serialises")
    }

    /// Parses a policy file's JSON text; `source` names it in errors.
    pub fn from_json(text: &str, source: &str) -> Result<Self> {
        let f: PolicyFile =
            serde_json::from_str(text).map_err(|e| Error::parse(source, None, format!("not a policy file: {e}")))?;
        super::file::check_version(f.version, source)?;
        let m = f.centres.len();
        if m == 0 || f.b.len() != m {
            return Err(Error::parse(source, None, format!("{m} centres but {} models in 'B'", f.b.len())));
        }
        let p = f.centres[0].len();
        if let Some(k) = f.centres.iter().position(|c| c.len() != p) {
            return Err(Error::parse(
                source,
                None,
                format!("centre {k} has {} values, centre 0 has {p}", f.centres[k].len()),
            ));
        }
        let q = f.b[0].len();
        for (k, bm) in f.b.iter().enumerate() {
            if bm.len() != q || bm.iter().any(|r| r.len() != p + 1) {
                return Err(Error::parse(source, None, format!("model {k} of 'B' is not {q}×{} (Q×(P+1))", p + 1)));
            }
        }
        let fields =
            ReceptiveFields::new(p, f.centres.concat(), f.var, f.weights).map_err(|e| Error::parse(source, None, e))?;
        let b: Vec<f64> = f.b.into_iter().flatten().flatten().collect();
        LocalLinearPolicy::new(f.method, fields, q, b).map_err(|e| Error::parse(source, None, e))
    }

    /// Writes the policy file (atomically).
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::data::atomic::write_string_atomic(path, &(self.to_json() + "\n"))
    }

    /// Reads a policy file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::data::read_text(path, "a JSON policy file")?;
        Self::from_json(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_models() -> LocalLinearPolicy {
        let f = ReceptiveFields::new(1, vec![0.0, 1.0], 0.5, Weighting::Gaussian).unwrap();
        // model 0: π = 2x + 1; model 1: π = −x
        LocalLinearPolicy::new(Method::Lwcc, f, 1, vec![2.0, 1.0, -1.0, 0.0]).unwrap()
    }

    #[test]
    fn prediction_is_the_weighted_mean_of_eq_2_18() {
        let pol = two_models();
        for x in [-0.3, 0.2, 0.5, 1.7] {
            let w0 = (-(x * x) / 1.0f64).exp();
            let w1 = (-((x - 1.0) * (x - 1.0)) / 1.0f64).exp();
            let want = (w0 * (2.0 * x + 1.0) + w1 * (-x)) / (w0 + w1);
            assert!((pol.predict(&[x])[0] - want).abs() < 1e-14);
        }
        let all = pol.predict_all(&[-0.3, 0.2, 1.7]).unwrap();
        assert!((all[2] - pol.predict(&[1.7])[0]).abs() < 1e-14);
        // far away: the nearest model alone, no 0/0
        assert!((pol.predict(&[1e3])[0] + 1e3).abs() < 1e-9);
        assert!(pol.predict_all(&[f64::NAN]).is_err());
        assert!(matches!(pol.predict_all(&[1e300]), Err(Error::NonFinite(_))));
    }

    #[test]
    fn json_round_trip_and_bad_files() {
        let pol = two_models();
        let text = pol.to_json();
        assert!(
            text.contains("\"method\":\"lwcc\"") && text.contains("\"weights\":\"gaussian\"") && text.contains("\"B\"")
        );
        assert_eq!(LocalLinearPolicy::from_json(&text, "t").unwrap(), pol);
        assert!(LocalLinearPolicy::from_json(&text.replace("[2.0,1.0]", "[2.0]"), "t").is_err());
        assert!(LocalLinearPolicy::from_json("{}", "t").is_err());
        assert!(pol.check_dimensions(2, 1).is_err());
    }
}
