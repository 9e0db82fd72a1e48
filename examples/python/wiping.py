"""Simulate wiping demonstrations, learn the constraints and the policy, predict on a new surface
and plot it: the nullspace Python package end to end.

    python examples/python/wiping.py [OUT.png]

Demonstrations: the thesis' Table 3.2 setting, a 7-DOF arm wiping from one start pose under
tilted surfaces, one trajectory per surface; the last surface is held out. The constraint of every
training surface is learnt in closed form with its true dimension S = 3 given, and checked against
the simulator's true projection N. The unconstrained wiping policy π̃ is learnt from them with
LWCP (the thesis' local linear models). On the held-out surface, whose constraint was never
learnt, the prediction N π̃ under that surface's true N is compared with the demonstrated action
u = N π by the thesis' NCPE (eq. 3.22: Σ‖Nπ − Nπ̃‖² / (n σ²_π)), computed here from the arrays.

This runs three times. Local LWCP with the thesis' 8 surfaces (7 for training) and with 24:
local linear models predict only near the states they were fitted on; with 7 demonstrations no
held-out state lies in any receptive field, and the held-out NCPE is above 1 (docs/demo.md,
"Reading the numbers"); with 24 surfaces it drops several-fold. Then, from the 7, the model that
PolicyLearner selects by default (leave-one-surface-out cross-validation over the model family,
given the robot and the data's task-point map (``task_points=d``: where the wiping target's
coordinates in the state lie, as the CLI reads it from the file), a global model that reads the
target in the tool frame and generalises far better. The figure
shows three joints of the 24-surface local prediction on its held-out surface.
"""

import sys

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import numpy as np

import nullspace as ns

out = sys.argv[1] if len(sys.argv) > 1 else "wiping.png"


def held_out_prediction(surfaces, task_points=False, **policy_options):
    """Learns from all surfaces but the last (with the data's task-point map when
    ``task_points``); returns its u = Nπ, N π̃ and the NCPE."""
    d = ns.simulate("table-3.2", seed=1, constraints=surfaces)
    held_out = d["constraint"].max()
    train, test = d["constraint"] != held_out, d["constraint"] == held_out
    X, U, groups = d["X"][train], d["U"][train], d["constraint"][train]

    # A surface contact constrains 3 directions of the tool (its height and two tilts): S = 3 is
    # given. Left to choose S from the spectrum (dim=None), the rule may take 4 on some surfaces,
    # where one trajectory does not excite every unconstrained direction.
    constraints = ns.ConstraintLearner("axes", dim=3).fit(X, U, groups=groups)
    err = np.abs(constraints.projection(X, group=groups) - d["N"][train]).max()
    policy = ns.PolicyLearner("lwcp", **policy_options).fit(
        X, U, constraint_model=constraints, groups=groups, task_points=d if task_points else None
    )

    Xt, Ut, Pit, Nt = d["X"][test], d["U"][test], d["Pi"][test], d["N"][test]
    constrained = np.einsum("nij,nj->ni", Nt, policy.predict(Xt))  # N π̃ under the new surface
    ncpe = np.sum((Ut - constrained) ** 2) / (len(Xt) * Pit.var(axis=0).sum())
    print(
        f"{surfaces} surfaces: S = 3 on {len(constraints.groups_)} training surfaces, largest |Ñ − N| "
        f"{err:.1e}; LWCP, {describe(policy)}; held-out surface {held_out}: NCPE {ncpe:.3f}"
    )
    return Ut, constrained, ncpe


def describe(policy):
    """The policy's model: local models and their scale, or the selected class."""
    if policy.scale is not None:
        return f"{policy.n_models_} local models (s = {policy.scale})"
    return f"model selected by cross-validation: {policy.model_}"


held_out_prediction(8, scale=25)  # local models, the thesis' setting and field scale (Table 3.2)
Ut, constrained, ncpe = held_out_prediction(24, scale=1)
# the default: the model class chosen by cross-validation
held_out_prediction(8, task_points=True, robot="lwr3")

t = np.arange(len(Ut)) * 0.05
fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
for ax, j in zip(axes, [0, 3, 5]):
    ax.plot(t, Ut[:, j], label="demonstrated u = Nπ")
    ax.plot(t, constrained[:, j], "--", label="predicted Nπ̃")
    ax.set_ylabel(f"joint {j + 1} (rad/s)")
axes[0].legend(loc="lower right")
axes[0].set_title(f"LWCP from 23 surfaces, on a held-out one (NCPE {ncpe:.3f})")
axes[-1].set_xlabel("time (s)")
fig.tight_layout()
fig.savefig(out, dpi=100)
print("wrote", out)
