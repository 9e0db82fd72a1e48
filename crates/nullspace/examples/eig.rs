use nalgebra::DMatrix;
use std::time::Instant;
fn main() {
    let a = DMatrix::<f64>::from_fn(70, 200, |i, j| ((i * 7 + j * 13) as f64).sin());
    let h = &a * a.transpose();
    let t = Instant::now();
    let mut s = 0.0;
    for _ in 0..200 { let e = nalgebra::SymmetricEigen::new(h.clone()); s += e.eigenvalues[0]; }
    println!("eig {:.3} ms {s}", t.elapsed().as_secs_f64() * 1e3 / 200.0);
    let t = Instant::now();
    for _ in 0..200 { let c = (h.clone() + DMatrix::identity(70,70)*1e-6).cholesky().unwrap(); s += c.l()[(0,0)]; }
    println!("chol {:.3} ms {s}", t.elapsed().as_secs_f64() * 1e3 / 200.0);
    let b = DMatrix::<f64>::from_fn(150, 28, |i, j| ((i * 3 + j) as f64).cos());
    let c = DMatrix::<f64>::from_fn(150, 55, |i, j| ((i * 5 + j) as f64).cos());
    let t = Instant::now();
    for _ in 0..2000 { let r = b.tr_mul(&c); s += r[(0,0)]; }
    println!("gemm150 {:.4} ms {s}", t.elapsed().as_secs_f64() * 1e3 / 2000.0);
}
