//! Number formatting shared by every text report (the CLI's tables, a bundle's `report.txt`).

/// `v` for a table: `0`, four decimals for magnitudes in `[1e-3, 1e4)`, else three significant
/// decimals in scientific notation; NaN and infinities as Rust prints them.
///
/// ```
/// use nullspace::format::fmt_num;
/// assert_eq!(fmt_num(0.0), "0");
/// assert_eq!(fmt_num(0.01234), "0.0123");
/// assert_eq!(fmt_num(1.5e-7), "1.500e-7");
/// ```
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if !v.is_finite() {
        format!("{v}")
    } else if (1e-3..1e4).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn formats_by_magnitude() {
        assert_eq!(super::fmt_num(0.0), "0");
        assert_eq!(super::fmt_num(1.5), "1.5000");
        assert_eq!(super::fmt_num(-2e-4), "-2.000e-4");
        assert_eq!(super::fmt_num(12345.0), "1.234e4");
        assert_eq!(super::fmt_num(f64::NAN), "NaN");
    }
}
