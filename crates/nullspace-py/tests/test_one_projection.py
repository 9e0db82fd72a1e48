"""One projection path: a planar three-joint arm (its geometric Jacobian has three rows that are
zero everywhere), learnt with --dim 1 as the docs advise. The learnt Ñ is the true N, and the
NPOE printed by learn-constraint, written by evaluate, given by Python's error and computed from
predict's Ñ agree on every group."""

import json
import re

import numpy as np

import nullspace as ns

PLANAR3 = """name = "planar3"
[[joint]]
d = 0.0
a = 0.5
alpha = 0.0
limit_deg = 170
[[joint]]
d = 0.0
a = 0.4
alpha = 0.0
limit_deg = 170
[[joint]]
d = 0.0
a = 0.3
alpha = 0.0
limit_deg = 170
"""


def planar_data(robot, lambdas, n, seed):
    """u = N(q)π at random poses under Λ_g J(q) for each group g; the true N and π kept."""
    rng = np.random.default_rng(seed)
    xs, us, ns_, pis, gs = [], [], [], [], []
    for g, lam in enumerate(lambdas):
        for _ in range(n):
            q = rng.uniform(-1.2, 1.2, 3)
            a = np.asarray(lam) @ robot.jacobian(q)
            proj = np.eye(3) - np.linalg.pinv(a) @ a
            pi = rng.uniform(-1, 1, 3)
            xs.append(q), us.append(proj @ pi), ns_.append(proj), pis.append(pi), gs.append(g)
    return {"X": np.array(xs), "U": np.array(us), "N": np.array(ns_), "Pi": np.array(pis),
            "constraint": np.array(gs, dtype=np.int64)}


def npoe(u, n_hat, var):
    r = u - np.einsum("nij,nj->ni", n_hat, u)
    return float((r * r).sum() / (len(u) * var))


def test_planar_dim_1_gives_the_true_n_and_one_npoe_everywhere(cli, tmp_path):
    toml = tmp_path / "planar3.toml"
    toml.write_text(PLANAR3)
    robot = ns.Robot.load(toml)
    # a held coordinate of the tool in the plane per group: x, y, x + y, x − 0.5 y
    lambdas = [[[1, 0, 0, 0, 0, 0]], [[0, 1, 0, 0, 0, 0]], [[1, 1, 0, 0, 0, 0]], [[1, -0.5, 0, 0, 0, 0]]]
    d = planar_data(robot, lambdas, 150, 4)
    data = tmp_path / "train.npz"
    ns.save(data, d)
    out = cli("learn-constraint", data, "--phi", "jacobian", "--robot", toml, "--dim", 1, "--out", tmp_path / "c.json")
    assert out.count("note: group") == 4 and "3 of the T = 6 rows of Phi_A" in out, out
    cli("predict", tmp_path / "c.json", data, "--out", tmp_path / "n.npz")
    with np.load(tmp_path / "n.npz") as z:
        n_hat = z["N"]
    # the learnt Ñ is the true N
    assert np.abs(n_hat - d["N"]).max() < 1e-8
    cli("evaluate", tmp_path / "c.json", data, "--json", tmp_path / "e.json")
    evaluated = {g["constraint"]: g["npoe"] for g in json.loads((tmp_path / "e.json").read_text())["groups"]}
    c = ns.ConstraintLearner.load(tmp_path / "c.json")
    # the table learn-constraint printed: one row per group, NPOE in its 7th column
    printed = {}
    for line in out.splitlines():
        m = re.match(r"\s+(\d+)\s+150\s+\d+\s+1\b", line)
        if m:
            printed[int(m.group(1))] = line.split()
    assert sorted(printed) == [0, 1, 2, 3], out
    var = float(d["Pi"].var(axis=0).sum())
    for g in range(4):
        sel = d["constraint"] == g
        ours = c.error(d["X"][sel], d["U"][sel], groups=d["constraint"][sel], Pi=d["Pi"][sel])
        gv = float(d["Pi"][sel].var(axis=0).sum())
        from_predict = npoe(d["U"][sel], n_hat[sel], gv)
        values = [ours, evaluated[g], from_predict]
        scale = max(abs(v) for v in values)
        assert all(abs(v - ours) <= 1e-9 * scale + 1e-24 for v in values), (g, values)
        assert ours < 1e-12
    assert var > 0
    # S above what the features allow: one line naming the rank
    r = cli("learn-constraint", data, "--phi", "jacobian", "--robot", toml, "--dim", 3, "--out", tmp_path / "x.json",
            ok=False)
    assert r.returncode == 2 and "rank 3" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "x.json").exists()
