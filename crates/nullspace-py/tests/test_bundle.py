"""learn and Bundle: the directory `nullspace learn` writes, readable both ways."""

import json

import numpy as np

import nullspace as ns


def read_npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_learn_equals_the_cli_and_bundles_cross_over(cli, tmp_path, t32):
    f = tmp_path / "demo.csv"
    ns.save(f, t32)
    b = ns.learn([f], robot="lwr3", jacobian="axes", scale=25, out=tmp_path / "py")
    cli("learn", f, "--robot", "lwr3", "--jacobian", "axes", "--scale", 25, "--out", tmp_path / "cli")
    for part in ["bundle.json", "constraint.json", "policy.json"]:
        assert (tmp_path / "py" / part).read_text() == (tmp_path / "cli" / part).read_text(), part
    assert b.groups == list(range(8))
    assert b.report["policy"]["models"] == b.policy.n_models_ and b.policy.model_ == b.report["policy"]["model"]
    # the CLI predicts with the bundle Python wrote; Python loads the CLI's
    states = tmp_path / "states.npz"
    np.savez(states, X=t32["X"][:40])
    cli("predict", tmp_path / "py", states, "--out", tmp_path / "pred.npz")
    pred = read_npz(tmp_path / "pred.npz")
    other = ns.Bundle.load(tmp_path / "cli")
    np.testing.assert_array_equal(other.predict(t32["X"][:40]), pred["Pi_hat"])
    np.testing.assert_array_equal(other.projections(t32["X"][:40]), pred["N"])
    assert list(pred["constraint"]) == other.groups
    # a bundle saved from Python is the same directory again
    other.save(tmp_path / "again")
    for part in ["constraint.json", "policy.json", "report.json"]:
        assert (tmp_path / "again" / part).read_text() == (tmp_path / "cli" / part).read_text(), part
    # its parts are fitted learners
    np.testing.assert_array_equal(b.constraint.projection(t32["X"][:5], group=3), pred["N"][3, :5])
    assert json.loads((tmp_path / "cli" / "report.json").read_text()) == json.loads(json.dumps(other.report))


def test_learn_with_data_features_needs_phi_a_to_predict(tmp_path, t32):
    f = tmp_path / "demo.npz"
    ns.save(f, t32)
    b = ns.learn([f], method="lwcc", scale=25)
    x = t32["X"][:10]
    n = b.projections(x, Phi_A=t32["Phi_A"][:10])
    assert n.shape == (8, 10, 7, 7)
    try:
        b.projections(x)
    except ValueError as e:
        assert "Phi_A" in str(e)
    else:
        raise AssertionError("projections without Phi_A should fail")
