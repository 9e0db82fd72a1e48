//! Error metrics of the thesis §3.4, all normalised by the variance of the true policy.

pub mod policy;
pub mod projection;

/// `σ²_π = Σ_d Var_d(π)`: population variance of the true policy over the evaluated samples,
/// summed over dimensions (docs/methods.md §3.3); `pi` is `N×Q` row-major.
pub fn policy_variance(pi: &[f64], q: usize) -> f64 {
    let n = pi.len() / q;
    if n == 0 {
        return 0.0;
    }
    let mut total = 0.0;
    for d in 0..q {
        let mean = (0..n).map(|i| pi[i * q + d]).sum::<f64>() / n as f64;
        total += (0..n).map(|i| (pi[i * q + d] - mean).powi(2)).sum::<f64>() / n as f64;
    }
    total
}

#[cfg(test)]
mod tests {
    #[test]
    fn variance_of_known_data() {
        // dims: [1,3] var 1; [0,0] var 0
        assert!((super::policy_variance(&[1.0, 0.0, 3.0, 0.0], 2) - 1.0).abs() < 1e-15);
    }
}
