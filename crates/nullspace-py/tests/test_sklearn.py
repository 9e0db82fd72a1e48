"""The learners as scikit-learn estimators, checked with scikit-learn's own tools: clone,
get_params/set_params, pickling and deepcopy, and GridSearchCV with GroupKFold and routed
metadata; and the Python learners' defaults against the CLI's."""

import copy
import json
import pickle

import numpy as np
import pytest

import nullspace as ns

sklearn = pytest.importorskip("sklearn")
from sklearn.base import clone  # noqa: E402
from sklearn.model_selection import GridSearchCV, GroupKFold  # noqa: E402


def read_npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def fitted(t32):
    c = ns.ConstraintLearner("data").fit(t32["X"], t32["U"], groups=t32["constraint"], Phi_A=t32["Phi_A"])
    p = ns.PolicyLearner("lwcp", scale=9).fit(
        t32["X"], t32["U"], constraint_model=c, groups=t32["constraint"], Phi_A=t32["Phi_A"]
    )
    return c, p


def test_clone_and_params_follow_sklearn(t32):
    centres = np.asarray(t32["X"][:5])
    for est in [
        ns.ConstraintLearner("axes", dim=3, seed=2),
        ns.PolicyLearner("lwcc", centres=centres, var=0.5, rtol=1e-6),
        ns.PolicyLearner("lwcp", model="rbf:20", ridge=1e-3),
    ]:
        twin = clone(est)
        assert type(twin) is type(est)
        a, b = est.get_params(), twin.get_params()
        assert a.keys() == b.keys()
        for k in a:
            if isinstance(a[k], np.ndarray):
                np.testing.assert_array_equal(a[k], b[k])
            else:
                assert a[k] == b[k], k
    p = ns.PolicyLearner("lwcc")
    assert p.set_params(scale=4.0) is p and p.get_params()["scale"] == 4.0
    with pytest.raises(ValueError, match="xyz"):
        p.set_params(objective="xyz")
    with pytest.raises(ValueError):
        p.set_params(bogus=1)
    # a clone is unfitted
    with pytest.raises(ValueError, match="not fitted"):
        clone(ns.PolicyLearner("lwcc", scale=9).fit(t32["X"], t32["U"])).predict(t32["X"])


def test_pickle_and_deepcopy_keep_the_fitted_model(t32, fitted):
    c, p = fitted
    g, x = t32["constraint"], t32["X"]
    for est in (c, p):
        for twin in (pickle.loads(pickle.dumps(est)), copy.deepcopy(est)):
            assert twin.get_params().keys() == est.get_params().keys()
            if isinstance(est, ns.ConstraintLearner):
                np.testing.assert_array_equal(
                    twin.projection(x, group=g, Phi_A=t32["Phi_A"]), est.projection(x, group=g, Phi_A=t32["Phi_A"])
                )
                assert twin.dims_ == est.dims_
            else:
                np.testing.assert_array_equal(twin.predict(x), est.predict(x))
    # an unfitted learner pickles too
    assert pickle.loads(pickle.dumps(ns.PolicyLearner("dpl", ridge=1e-2))).get_params()["ridge"] == 1e-2


def test_score_is_greater_is_better(t32, fitted):
    c, p = fitted
    d = t32
    e = c.error(d["X"], d["U"], groups=d["constraint"], Phi_A=d["Phi_A"])
    assert e >= 0 and c.score(d["X"], d["U"], groups=d["constraint"], Phi_A=d["Phi_A"]) == -e
    e = p.error(d["X"], d["U"], Pi=d["Pi"], N=d["N"])
    assert e > 0 and p.score(d["X"], d["U"], Pi=d["Pi"], N=d["N"]) == -e


def test_grid_search_with_group_folds_and_routed_metadata(t32, fitted):
    c, _ = fitted
    d = t32
    with sklearn.config_context(enable_metadata_routing=True):
        est = ns.PolicyLearner("lwcp").set_fit_request(groups=True, constraint_model=True, Phi_A=True)
        search = GridSearchCV(est, {"scale": [1.0, 9.0]}, cv=GroupKFold(n_splits=4))
        search.fit(d["X"], d["U"], groups=d["constraint"], constraint_model=c, Phi_A=d["Phi_A"])
    scores = search.cv_results_["mean_test_score"]
    assert len(scores) == 2 and np.all(np.isfinite(scores)) and np.all(scores <= 0)
    assert search.best_params_["scale"] in (1.0, 9.0)
    # the refitted best estimator is the learner fitted on all the data with that scale
    best = ns.PolicyLearner("lwcp", scale=search.best_params_["scale"]).fit(
        d["X"], d["U"], constraint_model=c, groups=d["constraint"], Phi_A=d["Phi_A"]
    )
    np.testing.assert_array_equal(search.best_estimator_.predict(d["X"]), best.predict(d["X"]))
    # each fold's score is the held-out groups' negated error of a fit on the other groups
    test = d["constraint"] < 2
    fold = ns.PolicyLearner("lwcp", scale=1.0).fit(
        d["X"][~test], d["U"][~test], constraint_model=c, groups=d["constraint"][~test], Phi_A=d["Phi_A"][~test]
    )
    s = fold.score(d["X"][test], d["U"][test])
    assert np.isfinite(s) and s <= 0


def test_defaults_equal_the_cli(cli, tmp_path, t32, t32_file):
    """ConstraintLearner() and PolicyLearner("lwcp") with no option (model auto) predict what
    learn-constraint and learn-policy --method lwcp do with none."""
    d = t32
    c = ns.ConstraintLearner().fit(d["X"], d["U"], groups=d["constraint"], Phi_A=d["Phi_A"])
    cli("learn-constraint", t32_file, "--out", tmp_path / "c.json")
    theirs = ns.ConstraintLearner.load(tmp_path / "c.json")
    g, phi = d["constraint"], d["Phi_A"]
    np.testing.assert_allclose(c.projection(d["X"], group=g, Phi_A=phi), theirs.projection(d["X"], group=g, Phi_A=phi),
                               rtol=0, atol=1e-9)
    # the file's task-point map, as the CLI reads it (ns.simulate's dict holds it too)
    p = ns.PolicyLearner("lwcp").fit(d["X"], d["U"], constraint_model=c, groups=g, Phi_A=phi, task_points=d)
    out = cli("learn-policy", t32_file, "--method", "lwcp", "--constraint-model", tmp_path / "c.json",
              "--out", tmp_path / "p.json")
    assert "chosen by cross-validation" in out
    q = ns.PolicyLearner.load(tmp_path / "p.json")
    assert p.model_ == q.model_ and "point" in q.model_, (p.model_, q.model_)
    chosen = [s for s in p.selection_ if s["chosen"]]
    assert len(chosen) == 1 and chosen[0]["model"].split()[0] in p.model_ + " local"
    a, b = p.predict(d["X"]), q.predict(d["X"])
    assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max()
    # every class loads, and the file text round-trips
    assert json.loads(p.to_json()) == json.loads((tmp_path / "p.json").read_text())


@pytest.mark.parametrize("model", ["rbf:10", "poly:2", "additive:4", "task:J=joint,y=q,v=linear"])
def test_every_model_class_fits_saves_and_predicts_as_the_cli(cli, tmp_path, t32, t32_file, model):
    p = ns.PolicyLearner("lwcc", model=model, ridge=1e-5).fit(t32["X"], t32["U"])
    p.save(tmp_path / "py.json")
    cli("learn-policy", t32_file, "--method", "lwcc", "--model", model, "--ridge", 1e-5, "--out", tmp_path / "cli.json")
    ours, theirs = (json.loads((tmp_path / f).read_text()) for f in ("py.json", "cli.json"))
    # the parameters to the rounding of the sums' order (parallel), amplified by the
    # conditioning of the unpenalised linear terms (additive), the rest exactly
    theta = np.array(ours.pop("theta")), np.array(theirs.pop("theta"))
    assert ours == theirs
    assert np.abs(theta[0] - theta[1]).max() <= 1e-7 * np.abs(theta[1]).max()
    back = ns.PolicyLearner.load(tmp_path / "cli.json")
    cli("predict", tmp_path / "cli.json", t32_file, "--out", tmp_path / "pred.npz")
    np.testing.assert_array_equal(back.predict(t32["X"]), read_npz(tmp_path / "pred.npz")["Pi_hat"])
    a, b = p.predict(t32["X"]), back.predict(t32["X"])
    assert np.abs(a - b).max() <= 1e-7 * np.abs(b).max()
    assert back.model_ == p.model_


def test_a_joint_space_model_needs_no_robot():
    """A three-joint arm's data (Q = 3, not the LWR-III's 7): task:J=joint,y=q fits without one."""
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, (300, 3))
    pi = -x
    a = np.array([0.0, 0.0, 1.0])
    n = np.eye(3) - np.outer(a, a)
    u = pi @ n.T
    p = ns.PolicyLearner("lwcp", model="task:J=joint,y=q,v=linear", ridge=1e-9).fit(
        x, u, projections=np.repeat(n[None], len(x), axis=0))
    # the unconstrained directions are learnt exactly; π = −x is linear in q
    assert np.abs(p.predict(x)[:, :2] - pi[:, :2]).max() < 1e-6
