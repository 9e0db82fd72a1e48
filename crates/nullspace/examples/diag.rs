use nullspace::experiments::tables::*;
use nullspace::policy::*;
use nullspace::metrics::policy::PolicyErrors;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let table = Table::parse(&a[1]).unwrap();
    let scale: f64 = a[2].parse().unwrap();
    let solver = if let Some(r) = a[3].strip_prefix('p') { Solver::Pinv { rtol: r.parse().unwrap() } } else { Solver::Ridge { lambda: a[3].parse().unwrap() } };
    let trials: usize = a[4].parse().unwrap();
    let dim: Option<usize> = a.get(5).and_then(|v| v.parse().ok());
    for t in 0..trials {
        let tseed = trial_seed(1, t);
        let opts = nullspace::sim::recipe::RecipeOptions { seed: tseed, ..Default::default() };
        let data = nullspace::sim::recipe::simulate(table.recipe(), &opts).unwrap();
        let split = random_split(&data, table.test_poses(), tseed).unwrap();
        let (train, test) = (data.subset(&split.train), data.subset(&split.test));
        let fields = FieldOptions { scale, seed: tseed, ..Default::default() }.fit(&train.x, train.p).unwrap();
        let truen: Vec<_> = (0..train.len()).map(|i| train.projection(i).unwrap()).collect();
        let model = nullspace::constraint::ClosedForm::new(nullspace::constraint::ConstraintOptions::default().dim(dim)).fit(&train).unwrap();
        let learnt = model.projections(&train).unwrap();
        let dn: f64 = truen.iter().zip(&learnt).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        let dims: Vec<usize> = model.groups.iter().map(|g| g.dim).collect();
        let mut line = format!("trial {t}: models {} dims {dims:?} max|N-Ñ| {dn:.2e} ", fields.len());
        for (name, m, proj) in [("lwcc", Method::Lwcc, None), ("lwcp-true", Method::Lwcp, Some(&truen)), ("lwcp", Method::Lwcp, Some(&learnt))] {
            let pol = PolicyLearner::new(m).fields(fields.clone()).solver(solver).fit(&train, proj.map(|v| v.as_slice())).unwrap();
            let e = PolicyErrors::evaluate(&test, &pol.predict_all(&test.x).unwrap()).unwrap();
            let etr = PolicyErrors::evaluate(&train, &pol.predict_all(&train.x).unwrap()).unwrap();
            let sane: Vec<usize> = (0..test.len()).filter(|&i| test.x(i)[..7].iter().all(|v| v.abs() < 3.2)).collect();
            let ts = test.subset(&sane);
            let es = PolicyErrors::evaluate(&ts, &pol.predict_all(&ts.x).unwrap()).unwrap();
            line += &format!("| {name} test ncpe {:.3e} ncce {:.3e} train ncpe {:.3e} sane({}) ncpe {:.3e} ", e.ncpe.unwrap(), e.ncce.unwrap(), etr.ncpe.unwrap(), sane.len(), es.ncpe.unwrap());
        }
        println!("{line}");
    }
}
