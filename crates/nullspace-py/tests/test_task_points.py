"""The task-point map of a Dataset file (`task_point_columns`, `task_point_origin`,
`task_point_axes`) through Python: `load` returns it as numpy reads the file, `save` writes it,
`subset` keeps it (`PolicyLearner.fit(task_points=...)` takes it: test_sklearn's
test_defaults_equal_the_cli checks that the selected model is then the CLI's)."""


import numpy as np
import pytest

import nullspace as ns

KEYS = ("task_point_columns", "task_point_origin", "task_point_axes")


def test_load_save_and_subset_keep_the_task_point_map(cli, tmp_path):
    path = tmp_path / "t32.npz"
    cli("simulate", "table-3.2", "--seed", "3", "--out", path)
    raw = np.load(path)
    assert all(k in raw.files for k in KEYS)
    d = ns.load(path)
    for k in raw.files:
        np.testing.assert_array_equal(d[k], raw[k], err_msg=k)
    np.testing.assert_array_equal(d["task_point_columns"], [7, 8])
    again = tmp_path / "again.npz"
    ns.save(again, d)
    back = np.load(again)
    assert sorted(back.files) == sorted(raw.files)
    for k in raw.files:
        np.testing.assert_array_equal(back[k], raw[k], err_msg=k)
    # the simulator's dict holds the same map
    sim = ns.simulate("table-3.2", seed=3)
    for k in KEYS:
        np.testing.assert_array_equal(sim[k], raw[k], err_msg=k)
    # per-sample arrays are sliced, the map is kept
    part = ns.subset(d, np.flatnonzero(d["constraint"] == 2))
    assert len(part["X"]) == np.sum(d["constraint"] == 2)
    for k in KEYS:
        np.testing.assert_array_equal(part[k], d[k], err_msg=k)
    ns.save(tmp_path / "part.npz", part)
    # a map that does not fit the states, or half a map, is one ValueError
    bad = dict(d, task_point_columns=np.array([7.0, 9.0]))
    with pytest.raises(ValueError, match="column 9"):
        ns.save(tmp_path / "bad.npz", bad)
    half = {k: v for k, v in d.items() if k != "task_point_axes"}
    with pytest.raises(ValueError, match="come together"):
        ns.save(tmp_path / "bad.npz", half)
    assert not (tmp_path / "bad.npz").exists()
