"""nullspace.distributed on a real Dask cluster (two worker processes): fits over partitions equal
the fit on all samples, and trial sweeps equal ``nullspace.reproduce`` (docs/distributed.md)."""

import pickle

import numpy as np
import pytest
from dask.distributed import Client, LocalCluster

import nullspace as ns
from nullspace import distributed


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of two single-threaded worker processes for the whole module."""
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        with Client(cluster) as c:
            yield c


@pytest.fixture(scope="module")
def t33():
    """Table 3.3's wiping data, small (6 start poses × 40 steps under 8 surfaces: 1 920 samples).
    Table 3.2's single trajectory per surface excites some directions of Phi_A so weakly (the
    fourth eigenvalue of D/N down to 3e-12) that the rounding order of the sums alone moves Ñ by
    1e-10 there."""
    return ns.simulate("table-3.3", seed=3, poses=6, steps=40)


@pytest.fixture(scope="module")
def parts(tmp_path_factory, t33):
    """The data in four Dataset files of consecutive samples (each with parts of groups)."""
    folder = tmp_path_factory.mktemp("parts")
    n = len(t33["X"])
    cuts = [0, n // 5, n // 2, 3 * n // 4, n]
    paths = []
    for k in range(4):
        rows = slice(cuts[k], cuts[k + 1])
        path = folder / f"part{k}.npz"
        ns.save(path, ns.subset(t33, rows))
        paths.append(str(path))
    return paths


def all_projections(learner, d):
    """Ñ at every sample of ``d`` under its own group's constraint."""
    return np.concatenate(
        [
            learner.projection(d["X"][d["constraint"] == g], group=g, Phi_A=d["Phi_A"][d["constraint"] == g])
            for g in np.unique(d["constraint"])
        ]
    )


@pytest.mark.parametrize("dim", [3, None])
def test_constraint_over_four_partitions_equals_the_fit_on_all_samples(client, parts, t33, dim):
    whole = ns.ConstraintLearner("data", dim=dim).fit(t33["X"], t33["U"], groups=t33["constraint"], Phi_A=t33["Phi_A"])
    split = distributed.fit(client, ns.ConstraintLearner("data", dim=dim), parts)
    assert split.dims_ == whole.dims_
    assert split.groups_ == whole.groups_
    diff = np.abs(all_projections(split, t33) - all_projections(whole, t33)).max()
    assert diff < 1e-10, diff


def test_statistics_add_and_pickle(t32):
    learner = ns.ConstraintLearner("jacobian", dim=3)
    n = len(t32["X"])
    half = n // 2
    a = learner.partial_statistics(t32["X"][:half], t32["U"][:half], groups=t32["constraint"][:half])
    b = learner.partial_statistics(t32["X"][half:], t32["U"][half:], groups=t32["constraint"][half:])
    total = a + b
    assert total.samples == n and a.samples == half
    back = pickle.loads(pickle.dumps(total))
    assert back == total
    fitted = ns.ConstraintLearner("jacobian", dim=3).fit_statistics(back)
    whole = ns.ConstraintLearner("jacobian", dim=3).fit(t32["X"], t32["U"], groups=t32["constraint"])
    assert fitted.dims_ == whole.dims_
    with pytest.raises(ValueError, match="cannot add"):
        a + ns.ConstraintLearner("identity", dim=3).partial_statistics(t32["X"], t32["U"])
    with pytest.raises(ValueError, match="not a sum"):
        ns.ConstraintLearner("data", method="baseline").partial_statistics(t32["X"], t32["U"], Phi_A=t32["Phi_A"])


def test_reproduce_table_3_2_equals_the_in_process_run(client):
    here = ns.reproduce("table-3.2", trials=4, seed=1)
    there = distributed.reproduce(client, "table-3.2", trials=4, seed=1)
    for key in ["rows", "ours", "thesis", "note", "constraint_dims", "selected", "test_coverage", "trials", "seed"]:
        assert there[key] == here[key], key
    # only the timings differ
    assert set(there) == set(here)
    with pytest.raises(ValueError, match="trial by trial"):
        distributed.reproduce(client, "fig-3.6", trials=1)


@pytest.mark.parametrize("objective", ["lwcp", "lwcc"])
def test_a_task_space_policy_over_partitions_equals_the_fit_on_all(client, t33, parts, objective):
    """A task-space model (the joint angles mapped linearly) over the four partitions: the same
    predictions as the fit on all samples, to 1e-10 relative; LWCP with the learnt constraint
    model sent to the workers."""
    d = t33
    c = ns.ConstraintLearner("data", dim=3).fit(d["X"], d["U"], groups=d["constraint"], Phi_A=d["Phi_A"])
    extra = {"constraint_model": c} if objective == "lwcp" else {}
    model = "task:J=joint,y=q,v=linear"
    split = distributed.fit(client, ns.PolicyLearner(objective, model=model, ridge=1e-7), parts, **extra)
    whole = ns.PolicyLearner(objective, model=model, ridge=1e-7).fit(
        d["X"], d["U"], groups=d["constraint"], Phi_A=d["Phi_A"], **extra
    )
    a, b = split.predict(d["X"]), whole.predict(d["X"])
    assert np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    assert split.model_ == whole.model_


def test_local_models_on_given_fields_over_partitions_equal_the_fit_on_all(client, t33, parts):
    d = t33
    centres, var = np.ascontiguousarray(d["X"][::40]), 0.5
    split = distributed.fit(client, ns.PolicyLearner("lwcc", centres=centres, var=var), parts)
    whole = ns.PolicyLearner("lwcc", centres=centres, var=var).fit(d["X"], d["U"])
    a, b = split.predict(d["X"]), whole.predict(d["X"])
    assert np.abs(a - b).max() <= 1e-10 * np.abs(b).max()
    # the statistics pickle, and add as the whole
    s = [ns.PolicyLearner("lwcc", centres=centres, var=var).partial_statistics(d["X"][r], d["U"][r],
         max_action_norm=float(np.sqrt((d["U"] ** 2).sum(axis=1)).max())) for r in (slice(0, 900), slice(900, None))]
    total = pickle.loads(pickle.dumps(s[0])) + s[1]
    assert total.samples == len(d["X"])
