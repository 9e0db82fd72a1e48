"""Fits and trial sweeps past one machine, on a Dask cluster (docs/distributed.md).

Every estimator of nullspace reads its samples only through sums (the closed form's scatter D
per constraint group, the policies' normal equations for a model set up beforehand). ``fit``
therefore reads each Dataset file on a worker, turns it into the learner's sufficient
statistics there (``partial_statistics``), adds the statistics pairwise in a tree on the workers
and finishes the sum into the model (``fit_statistics``): the client never holds a sample, and a
worker holds one partition at a time. ``reproduce`` runs an experiment's trials as tasks and
combines them into what ``nullspace.reproduce`` returns.

Needs ``dask.distributed`` (``pip install ./crates/nullspace-py[dask]``)::

    from dask.distributed import Client, LocalCluster
    import nullspace as ns
    from nullspace import distributed

    client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    c = distributed.fit(client, ns.ConstraintLearner("data", dim=3), ["part0.npz", "part1.npz"])
    p = distributed.fit(client, ns.PolicyLearner("lwcp", model="task:J=joint,y=q,v=linear"),
                        ["part0.npz", "part1.npz"], constraint_model=c)
    table = distributed.reproduce(client, "table-3.2", trials=4, seed=1)

What is exact and what is approximate: a fit from the summed statistics equals the fit on all the
samples to the rounding of the sums (the constraint learner without its refinement, which
iterates over the samples). Placing bases (k-means fields of local models, RBF centres of a model
class) is not a sum: a learner that needs them is set up on a sample drawn on the workers
(``sample`` samples in all, spread over the files), then fitted exactly on all the samples with
that set-up.
"""

from __future__ import annotations

import os
import pickle
import time
from typing import Any, Iterable, Sequence

import numpy as np

from . import _core
from ._data import TASK_POINT_KEYS
from ._learners import PolicyLearner

try:
    from dask.distributed import Client, Future
except ImportError as e:  # pragma: no cover - the error a user without the extra sees
    raise ImportError(
        "nullspace.distributed needs dask.distributed: pip install './crates/nullspace-py[dask]'"
    ) from e

__all__ = ["fit", "reproduce", "statistics"]

#: Arrays of a Dataset file that ``partial_statistics`` takes, by its parameter names.
_ARRAYS = {"X": "X", "U": "U", "constraint": "groups", "Phi_A": "Phi_A", "U_full": "U_full"}


def _arrays(learner: Any, data: dict) -> dict:
    """The keyword arguments of ``learner.partial_statistics`` held by a loaded Dataset file."""
    kwargs = {name: data[key] for key, name in _ARRAYS.items() if key in data}
    if isinstance(learner, (PolicyLearner, _core.PolicyLearner)):
        kwargs.pop("U_full", None)
    return kwargs


class _Rebuild:
    """A learner that does not pickle, sent as its class and hyper-parameters (its statistics do
    not depend on anything else)."""

    def __init__(self, learner: Any):
        self.cls, self.params = type(learner), learner.get_params()

    def __call__(self) -> Any:
        return self.cls(**self.params)


def _portable(learner: Any) -> Any:
    """``learner`` itself when it pickles, else a ``_Rebuild`` of it."""
    try:
        pickle.dumps(learner)
        return learner
    except Exception:
        return _Rebuild(learner)


def _chunk_statistics(learner: Any, path: str, fit_params: dict, max_action_norm: float | None):
    """On a worker: one file's statistics (the file is read here and dropped on return)."""
    if isinstance(learner, _Rebuild):
        learner = learner()
    data = _core.load(path)
    params = dict(fit_params)
    if max_action_norm is not None:
        params["max_action_norm"] = max_action_norm
    return learner.partial_statistics(**_arrays(learner, data), **params)


def _max_action_norm(path: str) -> float:
    """On a worker: the largest ‖u‖ of one file (LWCC's zero-action tolerance is relative to it)."""
    u = _core.load(path)["U"]
    return float(np.sqrt((u * u).sum(axis=1)).max()) if len(u) else 0.0


def _sample(path: str, k: int, seed: int, keys: Sequence[str]) -> dict:
    """On a worker: ``k`` samples of one file drawn without replacement (all when it holds fewer)."""
    data = _core.load(path)
    n = len(data["X"])
    rows = np.sort(np.random.default_rng(seed).choice(n, size=min(k, n), replace=False))
    drawn = {key: data[key][rows] for key in keys if key in data}
    drawn.update({key: data[key] for key in TASK_POINT_KEYS if key in data})
    return drawn


def _concat(*parts: dict) -> dict:
    """The samples of every part, in order (the task-point map of the first)."""
    return {
        key: parts[0][key] if key in TASK_POINT_KEYS else np.concatenate([p[key] for p in parts]) for key in parts[0]
    }


def _set_up(learner: Any, sample: dict, fit_params: dict):
    """On a worker: ``learner`` fitted on the drawn sample, to fix its bases (fields, centres) and,
    for a policy, its model class (chosen with the files' task-point map, as ``fit`` does)."""
    if isinstance(learner, (PolicyLearner, _core.PolicyLearner)) and TASK_POINT_KEYS[0] in sample:
        fit_params = {"task_points": sample, **fit_params}
    return learner.fit(**_arrays(learner, sample), **fit_params)


def _add(a, b):
    return a + b


def _tree(client: Client, futures: list) -> Future:
    """The pairwise sum of ``futures`` as one future, summed on the workers level by level."""
    if not futures:
        raise ValueError("no files to fit on")
    while len(futures) > 1:
        pairs = [client.submit(_add, futures[i], futures[i + 1], pure=False) for i in range(0, len(futures) - 1, 2)]
        if len(futures) % 2:
            pairs.append(futures[-1])
        futures = pairs
    return futures[0]


def _paths(files: Iterable[Any]) -> list[str]:
    paths = [os.fspath(f) for f in files]
    if not paths:
        raise ValueError("no files to fit on: give one Dataset file (.npz or CSV) per partition")
    return paths


def _needs_set_up(learner: Any) -> bool:
    """Whether ``learner``'s statistics need bases placed on data first."""
    needs = getattr(learner, "_needs_set_up", None)
    return bool(needs()) if callable(needs) else False


def statistics(client: Client, learner: Any, files: Iterable[Any], **fit_params) -> Future:
    """The summed sufficient statistics of ``learner`` over ``files``, as a future on the cluster.

    Each file is read on a worker; the statistics are added pairwise on the workers. ``fit``
    finishes them; use this to keep the sum (e.g. to add more files later).
    """
    paths = _paths(files)
    learner_f = client.scatter(_portable(learner), broadcast=True)
    params_f = client.scatter(fit_params, broadcast=True) if fit_params else {}
    norm = None
    if getattr(learner, "get_params", None) and str(learner.get_params().get("objective", "")).lower() == "lwcc":
        # LWCC leaves out actions below a tolerance relative to the largest one: every file's
        # statistics need the same, over all files, for the sum to equal the fit on all samples
        norm = max(client.gather(client.map(_max_action_norm, paths, pure=False)))
    parts = [client.submit(_chunk_statistics, learner_f, p, params_f, norm, pure=False) for p in paths]
    return _tree(client, parts)


def fit(client: Client, learner: Any, files: Iterable[Any], *, sample: int = 20000, seed: int = 0, **fit_params):
    """Fit ``learner`` on the samples of ``files`` (Dataset files, .npz or CSV, one per partition).

    Parameters
    ----------
    client : dask.distributed.Client
        The cluster's client.
    learner : ConstraintLearner or PolicyLearner
        The learner, configured; it is returned fitted (the same object).
    files : iterable of paths
        One Dataset file per partition, readable by every worker (a shared file system).
    sample : int
        For a learner whose bases are placed on data (a PolicyLearner without given centres, an
        RBF model class): the number of samples, drawn on the workers over all files, they are
        placed on. Default 20 000.
    seed : int
        Seed of that draw.
    **fit_params
        Passed to ``partial_statistics`` on every worker, e.g. ``constraint_model=`` (a fitted
        ConstraintLearner, or the path of its JSON file) for LWCP.

    Returns
    -------
    The learner, fitted from the summed statistics: the model a ``fit`` on every sample gives, to
    the rounding of the sums (see the module's notes on what is approximate).
    """
    paths = _paths(files)
    if _needs_set_up(learner):
        per = max(1, -(-sample // len(paths)))
        keys = list(_ARRAYS)
        parts = [
            client.submit(_sample, p, per, seed * 1_000_003 + i, keys, pure=False) for i, p in enumerate(paths)
        ]
        drawn = client.submit(_concat, *parts, pure=False)
        learner = client.submit(_set_up, learner, drawn, fit_params, pure=False).result()
    total = statistics(client, learner, paths, **fit_params)
    return learner.fit_statistics(total.result())


def reproduce(client: Client, experiment: str, *, trials: int | None = None, seed: int = 1) -> dict:
    """Run the trials of ``experiment`` as tasks on the cluster; returns what
    ``nullspace.reproduce(experiment, trials=trials, seed=seed)`` returns, with the same numbers
    (each trial draws from its own seeded stream; only the timings differ)."""
    default = _core._default_trials(experiment)  # a ValueError for one that does not run by trial
    n = trials if trials is not None else default
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"trials must be a positive integer, got {trials!r}")
    start = time.perf_counter()
    futures = [client.submit(_core._reproduce_trial, experiment, t, seed=seed, pure=False) for t in range(n)]
    outcomes = client.gather(futures)
    return _core._reproduce_combine(experiment, outcomes, seed=seed, seconds=time.perf_counter() - start)
