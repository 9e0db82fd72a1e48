//! The thesis' experiments (§3.5) as data: recipes plus runners that return results.
//!
//! Summary statistics are shared here so every experiment reports mean ± std the same way;
//! [`registry`] lists every experiment behind one trait, [`figure`] describes what each draws.

pub mod fig_3_6;
pub mod fig_3_8;
pub mod figure;
pub mod generalise;
pub mod memo;
pub mod registry;
pub mod tables;

use serde::{Deserialize, Serialize};

/// Most trials an experiment runs (each is a full simulate-and-learn run: a thousand take hours).
pub const MAX_TRIALS: usize = 1000;

/// An error unless `1 ≤ trials ≤` [`MAX_TRIALS`]; `what` names the count (e.g. "--trials").
pub fn check_trials(trials: usize, what: &str) -> crate::Result<()> {
    if trials == 0 || trials > MAX_TRIALS {
        return Err(crate::Error::Invalid(format!(
            "{what} must be from 1 to {MAX_TRIALS} (each trial simulates and learns afresh), got {trials}"
        )));
    }
    Ok(())
}

/// Stream tag of the per-trial seeds.
const TAG_TRIAL: u64 = 0x7431;

/// The seed of trial `trial` under master `seed`, shared by every experiment: one draw from the
/// seeded stream `(seed, trial)`, so trials get unrelated seeds.
///
/// ```
/// use nullspace::experiments::trial_seed;
/// assert_eq!(trial_seed(1, 3), trial_seed(1, 3));
/// assert_ne!(trial_seed(1, 3), trial_seed(1, 4));
/// assert_ne!(trial_seed(1, 3), trial_seed(2, 3));
/// ```
pub fn trial_seed(seed: u64, trial: usize) -> u64 {
    rand::Rng::random(&mut crate::rng::stream(seed, &[TAG_TRIAL, trial as u64]))
}

/// Mean and (population) standard deviation over trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Mean over trials.
    pub mean: f64,
    /// Standard deviation over trials (population, divides by the number of trials).
    pub std: f64,
}

impl MeanStd {
    /// Summary of `v`; NaN for an empty slice.
    ///
    /// ```
    /// let m = nullspace::experiments::MeanStd::of(&[1.0, 2.0, 3.0, 4.0]);
    /// assert_eq!(m.mean, 2.5);
    /// assert!((m.std - 1.25f64.sqrt()).abs() < 1e-15);
    /// ```
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return MeanStd { mean: f64::NAN, std: f64::NAN };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        MeanStd { mean, std: var.sqrt() }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn mean_std() {
        let m = super::MeanStd::of(&[1.0, 3.0]);
        assert_eq!((m.mean, m.std), (2.0, 1.0));
    }
}
