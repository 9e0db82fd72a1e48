use nullspace::policy::*;
use std::time::Instant;
fn cpu() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap();
    let f: Vec<&str> = s.rsplit(')').next().unwrap().split_whitespace().collect();
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let d = nullspace::data::npz::read_npz(std::path::Path::new(&a[1])).unwrap();
    let s: f64 = a[2].parse().unwrap();
    let mw: f64 = a[3].parse().unwrap();
    let k0: Option<usize> = a.get(4).map(|v| v.parse().unwrap());
    for dd in 0..d.p {
        let v: Vec<f64> = (0..d.len()).map(|i| d.x[i * d.p + dd]).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        let mx = v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        print!("[{dd}: sd {sd:.3} max {mx:.2}] ");
    }
    let pin: Vec<f64> = (0..d.len()).map(|i| d.pi(i).unwrap().iter().map(|v| v * v).sum::<f64>().sqrt()).collect();
    println!("\n|pi| mean {} max {}", pin.iter().sum::<f64>() / pin.len() as f64, pin.iter().fold(0.0f64, |a, &b| a.max(b)));
    if std::env::var("STATS").is_ok() {
        let mut wild = std::collections::BTreeMap::new();
        for i in 0..d.len() {
            let m = d.x(i)[..7].iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let e = wild.entry((d.labels.constraint[i], d.labels.pose[i])).or_insert((0.0f64, 0usize, 0.0f64));
            e.0 = e.0.max(m);
            if d.labels.step[i] == 0 { e.2 = m; }
            e.1 += 1;
        }
        let bad: Vec<_> = wild.iter().filter(|(_, v)| v.0 > 3.2).collect();
        println!("{} of {} rollouts exceed |q| > 3.2 rad; e.g. {:?}", bad.len(), wild.len(), &bad[..bad.len().min(8)]);
        return;
    }
    let t = Instant::now();
    let f = FieldOptions { scale: s, initial_centres: k0, ..Default::default() }.fit(&d.x, d.p).unwrap();
    println!("fields {} var {} in {:.2}s cpu-total {:.2}", f.len(), f.var, t.elapsed().as_secs_f64(), cpu());
    let t = Instant::now();
    let sw = f.sparse_weights(&d.x, mw);
    let pairs: usize = sw.iter().map(|l| l.len()).sum();
    println!("pairs {} ({:.1}/sample) in {:.2}s cpu-total {:.2}", pairs, pairs as f64 / d.len() as f64, t.elapsed().as_secs_f64(), cpu());
    let proj: Vec<_> = (0..d.len()).map(|i| d.projection(i).unwrap()).collect();
    let t = Instant::now();
    let solver = if std::env::var("PINV").is_ok() { Solver::Pinv { rtol: 1e-8 } } else { Solver::Ridge { lambda: 1e-8 } };
    let pol = PolicyLearner::new(Method::Lwcp).fields(f.clone()).min_weight(mw).solver(solver).fit(&d, Some(&proj)).unwrap();
    println!("fit in {:.2}s cpu-total {:.2}", t.elapsed().as_secs_f64(), cpu());
    let t = Instant::now();
    let ph = pol.predict_all(&d.x[..9 * 5000]).unwrap();
    println!("predict 5000 in {:.2}s cpu-total {:.2}", t.elapsed().as_secs_f64(), cpu());
    let sub = d.subset(&(0..5000).collect::<Vec<_>>());
    println!("{:?}", nullspace::metrics::policy::PolicyErrors::evaluate(&sub, &ph).unwrap());
}
