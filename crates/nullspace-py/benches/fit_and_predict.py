"""PolicyLearner.fit on table-3.3's training data (Python) vs the CLI's learn-policy, alternating,
and the time of predicting one state.

    python3 crates/nullspace-py/benches/fit_and_predict.py [RUNS]    (from the repository root)

Training data: table-3.3 (seed 1) without the held-out surface 7 and poses 45-49, the 47 250
samples of the experiment's split. Files go to /tmp.
"""
import re, subprocess, sys, time, timeit
from pathlib import Path
import numpy as np
import nullspace as ns
exe = str(Path(__file__).resolve().parents[3] / "target" / "release" / "nullspace")
d = ns.simulate("table-3.3", seed=1)
g = d["constraint"]
train = (g != 7) & (d["pose"] < 45)
tr = {k: v[train] for k, v in d.items()}
print("training samples", train.sum())
ns.save("/tmp/t33train.npz", tr)
c = ns.ConstraintLearner("axes", dim=3).fit(tr["X"], tr["U"], groups=tr["constraint"])
c.save("/tmp/t33c.json")
proj = c.projection(tr["X"], group=tr["constraint"])
py_t, cli_t = [], []
for rep in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    t = time.perf_counter()
    p = ns.PolicyLearner("lwcp", scale=9).fit(tr["X"], tr["U"], projections=proj)
    py_t.append(time.perf_counter() - t)
    out = subprocess.run([exe, "learn-policy", "/tmp/t33train.npz", "--method", "lwcp", "--constraint-model",
                          "/tmp/t33c.json", "--scale", "9", "--out", "/tmp/t33p.json"], capture_output=True, text=True).stdout
    m = re.search(r"centres ([\d.]+) s, fit ([\d.]+) s", out)
    cli_t.append(float(m.group(1)) + float(m.group(2)))
    print(f"run {rep}: python fit {py_t[-1]:.3f} s, CLI centres+fit {cli_t[-1]:.3f} s", flush=True)
print(f"min: python {min(py_t):.3f} s, CLI {min(cli_t):.3f} s, ratio {min(py_t)/min(cli_t):.3f}; "
      f"median ratio {np.median(py_t)/np.median(cli_t):.3f}; models {p.n_models_}")
x = tr["X"][123].copy()
n = 2000
per = min(timeit.repeat(lambda: p.predict(x), number=n, repeat=5)) / n
print(f"predict one state: {per*1e6:.1f} µs wall per call ({p.n_models_} local models)")
best = 1e9
for _ in range(5):
    t = time.process_time()
    for _ in range(n):
        p.predict(x)
    best = min(best, (time.process_time() - t) / n)
print(f"predict one state: {best*1e6:.1f} µs CPU time per call")
