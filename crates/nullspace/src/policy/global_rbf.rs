//! The global RBF model `π̃(x) = W φ(x) + w_0` (docs/methods.md §4.4, the MATLAB toolbox's parametric policy
//! model): `φ` normalised Gaussian RBFs on k-means centres of the training states, linear in
//! `θ = vec [W w_0]`.

use super::kron::KronBlock;
use super::linear::LinearModel;
use super::model_class::{self, Class, ClassSpec, ModelClass, SetUp};
use crate::cluster::Rbf;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::robot::Robot;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The class's registry entry: tag `global-rbf`, specs `rbf:K`; `rbf:20` in `--model auto`'s family.
pub const CLASS: ModelClass = ModelClass {
    name: GlobalRbfModel::NAME,
    prefix: "rbf:",
    syntax: "rbf:K",
    parse: model_class::parse::<GlobalRbfSpec>,
    load: model_class::load::<GlobalRbfModel>,
    family: |_, _| vec!["rbf:20".into()],
};

/// The spec `rbf:K`: a global RBF model with `K` centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GlobalRbfSpec {
    /// Number of RBFs `K`.
    pub k: usize,
}

impl FromStr for GlobalRbfSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match crate::cluster::parse_rbf_count(s.trim()) {
            Some(k) => Ok(GlobalRbfSpec { k: k? }),
            None => Err(Error::Invalid(format!("a global RBF model is written rbf:K, got '{s}'"))),
        }
    }
}

impl fmt::Display for GlobalRbfSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "rbf:{}", self.k)
    }
}

impl ClassSpec for GlobalRbfSpec {
    /// `K` RBFs on k-means centres of the data's states.
    fn build(&self, data: &Dataset, _robot: &Robot, seed: u64) -> Result<Box<dyn SetUp>> {
        Ok(Box::new(GlobalRbfModel::new(self.k, data.p, data.q, &data.x, seed)?))
    }
}

/// A global RBF model set up on training states; `G(x) = I_Q ⊗ (φ(x), 1)ᵀ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalRbfModel {
    /// Action dimension `Q`.
    pub q: usize,
    /// The RBFs `φ` (their `p` is the state dimension).
    pub rbf: Rbf,
}

impl GlobalRbfModel {
    /// `k` RBFs on k-means centres (seed `seed`) of the `N×P` states `x`, for actions of dimension `q`.
    pub fn new(k: usize, p: usize, q: usize, x: &[f64], seed: u64) -> Result<Self> {
        if q == 0 || p == 0 || k == 0 {
            return Err(Error::Invalid(format!(
                "a global RBF model needs K, P, Q ≥ 1 (got K = {k}, P = {p}, Q = {q})"
            )));
        }
        Ok(GlobalRbfModel { q, rbf: Rbf::fit(x, p, k, seed)? })
    }
}

impl Class for GlobalRbfModel {
    const NAME: &'static str = "global-rbf";
    fn spec(&self) -> Box<dyn ClassSpec> {
        Box::new(GlobalRbfSpec { k: self.rbf.len() })
    }
}

impl LinearModel for GlobalRbfModel {
    fn p(&self) -> usize {
        self.rbf.p
    }

    fn q(&self) -> usize {
        self.q
    }

    fn dim(&self) -> usize {
        self.q * (self.rbf.len() + 1)
    }

    /// Row `a` of `G` holds `(φ(x), 1)` in columns `a(K+1) … a(K+1)+K`.
    fn design(&self, x: &[f64], g: &mut [f64]) {
        let phi = self.rbf.features(x);
        let (k, d) = (phi.len(), self.dim());
        g.iter_mut().for_each(|v| *v = 0.0);
        for a in 0..self.q {
            let off = a * d + a * (k + 1);
            g[off..off + k].copy_from_slice(phi.as_slice());
            g[off + k] = 1.0;
        }
    }

    /// One block, `I_Q ⊗ (φ(x), 1)ᵀ`.
    fn kron_blocks(&self) -> Vec<KronBlock> {
        vec![KronBlock { rows: self.q, features: self.rbf.len() + 1, identity: true }]
    }

    fn kron_design(&self, x: &[f64], b: &mut [f64], phi: &mut [f64]) {
        let f = self.rbf.features(x);
        let k = f.len();
        phi[..k].copy_from_slice(f.as_slice());
        phi[k] = 1.0;
        b.fill(0.0);
        for a in 0..self.q {
            b[a * self.q + a] = 1.0;
        }
    }
}
