"""PolicyLearner: the CLI's policies and predictions bit for bit, its errors, its file."""

import json

import numpy as np
import pytest

import nullspace as ns


@pytest.fixture(scope="module")
def constraint(tmp_path_factory, t32):
    c = ns.ConstraintLearner("axes").fit(t32["X"], t32["U"], groups=t32["constraint"])
    path = tmp_path_factory.mktemp("c") / "c.json"
    c.save(path)
    return c, path


def read_npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_lwcp_equals_learn_policy_predict_evaluate(cli, tmp_path, t32, t32_file, constraint):
    c, cpath = constraint
    p = ns.PolicyLearner("lwcp", scale=25).fit(t32["X"], t32["U"], constraint_model=c, groups=t32["constraint"])
    p.save(tmp_path / "py.json")
    cli("learn-policy", t32_file, "--method", "lwcp", "--constraint-model", cpath, "--scale", 25,
        "--out", tmp_path / "cli.json")
    assert (tmp_path / "py.json").read_text() == (tmp_path / "cli.json").read_text()
    # a constraint model given as its file: the same policy
    q = ns.PolicyLearner("lwcp", scale=25).fit(t32["X"], t32["U"], constraint_model=cpath, groups=t32["constraint"])
    np.testing.assert_array_equal(q.predict(t32["X"]), p.predict(t32["X"]))
    cli("predict", tmp_path / "cli.json", t32_file, "--out", tmp_path / "pred.npz")
    np.testing.assert_array_equal(p.predict(t32["X"]), read_npz(tmp_path / "pred.npz")["Pi_hat"])
    cli("evaluate", tmp_path / "cli.json", t32_file, "--json", tmp_path / "e.json")
    e = json.loads((tmp_path / "e.json").read_text())
    d = t32
    assert p.error(d["X"], d["U"], Pi=d["Pi"], N=d["N"]) == e["ncpe"] == -p.score(d["X"], d["U"], Pi=d["Pi"], N=d["N"])
    assert p.error(d["X"], d["U"], Pi=d["Pi"]) == e["ncce"]
    assert p.error(d["X"], d["U"]) == e["cce"]
    assert p.n_models_ == len(p.centres_) and p.var_ > 0


@pytest.mark.parametrize("objective,extra,pyargs", [
    ("lwcc", [], {}),
    ("dpl", ["--ridge", "1e-2"], {"ridge": 1e-2}),
    ("lwcc", ["--normalised-weights", "--initial-centres", "20", "--seed", "4"],
     {"normalised_weights": True, "initial_centres": 20, "seed": 4}),
])
def test_other_objectives_equal_the_cli(cli, tmp_path, t32, t32_file, objective, extra, pyargs):
    p = ns.PolicyLearner(objective, scale=9, **pyargs).fit(t32["X"], t32["U"])
    p.save(tmp_path / "py.json")
    cli("learn-policy", t32_file, "--method", objective, "--scale", 9, *extra, "--out", tmp_path / "cli.json")
    assert (tmp_path / "py.json").read_text() == (tmp_path / "cli.json").read_text()


def test_true_projections_and_given_centres_equal_the_cli(cli, tmp_path, t32, t32_file):
    p = ns.PolicyLearner("lwcp", scale=25).fit(t32["X"], t32["U"], projections=t32["N"])
    p.save(tmp_path / "py.json")
    cli("learn-policy", t32_file, "--method", "lwcp", "--true-n", "--scale", 25, "--out", tmp_path / "cli.json")
    assert (tmp_path / "py.json").read_text() == (tmp_path / "cli.json").read_text()
    centres = p.centres_[:30]
    (tmp_path / "c.csv").write_text("".join(",".join(repr(float(v)) for v in row) + "\n" for row in centres))
    g = ns.PolicyLearner("lwcp", centres=centres, var=p.var_).fit(t32["X"], t32["U"], projections=t32["N"])
    g.save(tmp_path / "pyc.json")
    cli("learn-policy", t32_file, "--method", "lwcp", "--true-n", "--centres", tmp_path / "c.csv",
        "--var", repr(p.var_), "--out", tmp_path / "clic.json")
    assert (tmp_path / "pyc.json").read_text() == (tmp_path / "clic.json").read_text()
    assert g.n_models_ == 30


def test_known_answer_recovered():
    """A linear policy under random 1-D constraints: LWCP with the true N recovers it."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (400, 2))
    pi = x @ np.array([[-1.0, 0.2], [0.5, -0.8]]) + np.array([0.3, 0.0])
    a = rng.normal(size=(400, 1, 2))
    a /= np.linalg.norm(a, axis=2, keepdims=True)
    n = np.eye(2) - np.transpose(a, (0, 2, 1)) @ a
    u = np.einsum("nij,nj->ni", n, pi)
    p = ns.PolicyLearner("lwcp", scale=1).fit(x, u, projections=n)
    np.testing.assert_allclose(p.predict(x), pi, atol=1e-6)
    assert p.error(x, u, Pi=pi, N=n) < 1e-10


def test_saved_policy_loads_back_and_one_state_predicts(tmp_path, t32):
    p = ns.PolicyLearner("lwcc", scale=9).fit(t32["X"], t32["U"])
    p.save(tmp_path / "p.json")
    back = ns.PolicyLearner.load(tmp_path / "p.json")
    np.testing.assert_array_equal(back.predict(t32["X"]), p.predict(t32["X"]))
    one = p.predict(t32["X"][5])
    assert one.shape == (7,)
    np.testing.assert_allclose(one, p.predict(t32["X"][5:6])[0], rtol=1e-12, atol=1e-15)


def test_float32_and_fortran_order_are_accepted(t32):
    p = ns.PolicyLearner("lwcc", scale=9).fit(t32["X"], t32["U"])
    x = t32["X"][:50]
    ref = p.predict(x)
    np.testing.assert_array_equal(p.predict(np.asfortranarray(x)), ref)
    np.testing.assert_array_equal(p.predict(x.astype(np.float32)), p.predict(x.astype(np.float32).astype(np.float64)))
    f = ns.PolicyLearner("lwcc", scale=9).fit(np.asfortranarray(t32["X"]), np.asfortranarray(t32["U"]))
    np.testing.assert_array_equal(f.predict(x), ref)


def test_global_rbf_on_given_centres_is_the_least_squares_fit(cli, tmp_path):
    """model="rbf:K" with centres and var: the RBFs on those centres, the policy numpy's least
    squares of U on the normalised features gives (DPL), and the CLI's file byte for byte."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (300, 2))
    U = np.stack([np.sin(2 * X[:, 0]) + X[:, 1], np.cos(X[:, 0] * X[:, 1])], 1)
    g = np.linspace(-1, 1, 4)
    C = np.array([[a, b] for a in g for b in g])
    var = 0.3
    p = ns.PolicyLearner("dpl", model="rbf:16", centres=C, var=var, ridge=1e-12).fit(X, U)

    def design(x):
        d2 = ((x[:, None, :] - C[None]) ** 2).sum(-1)
        phi = np.exp(-(d2 - d2.min(1, keepdims=True)) / (2 * var))
        return np.hstack([phi / phi.sum(1, keepdims=True), np.ones((len(x), 1))])

    W, *_ = np.linalg.lstsq(design(X), U, rcond=None)
    Xt = rng.uniform(-1, 1, (50, 2))
    np.testing.assert_allclose(p.predict(Xt), design(Xt) @ W, rtol=0, atol=1e-6)
    p.save(tmp_path / "py.json")
    np.savez(tmp_path / "d.npz", X=X, U=U)
    np.savetxt(tmp_path / "c.csv", C, delimiter=",")
    cli("learn-policy", tmp_path / "d.npz", "--method", "dpl", "--model", "rbf:16", "--centres", tmp_path / "c.csv",
        "--var", var, "--ridge", 1e-12, "--out", tmp_path / "cli.json")
    assert (tmp_path / "py.json").read_text() == (tmp_path / "cli.json").read_text()
    with pytest.raises(ValueError, match="rbf:16"):
        ns.PolicyLearner("dpl", model="rbf:9", centres=C, var=var).fit(X, U)


def test_local_models_by_default_reproduce_an_exact_policy():
    """model="local" with neither scale nor rtol: the width and the cut-off chosen by
    cross-validation reproduce a linear policy the data determine exactly (one state direction a
    thousand times narrower than the other), where the thesis' cut-off 1e-3 given does not."""
    t = np.arange(200.0)
    X = np.stack([np.sin(0.37 * t), 1e-3 * np.cos(1.3 * t + 0.4)], 1)
    U = np.stack([X[:, 0] + X[:, 1] + 0.5, -2 * X[:, 0] + X[:, 1] + 0.25], 1)
    p = ns.PolicyLearner("dpl", model="local").fit(X, U)
    assert np.abs(p.predict(X) - U).max() < 1e-9
    chosen = [s for s in p.selection_ if s["chosen"]]
    assert len(chosen) == 1 and chosen[0]["regulariser"] == "rtol 1e-12", p.selection_
    thesis = ns.PolicyLearner("dpl", model="local", rtol=1e-3).fit(X, U)
    assert np.abs(thesis.predict(X) - U).max() > 5e-4
