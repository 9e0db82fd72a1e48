//! Diagnosis of Table 3.3: how LWCC and LWCP score on held-out samples under three splits of the
//! same data: the split of docs/methods.md §5 (test poses and test surface both unseen), poses unseen but the surface
//! seen (other poses under it are trained on), and the surface unseen but the poses seen.
//! Also prints how much of LWCP's unconstrained error lies in the test constraint's null space.
//!
//! `cargo run --release -p nullspace --example split_diagnosis -- [TRIALS] [ridge:L|pinv:R] [spec]`
//! (`spec`: the split of docs/methods.md §5 only; environment `TAILS=1`: also how the NCPE sum is spread over the
//! test samples). Each trial draws its own test surface and poses, not `reproduce`'s.
use nullspace::data::Dataset;
use nullspace::experiments::tables::{learnt_projections, Table, CONSTRAINT_DIM, EXPERIMENT_SOLVER};
use nullspace::experiments::trial_seed;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::{FieldOptions, Method, PolicyLearner, Solver};
use nullspace::sim::recipe::RecipeOptions;
use rand::seq::index::sample;

fn main() -> nullspace::error::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let trials: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(3);
    let solver = match args.get(2).map(|s| s.as_str()) {
        Some(s) if s.starts_with("pinv:") => Solver::Pinv { rtol: s[5..].parse().unwrap() },
        Some(s) if s.starts_with("ridge:") => Solver::Ridge { lambda: s[6..].parse().unwrap() },
        _ => EXPERIMENT_SOLVER,
    };
    let only_spec = args.get(3).is_some_and(|s| s == "spec");
    let table = Table::T33;
    for t in 0..trials {
        let seed = trial_seed(1, t);
        let data = table.recipe().plan(&RecipeOptions { seed, ..Default::default() })?.run(&|_| {})?;
        let mut rng = nullspace::rng::stream(seed, &[0xd1a9]);
        let c = sample(&mut rng, 8, 1).index(0) as i64;
        let poses: Vec<i64> = sample(&mut rng, 50, 5).into_iter().map(|i| i as i64).collect();
        let l = &data.labels;
        let test: Vec<usize> =
            (0..data.len()).filter(|&i| l.constraint[i] == c && poses.contains(&l.pose[i])).collect();
        let splits: [(&str, Vec<usize>); 3] = [
            (
                "spec (pose+surface unseen)",
                (0..data.len()).filter(|&i| l.constraint[i] != c && !poses.contains(&l.pose[i])).collect(),
            ),
            ("surface seen, poses unseen", (0..data.len()).filter(|&i| !poses.contains(&l.pose[i])).collect()),
            ("poses seen, surface unseen", (0..data.len()).filter(|&i| l.constraint[i] != c).collect()),
        ];
        let test_d = data.subset(&test);
        for (name, train_idx) in splits.iter().take(if only_spec { 1 } else { 3 }) {
            let train = data.subset(train_idx);
            let fields = FieldOptions { scale: table.scale(), seed, ..Default::default() }.fit(&train.x, train.p)?;
            let cov = fields.covered_fraction(&test_d.x, 0.7);
            let (proj, _) = learnt_projections(&train, Some(CONSTRAINT_DIM))?;
            let mut line = format!(
                "trial {t} {name:<28} train {:>5} models {:>4} coverage {:>5.1}%",
                train.len(),
                fields.len(),
                100.0 * cov
            );
            for m in [Method::Lwcc, Method::Lwcp] {
                let p = PolicyLearner::new(m)
                    .fields(fields.clone())
                    .solver(solver)
                    .fit(&train, if m == Method::Lwcp { Some(&proj) } else { None })?;
                let pred = p.predict_all(&test_d.x)?;
                let e = PolicyErrors::evaluate(&test_d, &pred)?;
                let frac = null_fraction(&test_d, &pred);
                if std::env::var("TAILS").is_ok() {
                    print_tails(&test_d, &pred, m.name());
                }
                line += &format!(
                    " | {} NUPE {:.3} NCPE {:.4} NCCE {:.4} null-frac {:.3}",
                    m.name(),
                    e.nupe.unwrap(),
                    e.ncpe.unwrap(),
                    e.ncce.unwrap(),
                    frac
                );
            }
            println!("{line}");
        }
    }
    Ok(())
}

/// Σ‖N e‖² / Σ‖e‖², e = π − π̃, with the test samples' true N.
fn null_fraction(d: &Dataset, pred: &[f64]) -> f64 {
    let q = d.q;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..d.len() {
        let e = nalgebra::DVector::from_iterator(q, (0..q).map(|k| d.pi(i).unwrap()[k] - pred[i * q + k]));
        let ne = d.projection(i).unwrap() * &e;
        num += ne.norm_squared();
        den += e.norm_squared();
    }
    num / den
}

/// The share of the NCPE sum carried by the worst 1 %, 5 % and 20 % of the samples, and by the
/// samples with the largest ‖Nπ‖.
fn print_tails(d: &Dataset, pred: &[f64], name: &str) {
    let q = d.q;
    let mut e: Vec<(f64, f64)> = (0..d.len())
        .map(|i| {
            let n = d.projection(i).unwrap();
            let pi = nalgebra::DVector::from_column_slice(d.pi(i).unwrap());
            let ph = nalgebra::DVector::from_column_slice(&pred[i * q..(i + 1) * q]);
            ((&n * (&pi - &ph)).norm_squared(), (&n * &pi).norm())
        })
        .collect();
    let total: f64 = e.iter().map(|v| v.0).sum();
    e.sort_by(|a, b| b.0.total_cmp(&a.0));
    let share = |f: f64| e.iter().take(((d.len() as f64) * f).ceil() as usize).map(|v| v.0).sum::<f64>() / total;
    let mut by_norm = e.clone();
    by_norm.sort_by(|a, b| b.1.total_cmp(&a.1));
    let norm_share = by_norm.iter().take(d.len() / 20).map(|v| v.0).sum::<f64>() / total;
    let mut norms: Vec<f64> = e.iter().map(|v| v.1).collect();
    norms.sort_by(f64::total_cmp);
    println!(
        "    {name}: worst 1 % of samples carry {:.0} % of the NCPE sum, worst 5 % {:.0} %, worst 20 % {:.0} %; the 5 % with the largest ‖Nπ‖ carry {:.0} %; ‖Nπ‖ median {:.2}, 95th pct {:.2}, max {:.1}",
        100.0 * share(0.01),
        100.0 * share(0.05),
        100.0 * share(0.2),
        100.0 * norm_share,
        norms[norms.len() / 2],
        norms[norms.len() * 95 / 100],
        norms[norms.len() - 1]
    );
}
