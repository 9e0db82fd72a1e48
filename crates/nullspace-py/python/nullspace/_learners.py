"""The learners as scikit-learn estimators: thin Python classes over the compiled core.

Each class keeps its hyper-parameters as given (``get_params``/``set_params``/``clone``), builds a
core learner of ``nullspace._core`` from them for every fit (the library's specs own the
defaults, so these classes hold none of their own), and keeps the fitted core. Pickling and
``copy.deepcopy`` go through the model's JSON file text. ``score`` is greater-is-better (the
negated error), as every scikit-learn tool assumes; ``error`` is the error itself. scikit-learn is
optional: without it the classes have the same methods, from a small base of their own.
"""

from __future__ import annotations

import functools
import inspect
from typing import Any

from . import _core

try:  # scikit-learn is optional: its base class gives clone, routing requests and the HTML repr
    from sklearn.base import BaseEstimator as _Base
except ImportError:  # pragma: no cover - exercised where sklearn is missing

    class _Base:  # type: ignore[no-redef]
        """``get_params``/``set_params`` as scikit-learn's ``BaseEstimator`` defines them."""

        @classmethod
        def _get_param_names(cls) -> list:
            sig = inspect.signature(cls.__init__)
            return sorted(p.name for p in sig.parameters.values() if p.name != "self" and p.kind != p.VAR_KEYWORD)

        def get_params(self, deep: bool = True) -> dict:
            """The hyper-parameters, {name: value}, as given."""
            return {name: getattr(self, name) for name in self._get_param_names()}

        def set_params(self, **params: Any):
            """Set hyper-parameters by name; returns self."""
            valid = self._get_param_names()
            for name, value in params.items():
                if name not in valid:
                    raise ValueError(f"invalid parameter {name!r} for {type(self).__name__} (expected {', '.join(valid)})")
                setattr(self, name, value)
            return self

        def __repr__(self) -> str:
            args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
            return f"{type(self).__name__}({args})"


def _value_errors(f):
    """``f`` with the OverflowError of an integer argument out of its range (a negative seed, a
    count past 2⁶⁴) raised as the ValueError every other bad argument raises."""

    @functools.wraps(f)
    def checked(*args, **kwargs):
        try:
            return f(*args, **kwargs)
        except OverflowError as e:
            raise ValueError(f"an integer argument is out of range: {e}") from None

    return checked


class _Learner(_Base):
    """What both learners share: the core built from the parameters, the fitted core, pickling."""

    #: The compiled learner this class sets up.
    _core_class: Any = None
    #: Attributes of the fitted core read through this class (scikit-learn's trailing ``_``).
    _fitted_attributes: tuple = ()

    @_value_errors
    def _core(self):
        """A new, unfitted core learner of these hyper-parameters (raises ValueError on bad ones)."""
        return self._core_class(**self.get_params(deep=False))

    def _check(self) -> None:
        """Raises ValueError now for hyper-parameters a fit would refuse."""
        self._core()

    def set_params(self, **params: Any):
        """Set hyper-parameters by name (as scikit-learn's ``set_params``); checked; returns self."""
        super().set_params(**params)
        self._check()
        self.__dict__.pop("fitted_", None)
        return self

    def _fitted(self):
        fitted = self.__dict__.get("fitted_")
        if fitted is None:
            raise ValueError(f"this {type(self).__name__} is not fitted yet: call fit(X, U, ...) first")
        return fitted

    def __getattr__(self, name: str) -> Any:
        # only for names not found on the object: the fitted core's attributes
        if name in type(self)._fitted_attributes:
            return getattr(self._fitted(), name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __sklearn_is_fitted__(self) -> bool:
        return self.__dict__.get("fitted_") is not None

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        fitted = state.pop("fitted_", None)
        state["_fitted_json"] = None if fitted is None else fitted.to_json()
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        text = state.pop("_fitted_json", None)
        state.pop("_sklearn_version", None)
        self.__dict__.update(state)
        if text is not None:
            self.fitted_ = self._core_class.from_json(text)

    @classmethod
    def _from_core(cls, core):
        """A fitted learner of default hyper-parameters around a fitted core (a file, a bundle)."""
        learner = cls.__new__(cls)
        for name in cls._get_param_names():
            learner.__dict__[name] = inspect.signature(cls.__init__).parameters[name].default
        learner.fitted_ = core
        return learner

    def save(self, path) -> None:
        """Write the fitted model as the JSON file the command-line tool writes."""
        self._fitted().save(path)

    def to_json(self) -> str:
        """The fitted model's JSON file text (what ``save`` writes)."""
        return self._fitted().to_json()

    @classmethod
    def load(cls, path):
        """A fitted learner from a JSON model file (written by ``save`` or the command-line tool)."""
        return cls._from_core(cls._core_class.load(path))

    @classmethod
    def from_json(cls, text: str):
        """A fitted learner from a model file's JSON text."""
        return cls._from_core(cls._core_class.from_json(text))


class ConstraintLearner(_Learner):
    __doc__ = _core.ConstraintLearner.__doc__
    _core_class = _core.ConstraintLearner
    _fitted_attributes = ("groups_", "dims_", "spectrum_")

    def __init__(
        self,
        features: str | None = None,
        *,
        dim: int | None = None,
        method: str = "closed-form",
        robot: str | None = None,
        task_features: str | None = None,
        refine: bool = True,
        seed: int = 0,
    ):
        self.features = features
        self.dim = dim
        self.method = method
        self.robot = robot
        self.task_features = task_features
        self.refine = refine
        self.seed = seed
        self._check()

    def fit(self, X, U, groups=None, Phi_A=None, U_full=None, Phi_b=None):
        """Learn one constraint per group.

        X: states N×P; U: observed actions N×Q; groups: a label per sample (default: one group);
        Phi_A: N×T×Q features (for features "data"); U_full: full actions N×Q (method "forced");
        Phi_b: task features N×R (task_features "data"). Returns self.
        """
        self.fitted_ = self._core().fit(X, U, groups=groups, Phi_A=Phi_A, U_full=U_full, Phi_b=Phi_b)
        return self

    def partial_statistics(self, X, U, groups=None, Phi_A=None, U_full=None, Phi_b=None):
        """The sufficient statistics of ``fit`` on these samples (one chunk of a larger data set;
        the arguments as ``fit``'s): add the chunks' statistics (``a + b``) and give the sum to
        ``fit_statistics``. For the closed form and the forced action on fixed features; see
        docs/distributed.md."""
        arrays = {"groups": groups, "Phi_A": Phi_A, "U_full": U_full, "Phi_b": Phi_b}
        return self._core().partial_statistics(X, U, **{k: v for k, v in arrays.items() if v is not None})

    def fit_statistics(self, stats):
        """Fit from summed statistics (``partial_statistics`` of every chunk, added): the model
        ``fit`` gives on all the chunks' samples, to the rounding of the sums, without the
        refinement ``fit`` may apply to noisy data. Returns self."""
        self.fitted_ = self._core().fit_statistics(stats)
        return self

    def projection(self, X, group=None, Phi_A=None):
        """Ñ(x) = I − (Λ̃Φ_A(x))⁺(Λ̃Φ_A(x)) at every state of X (N×Q×Q) under the constraint of
        ``group``: one label for every state, or an array with a label per state. Default: the
        only group."""
        return self._fitted().projection(X, group=group, Phi_A=Phi_A)

    def error(self, X, U, groups=None, Phi_A=None, Pi=None) -> float:
        """NPOE = Σ‖u − Ñu‖² / (N σ²) (thesis eq. 3.25) of the learnt Ñ on these samples: an
        error, lower is better. σ² is the variance of the true policy Pi when given, else that of
        U."""
        return self._fitted().error(X, U, groups=groups, Phi_A=Phi_A, Pi=Pi)

    def score(self, X, U, groups=None, Phi_A=None, Pi=None) -> float:
        """The negated NPOE (``-error``): greater is better, as scikit-learn's model selection
        assumes."""
        return -self.error(X, U, groups=groups, Phi_A=Phi_A, Pi=Pi)


class PolicyLearner(_Learner):
    __doc__ = _core.PolicyLearner.__doc__
    _core_class = _core.PolicyLearner
    _fitted_attributes = ("n_models_", "centres_", "var_", "model_", "selection_")

    def __init__(
        self,
        objective: str = "lwcp",
        *,
        model: str | None = None,
        scale: float | None = None,
        centres=None,
        var: float | None = None,
        normalised_weights: bool = False,
        initial_centres: int | None = None,
        min_weight: float | None = None,
        rtol: float | None = None,
        ridge: float | None = None,
        robot: str | None = None,
        seed: int = 0,
    ):
        self.objective = objective
        self.model = model
        self.scale = scale
        self.centres = centres
        self.var = var
        self.normalised_weights = normalised_weights
        self.initial_centres = initial_centres
        self.min_weight = min_weight
        self.rtol = rtol
        self.ridge = ridge
        self.robot = robot
        self.seed = seed
        self._check()

    def fit(self, X, U, projections=None, constraint_model=None, groups=None, Phi_A=None, task_points=None):
        """Fit the policy. X: states N×P; U: observed actions N×Q. LWCP needs Ñ of every sample:
        ``projections`` (N×Q×Q, e.g. the true N as an oracle) or ``constraint_model`` (a fitted
        ConstraintLearner or the path of its JSON file), whose Ñ is taken for each sample's group
        (``groups``, a label per sample; ``Phi_A`` when its features come from the data).
        ``task_points``: a mapping holding the Dataset's ``task_point_columns``,
        ``task_point_origin`` and ``task_point_axes`` (e.g. the dict ``nullspace.load`` returns):
        the task-point map of the task-space models that use task points, as the CLI reads it
        from the file. Returns self. Releases the GIL; Ctrl-C interrupts it."""
        if isinstance(constraint_model, ConstraintLearner):
            constraint_model = constraint_model._fitted()
        self.fitted_ = self._core().fit(
            X,
            U,
            projections=projections,
            constraint_model=constraint_model,
            groups=groups,
            Phi_A=Phi_A,
            task_points=task_points,
        )
        return self

    def partial_statistics(self, X, U, projections=None, constraint_model=None, groups=None, Phi_A=None,
                           max_action_norm=None):
        """The sufficient statistics of ``fit`` on these samples (one chunk; the arguments as
        ``fit``'s), with the bases of this learner's fit (on a sample of all the chunks: its model
        class, placed bases and ridge) or, unfitted, local models on the given ``centres``.
        ``max_action_norm``: the largest ‖u‖ over all chunks (LWCC's zero-action tolerance). Add
        the chunks' statistics (``a + b``) and give the sum to ``fit_statistics``; see
        docs/distributed.md."""
        if isinstance(constraint_model, ConstraintLearner):
            constraint_model = constraint_model._fitted()
        return self._core().partial_statistics(
            X, U, projections=projections, constraint_model=constraint_model, groups=groups, Phi_A=Phi_A,
            max_action_norm=max_action_norm, set_up=self.__dict__.get("fitted_"),
        )

    def fit_statistics(self, stats):
        """Fit from summed statistics (``partial_statistics`` of every chunk, added): the policy
        ``fit`` gives on all the chunks' samples with the same set-up model, to the rounding of
        the sums. Returns self."""
        self.fitted_ = self._core().fit_statistics(stats)
        return self

    def _needs_set_up(self) -> bool:
        """Whether statistics need a fit on a sample first (bases placed on data)."""
        return self.__dict__.get("fitted_") is None and self.centres is None

    def predict(self, X):
        """π̃(x) at every state of X (N×P → N×Q), or at one state (P values → Q values)."""
        return self._fitted().predict(X)

    def error(self, X, U, Pi=None, N=None) -> float:
        """An error of the prediction on held-out samples (lower is better), normalised by the
        variance σ²_π of the true policy Pi: NCPE = Σ‖Nπ − Nπ̃‖²/(N σ²_π) (eq. 3.22) when the true
        projections N are given, else NCCE = Σ‖u − ûûᵀπ̃‖²/(N σ²_π) (eq. 3.23). Without Pi: the
        unnormalised CCE = Σ‖u − ûûᵀπ̃‖²/N."""
        return self._fitted().error(X, U, Pi=Pi, N=N)

    def score(self, X, U, Pi=None, N=None) -> float:
        """The negated error (``-error``): greater is better, as scikit-learn's model selection
        assumes."""
        return -self.error(X, U, Pi=Pi, N=N)


class Bundle:
    """A model bundle (``nullspace learn``'s output directory): the constraint of every group and
    the policy ``learn`` selected, with ``predict``, ``projections``, ``report``, ``save`` and
    ``load``."""

    def __init__(self, core):
        self._core = core

    @property
    def constraint(self) -> ConstraintLearner:
        """The fitted constraints, as a ConstraintLearner."""
        return ConstraintLearner._from_core(self._core.constraint)

    @property
    def policy(self) -> PolicyLearner:
        """The fitted policy (the model class ``learn`` selected), as a PolicyLearner."""
        return PolicyLearner._from_core(self._core.policy)

    @property
    def groups(self) -> list:
        """The constraint group labels, ascending."""
        return self._core.groups

    @property
    def report(self):
        """What ``learn`` found (report.json) as a dict, or None for a bundle without a report."""
        return self._core.report

    def predict(self, X, Phi_A=None):
        """π̃(x) at the states X (N×P, or one state of P values). Phi_A (N×T×Q) is not needed by
        the policy; it is accepted so that calls match ``projections``."""
        return self._core.predict(X, Phi_A)

    def projections(self, X, Phi_A=None):
        """Ñ_g(x) of every group g (in the order of ``groups``) at the states X (N×P), G×N×Q×Q.
        Phi_A (N×T×Q) is required when the bundle's features come from the data."""
        return self._core.projections(X, Phi_A)

    def save(self, path) -> None:
        """Write the bundle directory (atomically; an existing bundle there is replaced)."""
        self._core.save(path)

    @staticmethod
    def load(path) -> "Bundle":
        """Read a bundle directory written by ``nullspace learn`` or ``save``."""
        return Bundle(_core.Bundle.load(path))

    def __reduce__(self):
        raise TypeError("a Bundle is kept as its directory: save(path), then Bundle.load(path)")

    def __repr__(self) -> str:
        return repr(self._core)


@_value_errors
def learn(recordings, **options) -> Bundle:
    return Bundle(_core.learn(recordings, **options))


learn.__doc__ = _core.learn.__doc__
simulate = _value_errors(_core.simulate)
reproduce = _value_errors(_core.reproduce)
