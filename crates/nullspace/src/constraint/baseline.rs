//! The literature's constraint estimator (SPEC §3.2): hyperspherical angles fitted by Levenberg–Marquardt.
