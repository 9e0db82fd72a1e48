"""nullspace: learn constrained null-space policies from demonstrations.

A demonstrated action is u = A(x)⁺b(x) + N(x)π(x). nullspace learns the constraint (Λ̃, hence
the null-space projection Ñ) and the unconstrained policy π̃ from data, so that a behaviour
shown under a few constraints can be reproduced under a new one (Constraint Consistent
Learning and Constrained Policy Learning, Bosga 2016). The same Rust core, models and files
as the ``nullspace`` command-line tool.

Typical session::

    import nullspace as ns
    d = ns.simulate("table-3.2", seed=1)
    c = ns.ConstraintLearner("axes").fit(d["X"], d["U"], groups=d["constraint"])
    p = ns.PolicyLearner("lwcp", scale=25).fit(d["X"], d["U"], constraint_model=c, groups=d["constraint"])
    pi_hat = p.predict(d["X"])

Functions: simulate, load, save, subset, learn, reproduce. Classes: ConstraintLearner,
PolicyLearner, Bundle, Robot (an arm's kinematics from a preset, a DH table or a URDF). The two
learners are scikit-learn estimators (``clone``, ``get_params``/``set_params``, pickling,
``GridSearchCV``; ``score`` is greater-is-better, ``error`` the error itself) when scikit-learn is
installed, and work the same without it. Bad input raises ValueError with a one-line message;
files that cannot be read or written raise OSError.
"""

from ._core import ConstraintStatistics, PolicyStatistics, Robot, __version__, load, save
from ._data import TASK_POINT_KEYS, subset
from ._learners import Bundle, ConstraintLearner, PolicyLearner, learn, reproduce, simulate

__all__ = [
    "simulate",
    "load",
    "save",
    "subset",
    "TASK_POINT_KEYS",
    "learn",
    "reproduce",
    "ConstraintLearner",
    "Robot",
    "ConstraintStatistics",
    "PolicyStatistics",
    "PolicyLearner",
    "Bundle",
    "__version__",
]
