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
    /// Adds the bits of every value of `v`, and its length.
    pub fn floats(mut self, v: &[f64]) -> Self {
        v.len().hash(&mut self.0);
        // the bits as bytes, one `write` per chunk of values rather than one per value
        let mut bytes = [0u8; 8 * 512];
        for chunk in v.chunks(512) {
            for (b, x) in bytes.chunks_exact_mut(8).zip(chunk) {
                b.copy_from_slice(&x.to_bits().to_le_bytes());
            }
            self.0.write(&bytes[..8 * chunk.len()]);
        }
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
    }
}
