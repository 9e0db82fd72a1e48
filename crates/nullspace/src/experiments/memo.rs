//! Work shared between the experiments of one run: `reproduce all` fits Table 3.3's trials for
//! `table-3.3` and again for `generalise` (the same data, split, fields and fits), so each
//! expensive result is kept under a key naming all of its inputs (their contents, hashed) and
//! handed to the next stage that asks for the same thing. A hit returns a copy of what the first
//! computation returned, so the numbers do not depend on what ran before.

use crate::data::Dataset;
use crate::error::Result;
use nalgebra::DMatrix;
use std::any::Any;
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

/// Results of earlier stages by key; [`Memo::default`] starts empty.
#[derive(Default)]
pub struct Memo {
    kept: Mutex<HashMap<String, Arc<dyn Any + Send + Sync>>>,
}

impl Memo {
    /// The value kept under `key`, else `compute()`'s (kept when it succeeds). The lock is not
    /// held while computing, so stages may use the memo inside.
    pub fn get_or<T: Clone + Send + Sync + 'static>(
        &self,
        key: String,
        compute: impl FnOnce() -> Result<T>,
    ) -> Result<T> {
        let kept = self.kept.lock().unwrap_or_else(|p| p.into_inner()).get(&key).cloned();
        if let Some(v) = kept.and_then(|v| v.downcast::<T>().ok()) {
            return Ok(T::clone(&v));
        }
        let v = compute()?;
        self.kept.lock().unwrap_or_else(|p| p.into_inner()).insert(key, Arc::new(v.clone()));
        Ok(v)
    }

    /// Number of results kept.
    pub fn len(&self) -> usize {
        self.kept.lock().unwrap_or_else(|p| p.into_inner()).len()
    }

    /// Whether nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A 64-bit digest of values' bit patterns, for keys.
#[derive(Default, Clone)]
pub struct Digest(std::collections::hash_map::DefaultHasher);

impl Digest {
    /// Adds the bits of every value of `v`, and its length, through `fold_words` (several
    /// times faster than feeding each value to the keyed hasher; a key digests tens of MB).
    pub fn floats(mut self, v: &[f64]) -> Self {
        v.len().hash(&mut self.0);
        fold_words(v).hash(&mut self.0);
        self
    }

    /// Adds the integers of `v`, and its length.
    pub fn ints(mut self, v: &[i64]) -> Self {
        v.hash(&mut self.0);
        self
    }

    /// Adds every matrix of `m` (shape and entries).
    pub fn matrices(mut self, m: &[DMatrix<f64>]) -> Self {
        m.len().hash(&mut self.0);
        for a in m {
            a.shape().hash(&mut self.0);
            self = self.floats(a.as_slice());
        }
        self
    }

    /// Adds what a policy fit reads of a dataset: states, actions, `Φ_A`, labels and task points
    /// (not the ground truth `U_full`, `π` and `N`, which only the evaluation reads).
    pub fn dataset(self, d: &Dataset) -> Self {
        let mut s = self.floats(&d.x).floats(&d.u);
        if let Some((t, phi)) = &d.phi_a {
            t.hash(&mut s.0);
            s = s.floats(phi);
        }
        let l = &d.labels;
        s = s.ints(&l.constraint).ints(&l.pose).ints(&l.trajectory).ints(&l.step);
        (d.p, d.q).hash(&mut s.0);
        s.debug(&d.task_points)
    }

    /// Adds `v`'s `Debug` text (floats print exactly, in the shortest round-trip form).
    pub fn debug(mut self, v: &impl std::fmt::Debug) -> Self {
        format!("{v:?}").hash(&mut self.0);
        self
    }

    /// The digest as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0.finish())
    }
}

/// A 128-bit digest of the bits of `v`: four lanes, each taking two values at a time through the
/// 128-bit "folded multiply" `m(a, b) = lo(a·b) ⊕ hi(a·b)` of wyhash (every input bit reaches
/// every output bit) and then rotated and multiplied by an odd constant (invertible, so a lane
/// never forgets what it held); the last values are padded with zeros, and the lanes are folded
/// together with the count.
fn fold_words(v: &[f64]) -> (u64, u64) {
    const K: [u64; 4] = [0xa076_1d64_78bd_642f, 0xe703_7ed1_a0b4_28db, 0x8ebc_6af0_9c88_c6e3, 0x5899_65cc_7537_4cc3];
    let fold = |a: u64, b: u64| {
        let r = u128::from(a) * u128::from(b);
        (r as u64) ^ ((r >> 64) as u64)
    };
    let mut lanes = K;
    let mut take = |c: &[f64]| {
        for (j, lane) in lanes.iter_mut().enumerate() {
            let (a, b) = (c[2 * j].to_bits(), c[2 * j + 1].to_bits());
            *lane = (*lane ^ fold(a ^ K[j], b ^ K[(j + 1) % 4])).rotate_left(29).wrapping_mul(K[(j + 2) % 4] | 1);
        }
    };
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        take(c);
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let mut padded = [0.0; 8];
        padded[..rest.len()].copy_from_slice(rest);
        take(&padded);
    }
    let lo = fold(lanes[0] ^ K[1], lanes[1] ^ (v.len() as u64));
    let hi = fold(lanes[2] ^ K[3], lanes[3] ^ K[0]);
    (fold(lo ^ K[2], hi ^ K[1]), fold(hi ^ K[0], lo ^ K[3]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn a_kept_result_is_computed_once_and_errors_are_not_kept() {
        let memo = Memo::default();
        let calls = AtomicUsize::new(0);
        let f = || {
            calls.fetch_add(1, Ordering::Relaxed);
            Ok(vec![1.0, 2.0])
        };
        assert_eq!(memo.get_or("a".into(), f).unwrap(), vec![1.0, 2.0]);
        assert_eq!(memo.get_or("a".into(), f).unwrap(), vec![1.0, 2.0]);
        assert_eq!(calls.load(Ordering::Relaxed), 1);
        let failed: Result<Vec<f64>> = memo.get_or("b".into(), || Err(crate::Error::Invalid("no".into())));
        assert!(failed.is_err());
        assert_eq!(memo.len(), 1);
        // Another type under the same key is computed, not mistaken for the kept one.
        assert_eq!(memo.get_or("a".into(), || Ok(3usize)).unwrap(), 3);
    }

    #[test]
    fn digests_tell_contents_apart() {
        let a = Digest::default().floats(&[1.0, 2.0]).hex();
        assert_eq!(a, Digest::default().floats(&[1.0, 2.0]).hex());
        assert_ne!(a, Digest::default().floats(&[1.0, 2.0000000000000004]).hex());
        assert_ne!(a, Digest::default().floats(&[1.0]).floats(&[2.0]).hex());
        assert_ne!(Digest::default().floats(&[0.0]).hex(), Digest::default().floats(&[-0.0]).hex());
        // a trailing zero, and any one flipped bit anywhere in a long vector, give another digest
        assert_ne!(Digest::default().floats(&[3.0]).hex(), Digest::default().floats(&[3.0, 0.0]).hex());
        let v: Vec<f64> = (0..37).map(|i| i as f64 * 0.37).collect();
        let base = Digest::default().floats(&v).hex();
        let mut seen = std::collections::HashSet::new();
        for i in 0..v.len() {
            for bit in [0, 17, 52, 63] {
                let mut w = v.clone();
                w[i] = f64::from_bits(w[i].to_bits() ^ (1 << bit));
                let d = Digest::default().floats(&w).hex();
                assert_ne!(d, base, "value {i}, bit {bit}");
                assert!(seen.insert(d), "value {i}, bit {bit}: a digest seen before");
            }
        }
    }
}
