"""simulate, load, save: the same data as the CLI, bit for bit, in both file formats."""

import numpy as np
import pytest

import nullspace as ns

NAMES = ["X", "U", "U_full", "Pi", "N", "Phi_A", "constraint", "pose", "trajectory", "step"]


def assert_same(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k].dtype == b[k].dtype, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_simulate_equals_the_cli_bit_for_bit(cli, tmp_path):
    f = tmp_path / "d.npz"
    cli("simulate", "fig-3.8", "--seed", 5, "--noise", 2, "--noise-kind", "observation", "--poses", 2, "--out", f)
    d = ns.simulate("fig-3.8", seed=5, noise=2, noise_kind="observation", poses=2)
    assert_same(d, ns.load(f))
    assert sorted(d) == sorted(NAMES)
    n = len(d["X"])
    assert d["X"].shape == (n, 7) and d["N"].shape == (n, 7, 7) and d["Phi_A"].shape == (n, 6, 7)
    assert d["constraint"].dtype == np.int64


def test_simulate_options_reach_the_library():
    d = ns.simulate("table-3.2", seed=2, constraints=3, steps=10)
    assert len(d["X"]) == 30 and sorted(set(d["constraint"])) == [0, 1, 2]
    # noise enters: same seed, different data
    assert not np.array_equal(ns.simulate("table-3.2", seed=2, constraints=3, steps=10, noise=5)["U"], d["U"])


@pytest.mark.parametrize("ext", ["npz", "csv"])
def test_save_load_round_trip_and_the_cli_reads_it(cli, tmp_path, t32, ext):
    f = tmp_path / f"d.{ext}"
    ns.save(f, t32)
    # a CSV file has no place for the task-point map (an .npz keeps it)
    want = t32 if ext == "npz" else {k: v for k, v in t32.items() if k not in ns.TASK_POINT_KEYS}
    assert_same(ns.load(f), want)
    out = cli("learn-constraint", f, "--phi", "axes", "--out", tmp_path / "c.json")
    assert "1200 samples, 8 group(s)" in out


def test_save_takes_a_minimal_dict_and_float32(tmp_path):
    x = np.arange(12, dtype=np.float32).reshape(6, 2)
    ns.save(tmp_path / "m.csv", {"X": x, "U": x[:, ::-1].copy()})
    back = ns.load(tmp_path / "m.csv")
    np.testing.assert_array_equal(back["X"], x.astype(np.float64))
    assert list(back["constraint"]) == [0] * 6
