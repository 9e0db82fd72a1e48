"""Shared fixtures: the CLI binary the Python results are compared with, and simulated data."""

import os
import subprocess
from pathlib import Path

import pytest

import nullspace as ns

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def cli():
    """Runs the release binary target/release/nullspace (or $NULLSPACE_BIN) and returns stdout."""
    exe = Path(os.environ.get("NULLSPACE_BIN", ROOT / "target" / "release" / "nullspace"))
    if not exe.is_file():
        pytest.fail(f"{exe} not found: run `cargo build --release` first (or set NULLSPACE_BIN)")

    def run(*args, ok=True):
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if ok:
            assert r.returncode == 0, f"nullspace {' '.join(map(str, args))}: {r.stderr}"
            return r.stdout
        return r

    return run


@pytest.fixture(scope="session")
def t32():
    """Table 3.2's wiping data (1 200 samples, 8 surfaces), seed 1, with ground truth."""
    return ns.simulate("table-3.2", seed=1)


@pytest.fixture(scope="session")
def t32_file(tmp_path_factory, t32):
    """The same data as a Dataset .npz file."""
    path = tmp_path_factory.mktemp("data") / "t32.npz"
    ns.save(path, t32)
    return path
