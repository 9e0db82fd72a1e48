"""The package as a user meets it: docs, help, stubs, the README's example, the example script,
the GIL released and Ctrl-C during a long fit."""

import ast
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

import nullspace as ns

ROOT = Path(__file__).resolve().parents[3]
PUBLIC = ["simulate", "load", "save", "learn", "reproduce", "ConstraintLearner", "PolicyLearner", "Bundle"]


def test_every_public_name_is_documented():
    assert ns.__doc__ and "ConstraintLearner" in ns.__doc__
    for name in PUBLIC:
        obj = getattr(ns, name)
        assert obj.__doc__ and len(obj.__doc__) > 80, name
        if isinstance(obj, type):
            for m in [m for m in vars(obj) if not m.startswith("_")]:
                assert getattr(obj, m).__doc__, f"{name}.{m}"


def test_help_reads_like_the_cli_help(cli):
    import pydoc

    text = pydoc.render_doc(ns.PolicyLearner, renderer=pydoc.plaintext)
    cli_help = cli("learn-policy", "--help")
    for option in ["scale", "centres", "var", "normalised_weights", "initial_centres", "min_weight", "rtol", "ridge", "seed"]:
        assert option in text, option
        assert "--" + option.replace("_", "-") in cli_help, option
    assert "eq. 3.28" in text and "lwcp" in text and "Parameters" in text
    assert "features" in pydoc.render_doc(ns.ConstraintLearner, renderer=pydoc.plaintext)


def test_type_stubs_cover_the_public_names():
    stub = Path(ns.__file__).with_name("__init__.pyi")
    assert stub.is_file(), f"no stub at {stub}"
    assert stub.with_name("py.typed").is_file()
    tree = ast.parse(stub.read_text())
    names = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert set(PUBLIC) <= names
    for cls in [n for n in tree.body if isinstance(n, ast.ClassDef)]:
        methods = {m.name for m in cls.body if isinstance(m, ast.FunctionDef)}
        real = {m for m in vars(getattr(ns, cls.name)) if not m.startswith("_")}
        assert real <= methods, (cls.name, real - methods)


def test_readme_example_runs_as_written(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "constraint.json").is_file() and (tmp_path / "policy.json").is_file()


def test_example_script_simulates_learns_predicts_and_plots(tmp_path):
    out = tmp_path / "wiping.png"
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "python" / "wiping.py"), str(out)],
                       capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert "NCPE" in r.stdout
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


BIG = """
import signal, sys, nullspace as ns
# A shell's background job inherits SIGINT ignored, and Python then keeps it ignored: install
# Python's own handler, as an interactive session has it.
signal.signal(signal.SIGINT, signal.default_int_handler)
d = ns.simulate("table-3.3", seed=1)
print("fitting", flush=True)
ns.PolicyLearner("lwcc", scale=9, rtol=1e-3).fit(d["X"], d["U"])
print("done", flush=True)
"""


def test_a_long_fit_releases_the_gil():
    d = ns.simulate("table-3.3", seed=1, poses=10)
    thread = threading.Thread(target=lambda: ns.PolicyLearner("lwcc", scale=9).fit(d["X"], d["U"]))
    start = time.perf_counter()
    thread.start()
    ticks = 0
    while thread.is_alive():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.perf_counter() - start
    # the main thread ran throughout the fit (with the GIL held it would wait for the whole fit)
    # (a held GIL gives a tick or two; 50 per second leaves room for a loaded machine's sleeps)
    assert elapsed > 0.3 and ticks > elapsed * 50, (elapsed, ticks)


def test_ctrl_c_interrupts_a_long_fit():
    p = subprocess.Popen([sys.executable, "-c", BIG], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "fitting"
    time.sleep(0.2)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    waited = time.perf_counter() - sent
    assert "done" not in out, "the fit ended before the signal: make it longer"
    assert p.returncode != 0 and "KeyboardInterrupt" in err, err
    # the fit stops at its next tick: well under a second on an idle machine; the bound leaves
    # room for a loaded one (the fit alone runs for several seconds, and did not finish)
    assert waited < 5.0, waited
