//! The no-overlap train/test split of thesis Fig. 3.7.
