//! The simulator of constrained motion: policies, constraints, rollout, data recipes (SPEC §2).
