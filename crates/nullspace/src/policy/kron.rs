//! The normal equations of a design with Kronecker blocks (docs/methods.md §4.4),
//! `G(x) = [B_1(x) ⊗ φ_1(x)ᵀ | … | B_J(x) ⊗ φ_J(x)ᵀ]`, `B_j` `Q×r_j`, `φ_j` `K_j` features,
//! column `off_j + α·K_j + k` of `G` being `B_j[:, α] φ_j[k]` (task-space models: `J_F⁺ ⊗ ψᵀ`
//! and `I_Q ⊗ (q, 1)ᵀ`; global RBF models: `I_Q ⊗ (φ, 1)ᵀ`).
//!
//! Every objective's normal equations are `H = Σ_n G_nᵀ S_n G_n`, `g = Σ_n G_nᵀ r_n`,
//! `c = Σ_n ‖u_n‖²` with per-sample `S_n`, `r_n` (LWCP `ÑᵀÑ`, `Ñᵀu`; LWCC `ûûᵀ`, `u`; DPL `I`,
//! `u`; see [`super::linear`]). Block `(i, j)` of `H` is then
//!
//! ```text
//! H_ij[(α, k), (β, l)] = Σ_n M_n^{αβ} φ_i[k] φ_j[l],   M_n = B_iᵀ S_n B_j  (r_i × r_j),
//! ```
//!
//! one matrix product `Φ_iᵀ Z_α` per `α` over a block of samples, `Z_α[n, (β, l)] = M_n^{αβ} φ_j[l]`:
//! `D²` multiply–adds per sample (half of them by symmetry) where the rows of an expanded
//! `R_n G_n` cost `rank(S_n)·D²` (LWCP: `Q − S` rows). Only blocks `(i, α) ≤ (j, β)` are
//! computed; the lower triangle is the mirror of the upper.

use super::linear::{GroupScatter, LinearModel};
use super::objective::{sample_terms, Method};
use crate::data::Dataset;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// One column block `B_j(x) ⊗ φ_j(x)ᵀ` of a structured design: `B_j` is `Q × rows`, `φ_j` has
/// `features` entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KronBlock {
    /// Columns `r_j` of `B_j`.
    pub rows: usize,
    /// Features `K_j` of `φ_j`.
    pub features: usize,
    /// `B_j = I_Q` at every state (`rows = Q`): its products with `S_n` and `r_n` are skipped,
    /// `B_iᵀ S_n I = B_iᵀ S_n`.
    pub identity: bool,
}

/// Samples per unit of work: one matrix product per `(i, j, α)` over this many samples.
const BLOCK: usize = 1024;

/// [`super::linear::scatter`] for a model whose design has the Kronecker `blocks`; `groups` are
/// the sample indices of each group (label order), `labels` their labels.
pub(crate) fn scatter(
    model: &dyn LinearModel,
    blocks: &[KronBlock],
    method: Method,
    data: &Dataset,
    projections: Option<&[DMatrix<f64>]>,
    zero_tol: f64,
    groups: &[(i64, &[usize])],
) -> Vec<GroupScatter> {
    let (p, q, d) = (data.p, data.q, model.dim());
    let nblk = blocks.len();
    // offsets of each block's parameters, of its B_j in the concatenated B's, of its φ_j
    let mut off = vec![0; nblk];
    let mut boff = vec![0; nblk];
    let mut foff = vec![0; nblk];
    for j in 1..nblk {
        off[j] = off[j - 1] + blocks[j - 1].rows * blocks[j - 1].features;
        boff[j] = boff[j - 1] + q * blocks[j - 1].rows;
        foff[j] = foff[j - 1] + blocks[j - 1].features;
    }
    let (bw, fw) = (boff[nblk - 1] + q * blocks[nblk - 1].rows, foff[nblk - 1] + blocks[nblk - 1].features);
    let rmax = blocks.iter().map(|b| b.rows).max().unwrap_or(0);
    let wmax = blocks.iter().map(|b| b.rows * b.features).max().unwrap_or(0);
    let units: Vec<(usize, &[usize])> =
        groups.iter().enumerate().flat_map(|(gi, (_, idx))| idx.chunks(BLOCK).map(move |b| (gi, b))).collect();
    let parts: Vec<(usize, GroupScatter)> = units
        .par_iter()
        .map(|&(gi, unit)| {
            let mut bm = vec![0.0; unit.len() * bw];
            let mut phi = vec![0.0; unit.len() * fw];
            let mut sr = vec![0.0; unit.len() * (q * q + q)];
            let mut c = 0.0;
            let mut nb = 0;
            for &i in unit {
                let ui = &data.u[i * q..(i + 1) * q];
                let (s, r) = sr[nb * (q * q + q)..(nb + 1) * (q * q + q)].split_at_mut(q * q);
                if !sample_terms(method, ui, projections.map(|pr| &pr[i]), zero_tol, s, r) {
                    continue;
                }
                model.kron_design(
                    &data.x[i * p..(i + 1) * p],
                    &mut bm[nb * bw..(nb + 1) * bw],
                    &mut phi[nb * fw..(nb + 1) * fw],
                );
                c += ui.iter().map(|v| v * v).sum::<f64>();
                nb += 1;
            }
            let mut h = DMatrix::<f64>::zeros(d, d);
            let mut g = DVector::<f64>::zeros(d);
            let mut t = vec![0.0; q * rmax];
            let mut m = vec![0.0; nb * rmax * rmax];
            let mut z = vec![0.0; nb * wmax];
            for i in 0..nblk {
                let (ri, ki) = (blocks[i].rows, blocks[i].features);
                // g_i[(α, k)] = Σ_n (B_iᵀ r_n)_α φ_i[k]
                for n in 0..nb {
                    let b = &bm[n * bw + boff[i]..n * bw + boff[i] + q * ri];
                    let r = &sr[n * (q * q + q) + q * q..(n + 1) * (q * q + q)];
                    let f = &phi[n * fw + foff[i]..n * fw + foff[i] + ki];
                    for a in 0..ri {
                        let br: f64 =
                            if blocks[i].identity { r[a] } else { (0..q).map(|e| b[e * ri + a] * r[e]).sum() };
                        let ga = &mut g.as_mut_slice()[off[i] + a * ki..off[i] + (a + 1) * ki];
                        ga.iter_mut().zip(f).for_each(|(o, &fk)| *o += br * fk);
                    }
                }
                for j in i..nblk {
                    let (rj, kj) = (blocks[j].rows, blocks[j].features);
                    // M_n = B_iᵀ S_n B_j, without the products by an identity B
                    let (id_i, id_j) = (blocks[i].identity, blocks[j].identity);
                    for n in 0..nb {
                        let s = &sr[n * (q * q + q)..n * (q * q + q) + q * q];
                        let bi = &bm[n * bw + boff[i]..n * bw + boff[i] + q * ri];
                        let bj = &bm[n * bw + boff[j]..n * bw + boff[j] + q * rj];
                        // t = S_n B_j (q × rj)
                        // (rows of t and M as sums of scaled rows, over contiguous memory, each
                        // entry summed in the order of its inner index)
                        let t: &[f64] = if id_j {
                            s
                        } else {
                            let t = &mut t[..q * rj];
                            t.fill(0.0);
                            for (te, se) in t.chunks_exact_mut(rj).zip(s.chunks_exact(q)) {
                                for (&sef, bf) in se.iter().zip(bj.chunks_exact(rj)) {
                                    te.iter_mut().zip(bf).for_each(|(o, &v)| *o += sef * v);
                                }
                            }
                            t
                        };
                        let mn = &mut m[n * ri * rj..(n + 1) * ri * rj];
                        if id_i {
                            mn.copy_from_slice(&t[..ri * rj]);
                        } else {
                            mn.fill(0.0);
                            for (be, te) in bi.chunks_exact(ri).zip(t.chunks_exact(rj)) {
                                for (ma, &bea) in mn.chunks_exact_mut(rj).zip(be) {
                                    ma.iter_mut().zip(te).for_each(|(o, &v)| *o += bea * v);
                                }
                            }
                        }
                    }
                    for a in 0..ri {
                        let b0 = if i == j { a } else { 0 };
                        let width = (rj - b0) * kj;
                        for n in 0..nb {
                            let f = &phi[n * fw + foff[j]..n * fw + foff[j] + kj];
                            let zn = &mut z[n * width..(n + 1) * width];
                            for b in b0..rj {
                                let mab = m[n * ri * rj + a * rj + b];
                                for (o, &fl) in zn[(b - b0) * kj..(b - b0 + 1) * kj].iter_mut().zip(f) {
                                    *o = mab * fl;
                                }
                            }
                        }
                        let (row, col) = (off[i] + a * ki, off[j] + b0 * kj);
                        // SAFETY: Φ_iᵀ is ki×nb with strides (1, fw) inside `phi` (nb·fw values),
                        // Z is nb×width row-major inside `z` (≥ nb·width values), and the
                        // destination is the ki×width block of the column-major d×d `h` at
                        // (row, col), row + ki ≤ d and col + width ≤ d; the three do not overlap.
                        unsafe {
                            matrixmultiply::dgemm(
                                ki,
                                nb,
                                width,
                                1.0,
                                phi.as_ptr().add(foff[i]),
                                1,
                                fw as isize,
                                z.as_ptr(),
                                width as isize,
                                1,
                                1.0,
                                h.as_mut_ptr().add(col * d + row),
                                1,
                                d as isize,
                            );
                        }
                    }
                }
            }
            (gi, GroupScatter { label: groups[gi].0, h, g, c })
        })
        .collect();
    let mut out: Vec<GroupScatter> = groups.iter().map(|&(l, _)| GroupScatter::zeros(l, d)).collect();
    for (gi, s) in parts {
        out[gi].add(&s);
    }
    // every entry above the diagonal lies in a computed block (its row's segment (i, α) is at
    // most its column's); the lower triangle is their mirror
    for o in &mut out {
        o.h.fill_lower_triangle_with_upper_triangle();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::linear::{scatter, LinearModel};
    use super::super::objective::Method;
    use super::super::select::family;
    use crate::robot::Robot;
    use crate::sim::recipe::{Recipe, RecipeOptions};
    use nalgebra::DMatrix;

    /// A model seen through its design alone, so that [`scatter`] takes the expanded-rows path.
    struct Plain<'a>(&'a dyn LinearModel);
    impl LinearModel for Plain<'_> {
        fn p(&self) -> usize {
            self.0.p()
        }
        fn q(&self) -> usize {
            self.0.q()
        }
        fn dim(&self) -> usize {
            self.0.dim()
        }
        fn design(&self, x: &[f64], g: &mut [f64]) {
            self.0.design(x, g)
        }
    }

    /// The Kronecker normal equations equal those of the expanded rows `R_n G_n` for every
    /// member of the family and every objective (to rounding), and the blocks give the design.
    #[test]
    fn kronecker_normal_equations_equal_the_expanded_ones() {
        let o = RecipeOptions { seed: 3, poses: Some(3), steps: Some(30), constraints: Some(3), ..Default::default() };
        let mut data = Recipe::Table33.plan(&o).unwrap().run(&|_| {}).unwrap();
        // one zero action, which LWCC skips
        data.u[..7].fill(0.0);
        let robot = Robot::lwr3();
        let proj: Vec<DMatrix<f64>> = (0..data.len()).map(|i| data.projection(i).unwrap()).collect();
        for spec in family(&data, &robot) {
            let model = spec.build(&data, &robot, 1).unwrap();
            let blocks = model.kron_blocks();
            assert!(!blocks.is_empty(), "{spec}");
            // the blocks reproduce the design
            let (q, d) = (data.q, model.dim());
            let bw: usize = blocks.iter().map(|b| q * b.rows).sum();
            let fw: usize = blocks.iter().map(|b| b.features).sum();
            let (mut b, mut phi, mut g) = (vec![0.0; bw], vec![0.0; fw], vec![0.0; q * d]);
            let x = data.x(5);
            model.kron_design(x, &mut b, &mut phi);
            model.design(x, &mut g);
            let (mut col, mut bo, mut fo) = (0, 0, 0);
            for blk in &blocks {
                if blk.identity {
                    assert_eq!(blk.rows, q, "{spec}: an identity block has Q rows");
                    for e in 0..q * q {
                        assert_eq!(b[bo + e], if e % (q + 1) == 0 { 1.0 } else { 0.0 }, "{spec}: B = I");
                    }
                }
                for a in 0..blk.rows {
                    for k in 0..blk.features {
                        for e in 0..q {
                            let want = b[bo + e * blk.rows + a] * phi[fo + k];
                            assert!((g[e * d + col] - want).abs() < 1e-14, "{spec}: G[{e}, {col}]");
                        }
                        col += 1;
                    }
                }
                bo += q * blk.rows;
                fo += blk.features;
            }
            assert_eq!(col, d);
            for method in [Method::Lwcp, Method::Lwcc, Method::Dpl] {
                let pr = (method == Method::Lwcp).then_some(&proj[..]);
                let fast = scatter(&model, method, &data, pr, 1e-9).unwrap();
                let slow = scatter(&Plain(&model), method, &data, pr, 1e-9).unwrap();
                assert_eq!(fast.len(), slow.len());
                for (f, s) in fast.iter().zip(&slow) {
                    assert_eq!(f.label, s.label);
                    let scale = s.h.amax();
                    assert!((&f.h - &s.h).amax() <= 1e-11 * scale, "{spec} {method:?}: H");
                    assert!((&f.h - f.h.transpose()).amax() == 0.0, "{spec} {method:?}: H symmetric");
                    assert!((&f.g - &s.g).amax() <= 1e-11 * s.g.amax(), "{spec} {method:?}: g");
                    assert!((f.c - s.c).abs() <= 1e-11 * s.c, "{spec} {method:?}: c {} vs {}", f.c, s.c);
                }
            }
        }
    }
}
