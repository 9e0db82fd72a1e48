//! The global RBF model `π̃(x) = W φ(x) + w_0` (docs/methods.md §4.4, the MATLAB toolbox's parametric policy
//! model): `φ` normalised Gaussian RBFs on k-means centres of the training states (or on given
//! centres with a given variance), linear in `θ = vec [W w_0]`.
//!
//! The spec `rbf:K` places `K` centres with the variance the mean squared distance from a
//! centre to its nearest other centre; `rbf:K,w=W` multiplies that variance by `W` (wider,
//! more overlapping features: the toolbox's demonstrations use about 12 times its grid's
//! spacing squared). `--model auto` scores `K` and `W` like every other choice ([`FAMILY_K`],
//! [`FAMILY_WIDTHS`]).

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

/// The class's registry entry: tag `global-rbf`, specs `rbf:K[,w=W]`; [`family`] in `--model
/// auto`'s family.
pub const CLASS: ModelClass = ModelClass {
    name: GlobalRbfModel::NAME,
    prefix: "rbf:",
    syntax: "rbf:K[,w=W]",
    parse: model_class::parse::<GlobalRbfSpec>,
    load: model_class::load::<GlobalRbfModel>,
    family,
};

/// Numbers of centres of the global RBF members of `--model auto`'s family.
pub const FAMILY_K: [usize; 3] = [20, 50, 100];

/// Variance factors `W` of the global RBF members of `--model auto`'s family: the nearest-centre
/// variance and two wider ones (on the toolbox's 2-D limit cycle, 100 centres score a held-out
/// NUPE of 2.4e-3 at `W = 1` and 2.3e-6 at `W = 4`).
pub const FAMILY_WIDTHS: [f64; 3] = [1.0, 4.0, 16.0];

/// The members in `--model auto`'s family: `rbf:K,w=W` for every `K` of [`FAMILY_K`] and `W` of
/// [`FAMILY_WIDTHS`], those with more centres than half the samples left out (`rbf:20` always
/// stays).
pub fn family(data: &Dataset, _robot: &Robot) -> Vec<String> {
    let mut specs = Vec::new();
    for (i, &k) in FAMILY_K.iter().enumerate() {
        if i > 0 && 2 * k > data.len() {
            continue;
        }
        for &width in &FAMILY_WIDTHS {
            specs.push(GlobalRbfSpec { k, width }.to_string());
        }
    }
    specs
}

/// The spec `rbf:K` or `rbf:K,w=W`: a global RBF model with `K` centres and `W` times the
/// nearest-centre variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalRbfSpec {
    /// Number of RBFs `K`.
    pub k: usize,
    /// Variance factor `W` (1: the mean squared nearest-centre distance).
    pub width: f64,
}

impl FromStr for GlobalRbfSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        let (count, width) = match t.split_once(',') {
            Some((c, w)) => {
                let w = w
                    .trim()
                    .strip_prefix("w=")
                    .and_then(|v| v.parse::<f64>().ok())
                    .filter(|v| *v > 0.0 && v.is_finite());
                match w {
                    Some(w) => (c, w),
                    None => {
                        return Err(Error::Invalid(format!(
                            "'{s}': a global RBF model is written rbf:K or rbf:K,w=W with W a positive number"
                        )))
                    }
                }
            }
            None => (t, 1.0),
        };
        match crate::cluster::parse_rbf_count(count.trim()) {
            Some(k) => Ok(GlobalRbfSpec { k: k?, width }),
            None => Err(Error::Invalid(format!("a global RBF model is written rbf:K[,w=W], got '{s}'"))),
        }
    }
}

impl fmt::Display for GlobalRbfSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "rbf:{}", self.k)?;
        if self.width != 1.0 {
            write!(f, ",w={}", self.width)?;
        }
        Ok(())
    }
}

impl ClassSpec for GlobalRbfSpec {
    /// `K` RBFs on k-means centres of the data's states, `W` times the nearest-centre variance.
    fn build(&self, data: &Dataset, _robot: &Robot, seed: u64) -> Result<Box<dyn SetUp>> {
        let mut model = GlobalRbfModel::new(self.k, data.p, data.q, &data.x, seed)?;
        model.rbf.var *= self.width;
        model.width = self.width;
        Ok(Box::new(model))
    }

    /// `K` RBFs on the given centres (`K×P` row-major) with the given variance.
    fn build_on_centres(&self, data: &Dataset, centres: &[f64], var: f64) -> Option<Result<Box<dyn SetUp>>> {
        Some(GlobalRbfModel::on_centres(self.k, data.q, Rbf::new(data.p, centres.to_vec(), var)).map(|m| {
            let b: Box<dyn SetUp> = Box::new(m);
            b
        }))
    }
}

/// A global RBF model set up on training states; `G(x) = I_Q ⊗ (φ(x), 1)ᵀ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalRbfModel {
    /// Action dimension `Q`.
    pub q: usize,
    /// The RBFs `φ` (their `p` is the state dimension).
    pub rbf: Rbf,
    /// The variance factor `W` of its spec (1, and absent from the file, unless `rbf:K,w=W`).
    #[serde(default = "unit_width", skip_serializing_if = "is_unit_width")]
    pub width: f64,
}

fn unit_width() -> f64 {
    1.0
}

fn is_unit_width(w: &f64) -> bool {
    *w == 1.0
}

impl GlobalRbfModel {
    /// `k` RBFs on k-means centres (seed `seed`) of the `N×P` states `x`, for actions of dimension `q`.
    pub fn new(k: usize, p: usize, q: usize, x: &[f64], seed: u64) -> Result<Self> {
        if q == 0 || p == 0 || k == 0 {
            return Err(Error::Invalid(format!(
                "a global RBF model needs K, P, Q ≥ 1 (got K = {k}, P = {p}, Q = {q})"
            )));
        }
        Ok(GlobalRbfModel { q, rbf: Rbf::fit(x, p, k, seed)?, width: 1.0 })
    }

    /// The model `rbf:k` on the given RBFs (`rbf`: their centres and variance, checked), for
    /// actions of dimension `q`; an error unless there are `k` centres.
    pub fn on_centres(k: usize, q: usize, rbf: Result<Rbf>) -> Result<Self> {
        let rbf = rbf.map_err(|e| e.within("--centres/--var"))?;
        if rbf.len() != k {
            return Err(Error::Invalid(format!(
                "--model rbf:{k} names {k} centres but the centres file holds {}: give rbf:{}",
                rbf.len(),
                rbf.len()
            )));
        }
        if q == 0 {
            return Err(Error::Invalid("a global RBF model needs Q ≥ 1".into()));
        }
        Ok(GlobalRbfModel { q, rbf, width: 1.0 })
    }
}

impl Class for GlobalRbfModel {
    const NAME: &'static str = "global-rbf";
    fn spec(&self) -> Box<dyn ClassSpec> {
        Box::new(GlobalRbfSpec { k: self.rbf.len(), width: self.width })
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
