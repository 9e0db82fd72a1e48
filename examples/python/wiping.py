"""Simulate wiping demonstrations, learn the constraints and the policy, predict on a new
surface and plot it: the nullspace Python package end to end.

    python examples/python/wiping.py [OUT.png]

Demonstrations: the thesis' Table 3.2 setting (a 7-DOF arm wiping from one start pose under 8
tilted surfaces). The constraint of each of the first 7 surfaces is learnt in closed form, the
unconstrained wiping policy with LWCP from them; on the held-out 8th surface the constrained
prediction Ñπ̃ is compared with the demonstrated action u = Nπ.
"""

import sys

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import numpy as np

import nullspace as ns

out = sys.argv[1] if len(sys.argv) > 1 else "wiping.png"

d = ns.simulate("table-3.2", seed=1)
held_out = d["constraint"].max()
train, test = d["constraint"] != held_out, d["constraint"] == held_out
X, U, groups = d["X"][train], d["U"][train], d["constraint"][train]

constraints = ns.ConstraintLearner("axes").fit(X, U, groups=groups)
print("constraint dimensions S:", constraints.dims_)
policy = ns.PolicyLearner("lwcp", scale=25).fit(X, U, constraint_model=constraints, groups=groups)
print(f"{policy.n_models_} local models")

Xt, Ut, Pit, Nt = d["X"][test], d["U"][test], d["Pi"][test], d["N"][test]
pi_hat = policy.predict(Xt)
ncpe = policy.score(Xt, Ut, Pi=Pit, N=Nt)
print(f"held-out surface {held_out}: NCPE = {ncpe:.4f}")

# On the new surface its constraint is known (here: the true N); Ñπ̃ is what the robot would do.
constrained = np.einsum("nij,nj->ni", Nt, pi_hat)
t = np.arange(len(Xt)) * 0.05
fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
for ax, j in zip(axes, [0, 3, 5]):
    ax.plot(t, Ut[:, j], label="demonstrated u = Nπ")
    ax.plot(t, constrained[:, j], "--", label="predicted Nπ̃")
    ax.set_ylabel(f"joint {j + 1} (rad/s)")
axes[0].legend(loc="upper right")
axes[0].set_title(f"wiping on a held-out surface (NCPE {ncpe:.3f})")
axes[-1].set_xlabel("time (s)")
fig.tight_layout()
fig.savefig(out, dpi=100)
print("wrote", out)
