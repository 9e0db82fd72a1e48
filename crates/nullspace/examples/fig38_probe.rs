//! Probe: fig-3.8's split at one noise level; every candidate's CV score (LWCP) beside its
//! held-out NCPE, and the NCPE the choice of several selection rules gets.
//! `fig38_probe SEED TRIALS LEVEL`; `EXTRA` adds specs (`;`-separated); `VERBOSE` prints tables.
use nalgebra::DVector;
use nullspace::data::split::hold_out;
use nullspace::experiments::tables::{learnt_projections, whole_variance, CONSTRAINT_DIM};
use nullspace::experiments::trial_seed;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::linear::{ridge_solve_free, scatter, GroupScatter, LinearModel, ZERO_ACTION};
use nullspace::policy::select::{build_family, family, select_built, RIDGES};
use nullspace::policy::{Method, ParametricPolicy, ParametricSpec, Policy};
use nullspace::sim::recipe::{Recipe, RecipeOptions};
use nullspace::sim::{Noise, NoiseKind};

fn sum(cells: &[GroupScatter], pick: impl Fn(usize) -> bool) -> GroupScatter {
    let d = cells[0].g.len();
    let mut t = GroupScatter { label: -1, h: nalgebra::DMatrix::zeros(d, d), g: DVector::zeros(d), c: 0.0 };
    for (i, c) in cells.iter().enumerate() {
        if pick(i) {
            t.h += &c.h;
            t.g += &c.g;
            t.c += c.c;
        }
    }
    t
}

fn choose(scores: &[(f64, usize, f64)], tie: f64) -> usize {
    let best = scores.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
    (0..scores.len())
        .filter(|&i| scores[i].0 <= best * (1.0 + tie))
        .min_by(|&a, &b| scores[a].1.cmp(&scores[b].1).then(scores[b].2.total_cmp(&scores[a].2)))
        .unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map_or(1, |s| s.parse().unwrap());
    let trials: usize = args.get(2).map_or(3, |s| s.parse().unwrap());
    let level: f64 = args.get(3).map_or(0.2, |s| s.parse().unwrap());
    let verbose = std::env::var("VERBOSE").is_ok();
    let rules = ["group tie2%", "group argmin", "group tie(TIE2)", "cell argmin", "oracle"];
    let mut got = vec![Vec::new(); rules.len()];
    for t in 0..trials {
        let ts = trial_seed(seed, t);
        let opts = RecipeOptions { seed: ts, noise: Noise::new(level, NoiseKind::Policy), ..Default::default() };
        let plan = Recipe::Fig38.plan(&opts).unwrap();
        let data = plan.run(&|_| {}).unwrap();
        let last = |v: &[i64]| v.iter().copied().max().unwrap_or(0);
        let (c, p, tr) = (last(&data.labels.constraint), last(&data.labels.pose), last(&data.labels.trajectory));
        let split = hold_out(&data.labels, &[c], Some(&[p]), Some(&[tr])).unwrap();
        let (train, test) = (data.subset(&split.train), data.subset(&split.test));
        let (proj, _) = learnt_projections(&train, Some(CONSTRAINT_DIM)).unwrap();
        let var_all = whole_variance(&data);
        let var_test = nullspace::metrics::policy_variance(test.pi.as_ref().unwrap(), test.q);
        let mut fam = family(&train, &plan.robot);
        for s in std::env::var("EXTRA").unwrap_or_default().split(';').filter(|s| !s.is_empty()) {
            fam.push(s.parse::<ParametricSpec>().unwrap());
        }
        let models = build_family(&train, &plan.robot, &fam, ts).unwrap();
        let sel = select_built(&train, Some(&proj), Method::Lwcp, &fam, &models).unwrap();
        let _ = &sel;
        // cells (constraint group g, pose block b), b = rank of the pose mod G
        let groups: Vec<i64> = train.groups().keys().copied().collect();
        let g = groups.len();
        let mut poses: Vec<i64> = train.labels.pose.clone();
        poses.sort_unstable();
        poses.dedup();
        let mut cell_data = train.clone();
        cell_data.labels.constraint = (0..train.len())
            .map(|i| {
                let gi = groups.iter().position(|&x| x == train.labels.constraint[i]).unwrap();
                let pb = poses.iter().position(|&x| x == train.labels.pose[i]).unwrap() % g;
                (gi * g + pb) as i64
            })
            .collect();
        let ridges: Vec<f64> = std::env::var("RIDGE_LIST")
            .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
            .unwrap_or_else(|_| RIDGES.to_vec());
        let mut rows = Vec::new(); // (group score, params, ridge, cell score, test ncpe)
        let mut names = Vec::new();
        for (k, model) in models.iter().enumerate() {
            let cells = scatter(model, Method::Lwcp, &cell_data, Some(&proj), ZERO_ACTION).unwrap();
            let grp = scatter(model, Method::Lwcp, &train, Some(&proj), ZERO_ACTION).unwrap();
            let labels: Vec<usize> = cells.iter().map(|c| c.label as usize).collect();
            for &ridge in ridges.iter() {
                let s0 = &sel.table[k * RIDGES.len()];
                let (mut gr, mut gb) = (0.0, 0.0);
                for (i, held) in grp.iter().enumerate() {
                    let tr = sum(&grp, |j| j != i);
                    gr += held.residual(&ridge_solve_free(&tr.h, &tr.g, ridge, &model.unpenalised()));
                    gb += held.c;
                }
                let s = nullspace::policy::select::Scored {
                    spec: s0.spec.clone(),
                    ridge,
                    parameters: s0.parameters,
                    score: gr / gb,
                };
                names.push(s.spec.to_string());
                let (mut res, mut base) = (0.0, 0.0);
                for (i, held) in cells.iter().enumerate() {
                    let (hg, hb) = (labels[i] / g, labels[i] % g);
                    let tr = sum(&cells, |j| labels[j] / g != hg && labels[j] % g != hb);
                    let th = ridge_solve_free(&tr.h, &tr.g, ridge, &model.unpenalised());
                    res += held.residual(&th);
                    base += held.c;
                }
                let pol = ParametricPolicy::fit(model.clone(), Method::Lwcp, ridge, &train, Some(&proj)).unwrap();
                let pred = Policy::Parametric(pol).predict_all(&test.x).unwrap();
                let ncpe = PolicyErrors::evaluate(&test, &pred).unwrap().ncpe.unwrap();
                rows.push((s.score, s.parameters, ridge, res / base, ncpe));
                if verbose {
                    println!(
                        "{:42} ridge {ridge:.0e} D {:4} group {:.5e} cell {:.5e} test NCPE {ncpe:.4e} all {:.4e}",
                        s.spec.to_string(),
                        s.parameters,
                        s.score,
                        res / base,
                        ncpe * var_test / var_all
                    );
                }
            }
        }
        let gs: Vec<(f64, usize, f64)> = rows.iter().map(|r| (r.0, r.1, r.2)).collect();
        let cs: Vec<(f64, usize, f64)> = rows.iter().map(|r| (r.3, r.1, r.2)).collect();
        let tie: f64 = std::env::var("TIE2").map_or(0.005, |v| v.parse().unwrap());
        let picks = [choose(&gs, 0.02), choose(&gs, 0.0), choose(&gs, tie), choose(&cs, 0.0)];
        let oracle = rows.iter().map(|r| r.4).fold(f64::INFINITY, f64::min);
        let mut line = format!("trial {t}:");
        for (r, &i) in picks.iter().enumerate() {
            got[r].push(rows[i].4);
            let name = &names[i];
            line += &format!(" [{}: {name} {:.0e} {:.3e}]", rules[r], rows[i].2, rows[i].4);
        }
        got[4].push(oracle);
        // joints whose test values leave the training range, and by how much (rad)
        let outside: Vec<String> = (0..train.q)
            .filter_map(|j| {
                let col = |d: &nullspace::Dataset| d.x.chunks(d.p).map(|x| x[j]).collect::<Vec<f64>>();
                let (tr, te) = (col(&train), col(&test));
                let lo = tr.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = tr.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let out = te.iter().map(|&v| (lo - v).max(v - hi)).fold(0.0, f64::max);
                (out > 0.0).then(|| format!("j{}+{out:.2}", j + 1))
            })
            .collect();
        println!(
            "{line} [oracle {oracle:.3e}] var test {var_test:.3} all {var_all:.3} outside [{}]",
            outside.join(" ")
        );
    }
    for (r, v) in rules.iter().zip(&got) {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        println!("{r:14}: mean test NCPE {m:.4e}");
    }
}
