"""Bad input raises ValueError (OSError for files) with the library's one-line message."""

import numpy as np
import pytest

import nullspace as ns


@pytest.fixture(scope="module")
def small(t32):
    keep = t32["constraint"] < 3
    return ns.subset(t32, keep)


@pytest.fixture(scope="module")
def fitted(small):
    c = ns.ConstraintLearner("axes").fit(small["X"], small["U"], groups=small["constraint"])
    p = ns.PolicyLearner("lwcc", scale=9).fit(small["X"], small["U"])
    return c, p


def raises(fn, match, exc=ValueError):
    with pytest.raises(exc) as e:
        fn()
    msg = str(e.value)
    assert "\n" not in msg, msg
    assert match in msg, msg
    return msg


def test_wrong_shapes(small, fitted):
    X, U, g = small["X"], small["U"], small["constraint"]
    c, p = fitted
    learner = ns.ConstraintLearner("axes")
    raises(lambda: learner.fit(X[:, 0].copy(), U), "2-D")
    raises(lambda: learner.fit(X, U[:-1]), "X has 450 rows but U has 449")
    raises(lambda: learner.fit(X, U, Phi_A=np.zeros((len(X), 9, 6))), "Phi_A has shape")
    raises(lambda: p.predict(X[:, :8].copy()), "P = 9")
    raises(lambda: c.projection(X[:, :8].copy(), group=0), "columns")
    raises(lambda: ns.PolicyLearner("lwcp").fit(X, U, projections=np.zeros((len(X), 7, 6))), "projections has shape")
    raises(lambda: ns.learn([]), "no data files")


def test_non_finite_values(small, fitted):
    X = small["X"].copy()
    X[3, 2] = np.nan
    raises(lambda: ns.ConstraintLearner("axes").fit(X, small["U"]), "NaN")
    raises(lambda: fitted[1].predict(X), "NaN")
    U = small["U"].copy()
    U[1, 0] = np.inf
    raises(lambda: ns.PolicyLearner("lwcc").fit(small["X"], U), "inf")
    raises(lambda: fitted[0].projection(X, group=0), "NaN")


def test_non_contiguous_and_wrong_dtypes(small, fitted):
    X, U = small["X"], small["U"]
    wide = np.zeros((len(X), 18))
    wide[:, ::2] = X
    raises(lambda: fitted[1].predict(wide[:, ::2]), "not contiguous")
    raises(lambda: ns.PolicyLearner("lwcc").fit(wide[:, ::2], U), "not contiguous")
    raises(lambda: fitted[1].predict(X.astype(np.int64)), "float64 or float32")
    raises(lambda: fitted[1].predict(X.astype(np.complex128)), "float64 or float32")
    raises(lambda: fitted[1].predict(X.tolist()), "numpy array")
    raises(lambda: ns.ConstraintLearner().fit(X, U, groups=small["constraint"] + 0.5), "whole numbers")
    raises(lambda: ns.ConstraintLearner().fit(X, U, groups=np.array(["a"] * len(X))), "integer labels")


def test_mismatched_groups(small, fitted):
    X, U, g = small["X"], small["U"], small["constraint"]
    c, _ = fitted
    raises(lambda: ns.ConstraintLearner("axes").fit(X, U, groups=g[:-1]), "groups has shape")
    raises(lambda: ns.PolicyLearner("lwcp").fit(X, U, constraint_model=c, groups=g + 5), "no group 5")
    raises(lambda: c.projection(X, group=9), "no group 9")
    raises(lambda: c.projection(X), "3 groups")


def test_unknown_names_and_order_of_calls(small):
    raises(lambda: ns.simulate("table-9"), "unknown")
    raises(lambda: ns.simulate("table-3.2", noise=-1), "noise")
    raises(lambda: ns.simulate("table-3.2", noise_kind="sensor"), "sensor")
    raises(lambda: ns.ConstraintLearner("bogus"), "bogus")
    raises(lambda: ns.ConstraintLearner(method="lm"), "lm")
    raises(lambda: ns.PolicyLearner("xyz"), "xyz")
    raises(lambda: ns.PolicyLearner(model="deep"), "deep")
    raises(lambda: ns.PolicyLearner(var=1.0), "centres and var")
    raises(lambda: ns.PolicyLearner("lwcp").fit(small["X"], small["U"]), "lwcp needs the projections")
    raises(lambda: ns.PolicyLearner("dpl").fit(small["X"], small["U"], projections=small["N"]), "for lwcp")
    raises(lambda: ns.PolicyLearner().predict(small["X"]), "not fitted")
    raises(lambda: ns.ConstraintLearner().dims_, "not fitted")
    raises(lambda: ns.reproduce("table-3.2", policy_trials=2), "fig-3.6")
    raises(lambda: ns.reproduce("fig-9"), "fig-9")
    raises(lambda: ns.learn(["a.csv"], state_dependent="rbf:x"), "rbf:K")


def test_files(tmp_path):
    raises(lambda: ns.load(tmp_path / "missing.npz"), "missing.npz", OSError)
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    raises(lambda: ns.load(tmp_path / "bad.csv"), "bad.csv")
    raises(lambda: ns.PolicyLearner.load(tmp_path / "bad.csv"), "bad.csv")
    raises(lambda: ns.Bundle.load(tmp_path), "bundle.json", OSError)
    raises(lambda: ns.save(tmp_path / "x.npz", {"X": np.zeros((2, 2))}), "'U'")
    raises(lambda: ns.save(tmp_path / "x.npz", {"X": np.zeros((2, 2)), "U": np.zeros((2, 2)), "V": 1}), "'V'")
    assert not (tmp_path / "x.npz").exists()


def test_integers_out_of_range_are_value_errors():
    """A negative seed or a count past 2⁶⁴ is a ValueError, as every other bad argument (not the
    OverflowError of the argument conversion)."""
    import pytest

    for call in [
        lambda: ns.simulate("table-3.2", seed=-1),
        lambda: ns.simulate("table-3.3", poses=2**70),
        lambda: ns.ConstraintLearner(dim=-1),
        lambda: ns.PolicyLearner(seed=-5),
        lambda: ns.reproduce("table-3.2", trials=-1),
    ]:
        with pytest.raises(ValueError, match="out of range"):
            call()
