//! The no-overlap train/test split of thesis Fig. 3.7 (docs/methods.md §5): a test sample never shares its
//! start pose or its constraint with any training sample.

use super::dataset::Labels;
use crate::error::{Error, Result};
use std::collections::BTreeSet;

/// Indices of a train/test split.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training samples, ascending.
    pub train: Vec<usize>,
    /// Test samples, ascending.
    pub test: Vec<usize>,
}

/// Which labels decide overlap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overlap {
    /// Sharing the constraint or the start pose (Fig. 3.7).
    ConstraintOrPose,
    /// Sharing the constraint only (one fixed start pose for all data, thesis §3.5.4).
    Constraint,
}

/// Training indices for the test samples `test`: every sample that shares a constraint (or, with
/// [`Overlap::ConstraintOrPose`], a start pose) with a test sample is dropped.
pub fn no_overlap(labels: &Labels, test: &[usize], overlap: Overlap) -> Result<Split> {
    let n = labels.constraint.len();
    if let Some(&i) = test.iter().find(|&&i| i >= n) {
        return Err(Error::Invalid(format!("test sample {i} does not exist ({n} samples)")));
    }
    let cons: BTreeSet<i64> = test.iter().map(|&i| labels.constraint[i]).collect();
    let poses: BTreeSet<i64> = test.iter().map(|&i| labels.pose[i]).collect();
    let train: Vec<usize> = (0..n)
        .filter(|&i| {
            !cons.contains(&labels.constraint[i])
                && (overlap == Overlap::Constraint || !poses.contains(&labels.pose[i]))
        })
        .collect();
    let mut test = test.to_vec();
    test.sort_unstable();
    test.dedup();
    if train.is_empty() {
        return Err(Error::InsufficientData(
            "no training sample is left once the test set's constraints and poses are dropped".into(),
        ));
    }
    Ok(Split { train, test })
}

/// Test samples under the constraints `constraints` and (if given) the start poses `poses`,
/// and (if given) the trajectories `trajectories`; then the no-overlap split for them.
pub fn hold_out(
    labels: &Labels,
    constraints: &[i64],
    poses: Option<&[i64]>,
    trajectories: Option<&[i64]>,
) -> Result<Split> {
    let n = labels.constraint.len();
    let test: Vec<usize> = (0..n)
        .filter(|&i| {
            constraints.contains(&labels.constraint[i])
                && poses.is_none_or(|p| p.contains(&labels.pose[i]))
                && trajectories.is_none_or(|t| t.contains(&labels.trajectory[i]))
        })
        .collect();
    if test.is_empty() {
        return Err(Error::InsufficientData("no sample matches the held-out constraints and poses".into()));
    }
    let overlap = if poses.is_some() { Overlap::ConstraintOrPose } else { Overlap::Constraint };
    no_overlap(labels, &test, overlap)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_labels() -> Labels {
        // 3 constraints × 4 poses × 2 trajectories, one sample each
        let mut l = Labels::default();
        for c in 0..3 {
            for p in 0..4 {
                for t in 0..2 {
                    l.constraint.push(c);
                    l.pose.push(p);
                    l.trajectory.push(t);
                    l.step.push(0);
                }
            }
        }
        l
    }

    #[test]
    fn no_test_sample_shares_pose_or_constraint_with_training() {
        let l = grid_labels();
        let s = hold_out(&l, &[2], Some(&[3]), Some(&[1])).unwrap();
        assert_eq!(s.test.len(), 1);
        // training: constraints 0,1 × poses 0..3 × 2 trajectories = 12
        assert_eq!(s.train.len(), 12);
        for &i in &s.train {
            for &j in &s.test {
                assert!(l.constraint[i] != l.constraint[j] && l.pose[i] != l.pose[j]);
            }
        }
        // by constraint only: everything under constraints 0 and 1
        let s = hold_out(&l, &[0], None, None).unwrap();
        assert_eq!((s.test.len(), s.train.len()), (8, 16));
        assert!(hold_out(&l, &[9], None, None).is_err());
        assert!(no_overlap(&l, &[99], Overlap::Constraint).is_err());
    }
}
