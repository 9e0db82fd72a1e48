//! The global RBF model `π̃(x) = W φ(x) + w_0` (docs/methods.md §4.4, the MATLAB toolbox's parametric policy
//! model): `φ` normalised Gaussian RBFs on k-means centres of the training states, linear in
//! `θ = vec [W w_0]`.

use super::kron::KronBlock;
use super::linear::LinearModel;
use crate::cluster::Rbf;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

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
        vec![KronBlock { rows: self.q, features: self.rbf.len() + 1 }]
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
