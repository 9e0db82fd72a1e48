//! Probe: model selection on a table's data (trial 0..n), held-out errors of the choice.
use nullspace::experiments::tables::{learnt_projections, random_split, Table, CONSTRAINT_DIM};
use nullspace::experiments::trial_seed;
use nullspace::metrics::policy::PolicyErrors;
use nullspace::policy::select::{family, select};
use nullspace::policy::Method;
use nullspace::robot::Robot;
use nullspace::sim::recipe::RecipeOptions;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let fig = args[1] == "fig-3.8";
    let table = if fig { Table::T32 } else { Table::parse(&args[1]).unwrap() };
    let trials: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1);
    let method = Method::parse(args.get(3).map(|s| s.as_str()).unwrap_or("lwcp")).unwrap();
    let robot = Robot::lwr3();
    for t in 0..trials {
        let seed = trial_seed(1, t);
        let recipe = if fig { nullspace::sim::recipe::Recipe::Fig38 } else { table.recipe() };
        let data = recipe.plan(&RecipeOptions { seed, ..Default::default() }).unwrap().run(&|_| {}).unwrap();
        let split = random_split(&data, if fig { Some(1) } else { table.test_poses() }, seed).unwrap();
        let (train, test) = (data.subset(&split.train), data.subset(&split.test));
        let (mut proj, _) = learnt_projections(&train, Some(CONSTRAINT_DIM)).unwrap();
        if std::env::var("TRUE_N").is_ok() {
            proj = (0..train.len()).map(|i| train.projection(i).unwrap()).collect();
        }
        {
            // oracle residual of the true π under the learnt Ñ, per group
            let q = train.q;
            for (g, idx) in train.groups() {
                let (mut r, mut c) = (0.0, 0.0);
                for &i in &idx {
                    let u = nalgebra::DVector::from_column_slice(&train.u[i * q..(i + 1) * q]);
                    let pi = nalgebra::DVector::from_column_slice(&train.pi.as_ref().unwrap()[i * q..(i + 1) * q]);
                    r += (&u - &proj[i] * &pi).norm_squared();
                    c += u.norm_squared();
                }
                eprintln!("group {g}: oracle residual ratio {:.3e}", r / c);
            }
        }
        let fam = if std::env::var("NOSEL").is_ok() { vec![] } else { family(&train, &robot) };
        let t0 = Instant::now();
        if fam.is_empty() {
            for spec in std::env::var("SPEC").unwrap_or_default().split(';').filter(|s| !s.is_empty()) {
                let sp: nullspace::policy::ParametricSpec = spec.parse().unwrap();
                for ridge in [1e-8, 1e-4] {
                    let m = sp.build(&train, &robot, seed).unwrap();
                    let pol = nullspace::policy::ParametricPolicy::fit(
                        m,
                        method,
                        ridge,
                        &train,
                        (method == Method::Lwcp).then_some(&proj[..]),
                    )
                    .unwrap();
                    let pol = nullspace::policy::Policy::Parametric(pol);
                    let a = PolicyErrors::evaluate(&train, &pol.predict_all(&train.x).unwrap()).unwrap();
                    let b = PolicyErrors::evaluate(&test, &pol.predict_all(&test.x).unwrap()).unwrap();
                    println!(
                        "{spec} ridge {ridge:.0e}: train NCPE {:.3e} NUPE {:.3e} | test NCPE {:.3e} NUPE {:.3e}",
                        a.ncpe.unwrap(),
                        a.nupe.unwrap(),
                        b.ncpe.unwrap(),
                        b.nupe.unwrap()
                    );
                }
            }
            continue;
        }
        let s = select(&train, (method == Method::Lwcp).then_some(&proj[..]), method, &robot, &fam, seed).unwrap();
        let secs = t0.elapsed().as_secs_f64();
        if t == 0 {
            for (i, c) in s.table.iter().enumerate() {
                println!(
                    "{}{:45} ridge {:.0e} D {:4} score {:.4e}",
                    if i == s.chosen { "*" } else { " " },
                    c.spec.to_string(),
                    c.ridge,
                    c.parameters,
                    c.score
                );
            }
        }
        let pred = nullspace::policy::Policy::Parametric(s.policy.clone()).predict_all(&test.x).unwrap();
        let e = PolicyErrors::evaluate(&test, &pred).unwrap();
        let pt = nullspace::policy::Policy::Parametric(s.policy.clone()).predict_all(&train.x).unwrap();
        let et = PolicyErrors::evaluate(&train, &pt).unwrap();
        println!("train NUPE {:.3e} NCPE {:.3e}", et.nupe.unwrap(), et.ncpe.unwrap());
        for spec in std::env::var("SPEC").unwrap_or_default().split(';').filter(|s| !s.is_empty()) {
            let sp: nullspace::policy::ParametricSpec = spec.parse().unwrap();
            for ridge in [1e-8, 1e-4] {
                let m = sp.build(&train, &robot, seed).unwrap();
                let pol = nullspace::policy::ParametricPolicy::fit(
                    m,
                    method,
                    ridge,
                    &train,
                    (method == Method::Lwcp).then_some(&proj[..]),
                )
                .unwrap();
                let pol = nullspace::policy::Policy::Parametric(pol);
                let a = PolicyErrors::evaluate(&train, &pol.predict_all(&train.x).unwrap()).unwrap();
                let b = PolicyErrors::evaluate(&test, &pol.predict_all(&test.x).unwrap()).unwrap();
                println!(
                    "{spec} ridge {ridge:.0e}: train NCPE {:.3e} NUPE {:.3e} | test NCPE {:.3e} NUPE {:.3e}",
                    a.ncpe.unwrap(),
                    a.nupe.unwrap(),
                    b.ncpe.unwrap(),
                    b.nupe.unwrap()
                );
            }
        }
        println!(
            "trial {t}: train {} test {} select {secs:.1}s chosen {} ridge {:.0e}: NUPE {:.3e} NCPE {:.3e} NCCE {:.3e}",
            train.len(),
            test.len(),
            s.table[s.chosen].spec,
            s.table[s.chosen].ridge,
            e.nupe.unwrap(),
            e.ncpe.unwrap(),
            e.ncce.unwrap()
        );
    }
}
