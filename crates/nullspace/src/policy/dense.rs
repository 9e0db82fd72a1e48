//! Every local model's normal equations at once, as one dense matrix product, for wide receptive
//! fields (every model holding most samples, Table 3.1's `s = 1`).
//!
//! Each model's normal equations are Kronecker blocks (see [`super::objective`]): with `x̄_n`
//! taken about one common origin `o` (the mean state) instead of each model's centre,
//!
//! ```text
//! [Hs_m | G_m] = Σ_n w_nm [ S_n ⊗ x̄_n x̄_nᵀ | r_n ⊗ x̄_n ]  =  (W K)_m,
//! ```
//!
//! row `m` of the product of the `M×N` weights `W` with the `N×F` matrix `K` whose row `n` holds the
//! sample's `tri(Q)·tri(P+1)` products `S_n^{ab} x̄_i x̄_j` (upper triangles only) and its `Q(P+1)`
//! products `r_n^a x̄_i`. `K` is the same for every model, so the whole assembly is one GEMM
//! (`matrixmultiply`), `2 M N F` flops, taken over slabs of samples and blocks of models in
//! parallel. Each model's block is then moved exactly to coordinates centred at its own centre,
//! `x̃ = C x̄` with `C = [[I, −(c − o)], [0, 1]]`: `Hs ↦ C Hs Cᵀ` per `(a, b)`, `G ↦ G Cᵀ`
//! (`recentre`).
//!
//! `F` is the least number of distinct products: a per-sample `S_n` (LWCC `ûûᵀ`, LWCP `Ñ = I − VVᵀ`)
//! is a general symmetric matrix, with `tri(Q)` distinct entries whatever its rank (the rank-`S`
//! outer products `(v ⊗ x̄)(v ⊗ x̄)ᵀ` would need `S·tri(Q(P+1))` per sample); DPL's `S_n = I` needs
//! only the `tri(P+1)` products of `x̄ x̄ᵀ`, so its `K` is that narrow (`Layout`).

use super::fields::ReceptiveFields;
use super::objective::{solve_centred, tri, upper_outer, SampleTerms, Solver};
use crate::error::{Error, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How the local models' normal equations are assembled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Assembly {
    /// Dense when the measured [`ReceptiveFields::fill`] is at least [`DENSE_FILL`], else sparse.
    #[default]
    Auto,
    /// Each model from its own list of samples above the minimum weight (cost `Σ_m N_m · F`).
    Sparse,
    /// All models at once as one product `W K` (cost `M · N · F`, at GEMM speed).
    Dense,
}

impl Assembly {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Assembly::Auto => "auto",
            Assembly::Sparse => "sparse",
            Assembly::Dense => "dense",
        }
    }

    /// Parses `auto`, `sparse` or `dense`.
    pub fn parse(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(Assembly::Auto),
            "sparse" => Ok(Assembly::Sparse),
            "dense" => Ok(Assembly::Dense),
            other => Err(Error::Invalid(format!("unknown assembly '{other}' (expected auto, sparse or dense)"))),
        }
    }
}

/// Fill of the weights from which [`Assembly::Auto`] assembles densely: the measured crossover.
/// The dense product does `M·N·F` multiply–adds at GEMM speed, the sparse lists `fill·M·N·F` at
/// about a sixth of it; on Table 3.1's data with `s = 3` (fill 0.112) one LWCP fit took 75.5 CPU
/// seconds dense against 61.5 sparse, so the two cost the same near fill 0.14 (docs/policy.md).
pub const DENSE_FILL: f64 = 0.15;

/// Samples per slab of `K` (a slab of `F = 1 610` columns for Q = 7, P = 9 is 13 MB).
const SLAB: usize = 1024;
/// Models per block of `W K` (one task, one GEMM per slab): at least 64 and at most 256, and
/// about four blocks per thread. Every block's GEMM packs the whole slab of `K` again, so larger
/// blocks pack less (one LWCP fit on Table 3.1's data: 15.8 → 13.9 CPU s from 64 to 256 models
/// per block, the same numbers).
fn block_models(m: usize) -> usize {
    m.div_ceil(4 * rayon::current_num_threads()).clamp(64, 256)
}

/// Column layout of `K`: the distinct `S_n` entries used (`tri(Q)`, or just one for `S_n = I`),
/// times the `tri(P+1)` entries of `x̄x̄ᵀ`, then the `Q(P+1)` gradient products.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Layout {
    /// State dimension `P`.
    pub p: usize,
    /// Action dimension `Q`.
    pub q: usize,
    /// Whether every `S_n = I` (DPL), so that one `x̄x̄ᵀ` block stands for all `Q` diagonal blocks.
    pub identity: bool,
}

impl Layout {
    /// Number of distinct `S` entries in `K`.
    pub fn s_entries(&self) -> usize {
        if self.identity {
            1
        } else {
            tri(self.q)
        }
    }

    /// Width of the Hessian part, `s_entries · tri(P+1)`.
    pub fn hessian_width(&self) -> usize {
        self.s_entries() * tri(self.p + 1)
    }

    /// Width `F` of a row of `K` and of `W K`.
    pub fn width(&self) -> usize {
        self.hessian_width() + self.q * (self.p + 1)
    }
}

/// Row of `K` for state `x` (about `origin`) with per-sample terms `s` (upper triangle of `S_n`)
/// and `r` (`r_n`): `S^{ab} x̄_i x̄_j` for `a ≤ b`, `i ≤ j`, then `r^a x̄_i`.
fn sample_row(layout: &Layout, x: &[f64], origin: &[f64], s: &[f64], r: &[f64], out: &mut [f64]) {
    let (p, d) = (layout.p, layout.p + 1);
    let (mut stack, mut heap) = ([0.0f64; 32], Vec::new());
    let xb: &mut [f64] = if d <= stack.len() {
        &mut stack[..d]
    } else {
        heap.resize(d, 0.0);
        &mut heap
    };
    for a in 0..p {
        xb[a] = x[a] - origin[a];
    }
    xb[p] = 1.0;
    let nx = tri(d);
    let (hess, grad) = out.split_at_mut(layout.hessian_width());
    let (xx, rest) = hess.split_at_mut(nx);
    upper_outer(xb, xx);
    if !layout.identity {
        // S^{00} block last, so that the x̄x̄ᵀ products are read while block 0 is written
        for (sab, dst) in s[1..].iter().zip(rest.chunks_exact_mut(nx)) {
            dst.iter_mut().zip(xx.iter()).for_each(|(o, &v)| *o = sab * v);
        }
        xx.iter_mut().for_each(|v| *v *= s[0]);
    }
    for (a, dst) in grad.chunks_exact_mut(d).enumerate() {
        dst.iter_mut().zip(xb.iter()).for_each(|(o, &v)| *o = r[a] * v);
    }
}

/// `W K` for every model of `fields` (row `m` of `M×F`, [`Layout::width`]): the weights
/// `w_nm = exp(−‖x_n − c_m‖²/(2 var))` at least `min_weight` (others 0, as the sparse lists leave
/// them out), divided by `sums[n]` when given (normalised weighting); samples not `terms.active`
/// contribute nothing. `x` is `N×P`, `origin` the common origin of `x̄`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn assemble(
    fields: &ReceptiveFields,
    x: &[f64],
    terms: &SampleTerms,
    layout: &Layout,
    origin: &[f64],
    min_weight: f64,
    sums: Option<&[f64]>,
) -> Vec<f64> {
    let (p, q) = (layout.p, layout.q);
    let (nt, width) = (tri(q), layout.width());
    let n = x.len() / p;
    let m = fields.len();
    let mut out = vec![0.0; m * width];
    let mut k = vec![0.0; SLAB.min(n) * width];
    let r2 = fields.radius2(min_weight);
    let inv = 1.0 / (2.0 * fields.var);
    for start in (0..n).step_by(SLAB) {
        let len = SLAB.min(n - start);
        let ks = &mut k[..len * width];
        ks.par_chunks_mut(width).enumerate().for_each(|(i, row)| {
            let s = start + i;
            if terms.active[s] {
                let sn = &terms.s[s * nt..(s + 1) * nt];
                sample_row(layout, &x[s * p..(s + 1) * p], origin, sn, &terms.r[s * q..(s + 1) * q], row);
            } else {
                row.fill(0.0);
            }
        });
        let ks = &*ks;
        let xs = &x[start * p..(start + len) * p];
        let block = block_models(m);
        out.par_chunks_mut(block * width).enumerate().for_each(|(b, hb)| {
            let rows = hb.len() / width;
            let models = b * block..b * block + rows;
            // models × samples, column-major: the weights of one sample are contiguous
            let mut w = crate::linalg::pairwise_dist2(&fields.centres[models.start * p..models.end * p], xs, p);
            for (i, mut col) in w.column_iter_mut().enumerate() {
                let scale = sums.map_or(1.0, |s| 1.0 / s[start + i]);
                for v in col.iter_mut() {
                    *v = if *v <= r2 { (-*v * inv).exp() * scale } else { 0.0 };
                }
            }
            // SAFETY: `w` is rows×len column-major (strides 1, rows), `ks` len×width row-major
            // (strides width, 1), `hb` rows×width row-major; all three are distinct allocations
            // of exactly those sizes.
            unsafe {
                matrixmultiply::dgemm(
                    rows,
                    len,
                    width,
                    1.0,
                    w.as_ptr(),
                    1,
                    rows as isize,
                    ks.as_ptr(),
                    width as isize,
                    1,
                    1.0,
                    hb.as_mut_ptr(),
                    width as isize,
                    1,
                );
            }
        });
    }
    out
}

/// Moves one model's row of [`assemble`] from the common origin to the model's centre
/// (`delta = c − o`): returns the `tri(Q)×tri(P+1)` Hessian blocks `Σ w S^{ab} x̃x̃ᵀ` (row-major)
/// and the `Q×(P+1)` gradient `Σ w r ⊗ x̃` of [`super::objective`], `x̃ = C x̄`,
/// `C = [[I, −delta], [0, 1]]`.
pub(crate) fn recentre(layout: &Layout, row: &[f64], delta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (p, q, d) = (layout.p, layout.q, layout.p + 1);
    let nx = tri(d);
    let (nt, hw) = (tri(q), layout.hessian_width());
    let mut full = vec![0.0; d * d];
    let mut block = vec![0.0; nx];
    let mut hs = vec![0.0; nt * nx];
    let mut moved: Vec<Vec<f64>> = Vec::with_capacity(layout.s_entries());
    for src in row[..hw].chunks_exact(nx) {
        let mut idx = 0;
        for i in 0..d {
            for j in i..d {
                full[i * d + j] = src[idx];
                full[j * d + i] = src[idx];
                idx += 1;
            }
        }
        // rows, then columns: X ↦ C X, then ↦ (C X) Cᵀ
        for i in 0..p {
            for j in 0..d {
                full[i * d + j] -= delta[i] * full[p * d + j];
            }
        }
        for i in 0..d {
            let last = full[i * d + p];
            for j in 0..p {
                full[i * d + j] -= delta[j] * last;
            }
        }
        let mut idx = 0;
        for i in 0..d {
            for j in i..d {
                block[idx] = full[i * d + j];
                idx += 1;
            }
        }
        moved.push(block.clone());
    }
    if layout.identity {
        // S = I: the diagonal blocks (a, a) are x̄x̄ᵀ, the others zero
        let mut e = 0;
        for a in 0..q {
            for b in a..q {
                if a == b {
                    hs[e * nx..(e + 1) * nx].copy_from_slice(&moved[0]);
                }
                e += 1;
            }
        }
    } else {
        for (e, blk) in moved.iter().enumerate() {
            hs[e * nx..(e + 1) * nx].copy_from_slice(blk);
        }
    }
    let mut g = row[hw..hw + q * d].to_vec();
    for ga in g.chunks_exact_mut(d) {
        let last = ga[p];
        for i in 0..p {
            ga[i] -= delta[i] * last;
        }
    }
    (hs, g)
}

/// Fits every model of `fields` through [`assemble`] and [`recentre`], then solves the models'
/// systems in parallel ([`solve_centred`]); the same `B_m` (row-major, model after model) as the
/// per-model sparse fit, up to rounding. `identity` says `S_n = I` for every sample (DPL);
/// `tick` is called once per solved model.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_all(
    fields: &ReceptiveFields,
    x: &[f64],
    terms: &SampleTerms,
    identity: bool,
    min_weight: f64,
    sums: Option<&[f64]>,
    solver: &Solver,
    tick: &(dyn Fn() + Sync),
) -> Vec<f64> {
    let (p, q) = (fields.p, terms.q);
    let layout = Layout { p, q, identity };
    let n = x.len() / p;
    // the mean state as the common origin keeps the products about the size of the centred ones
    let origin: Vec<f64> = (0..p).map(|a| x.iter().skip(a).step_by(p).sum::<f64>() / n as f64).collect();
    let wk = assemble(fields, x, terms, &layout, &origin, min_weight, sums);
    let width = layout.width();
    wk.par_chunks(width)
        .enumerate()
        .flat_map_iter(|(m, row)| {
            let c = fields.centre(m);
            let delta: Vec<f64> = c.iter().zip(&origin).map(|(c, o)| c - o).collect();
            let (hs, g) = recentre(&layout, row, &delta);
            let nx = tri(p + 1);
            let b = solve_centred(c, q, |e, f| hs[e * nx + f], |a, i| g[a * (p + 1) + i], solver);
            tick();
            b
        })
        .collect()
}
