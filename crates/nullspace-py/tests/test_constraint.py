"""ConstraintLearner: the CLI's models, exact on noise-free data, projections that are projections."""

import json

import numpy as np
import pytest

import nullspace as ns


def test_fit_equals_learn_constraint(cli, tmp_path, t32, t32_file):
    c = ns.ConstraintLearner("axes").fit(t32["X"], t32["U"], groups=t32["constraint"])
    c.save(tmp_path / "py.json")
    cli("learn-constraint", t32_file, "--phi", "axes", "--out", tmp_path / "cli.json")
    model = json.loads((tmp_path / "cli.json").read_text())
    assert json.loads((tmp_path / "py.json").read_text()) == model
    assert c.groups_ == list(range(8))
    assert c.dims_ == {g["constraint"]: g["dim"] for g in model["groups"]}
    assert all(len(v) == 9 and np.all(np.diff(v) >= 0) for v in c.spectrum_.values())


@pytest.mark.parametrize("features,dim", [("identity", 2), ("rbf:3", 1), (None, None)])
def test_other_features_equal_the_cli(cli, tmp_path, t32, t32_file, features, dim):
    c = ns.ConstraintLearner(features, dim=dim, seed=3)
    # features None: Phi_A from the data when given (the CLI's default for a file holding it)
    c.fit(t32["X"], t32["U"], groups=t32["constraint"], Phi_A=t32["Phi_A"])
    c.save(tmp_path / "py.json")
    args = ["learn-constraint", t32_file, "--seed", 3, "--out", tmp_path / "cli.json"]
    args += ["--phi", features] if features else []
    args += ["--dim", dim] if dim else []
    cli(*args)
    assert json.loads((tmp_path / "py.json").read_text()) == json.loads((tmp_path / "cli.json").read_text())


def test_projection_is_exact_on_noise_free_data(t32):
    X, U, g = t32["X"], t32["U"], t32["constraint"]
    c = ns.ConstraintLearner("axes", dim=3).fit(X, U, groups=g)
    n_hat = c.projection(X, group=g)
    assert n_hat.shape == (len(X), 7, 7)
    # a projection: symmetric and idempotent
    np.testing.assert_allclose(n_hat, np.transpose(n_hat, (0, 2, 1)), atol=1e-12)
    np.testing.assert_allclose(n_hat @ n_hat, n_hat, atol=1e-10)
    # the exact estimator recovers the true N from u = Nπ alone
    np.testing.assert_allclose(n_hat, t32["N"], atol=1e-6)
    assert c.error(X, U, groups=g, Pi=t32["Pi"]) < 1e-20 and c.score(X, U, groups=g, Pi=t32["Pi"]) > -1e-20
    # one label for all states
    np.testing.assert_array_equal(c.projection(X[g == 2], group=2), n_hat[g == 2])


def test_saved_model_loads_back_and_in_the_cli(cli, tmp_path, t32, t32_file):
    c = ns.ConstraintLearner("axes").fit(t32["X"], t32["U"], groups=t32["constraint"])
    c.save(tmp_path / "c.json")
    back = ns.ConstraintLearner.load(tmp_path / "c.json")
    g = t32["constraint"]
    np.testing.assert_array_equal(back.projection(t32["X"], group=g), c.projection(t32["X"], group=g))
    out = cli("learn-policy", t32_file, "--method", "lwcp", "--constraint-model", tmp_path / "c.json",
              "--scale", 25, "--out", tmp_path / "p.json")
    assert "local models" in out


def test_forced_action_equals_the_cli(cli, tmp_path):
    d = ns.simulate("table-3.3", seed=2, poses=2, steps=40)
    f = tmp_path / "d.npz"
    ns.save(f, d)
    c = ns.ConstraintLearner("axes", method="forced", task_features="fk")
    c.fit(d["X"], d["U"], groups=d["constraint"], U_full=d["U_full"])
    c.save(tmp_path / "py.json")
    cli("learn-constraint", f, "--method", "forced", "--task-features", "fk", "--phi", "axes",
        "--out", tmp_path / "cli.json")
    assert json.loads((tmp_path / "py.json").read_text()) == json.loads((tmp_path / "cli.json").read_text())
    assert set(c.dims_.values()) == {3}
