"""ROS 2 bags written by the `rosbags` package (MCAP and SQLite 3), read by `learn` as the same
samples written as ROS-bag CSV are."""

import json

import numpy as np
import pytest

import nullspace as ns

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)
JointState = TS.types["sensor_msgs/msg/JointState"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]
String = TS.types["std_msgs/msg/String"]
TFMessage = TS.types["tf2_msgs/msg/TFMessage"]
TransformStamped = TS.types["geometry_msgs/msg/TransformStamped"]
Transform = TS.types["geometry_msgs/msg/Transform"]
Vector3 = TS.types["geometry_msgs/msg/Vector3"]
Quaternion = TS.types["geometry_msgs/msg/Quaternion"]
PoseStamped = TS.types["geometry_msgs/msg/PoseStamped"]
Pose = TS.types["geometry_msgs/msg/Pose"]
Point = TS.types["geometry_msgs/msg/Point"]

JOINTS = [f"lwr_joint_{k + 1}" for k in range(7)]
START = 1_700_000_000 * 10**9
DT = 20_000_000  # 50 Hz


def stamp(ns_):
    return Time(sec=ns_ // 10**9, nanosec=ns_ % 10**9)


def demonstrations(data):
    """The joint angles of every surface's trajectory, in step order, with their stamps (ns)."""
    out = []
    for c in np.unique(data["constraint"]):
        rows = np.flatnonzero(data["constraint"] == c)
        rows = rows[np.argsort(data["step"][rows], kind="stable")]
        q = data["X"][rows, :7]
        # a little stamp jitter, so that the fits work on uneven spacing
        jitter = (np.sin(np.arange(len(rows)) * 1.7) * 2e6).astype(np.int64)
        out.append((START + np.arange(len(rows), dtype=np.int64) * DT + jitter, q, data["X"][rows, 7:9]))
    return out


SURFACE = [0.4, 0.0, 0.2]  # the origin of table 3.2's task-point frame in the base frame


def write_bag(path, storage, stamps, q, rng, tf=None, pose=None, pose_stamps=None):
    """A bag with /joint_states (joint order permuted per message, a gripper joint on some,
    big-endian CDR on some) and an unrelated /chatter topic; `tf`: surface-frame task points on
    /tf under a /tf_static surface frame; `pose`: base-frame task points on /target_pose, at
    `pose_stamps` (ns; default: the joint states')."""
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as w:
        js = w.add_connection("/joint_states", JointState.__msgtype__, typestore=TS)
        chat = w.add_connection("/chatter", String.__msgtype__, typestore=TS)
        if pose is not None:
            target = w.add_connection("/target_pose", PoseStamped.__msgtype__, typestore=TS)
        if tf is not None:
            dyn = w.add_connection("/tf", TFMessage.__msgtype__, typestore=TS)
            static = w.add_connection("/tf_static", TFMessage.__msgtype__, typestore=TS)
            origin = SURFACE
            surf = TransformStamped(
                header=Header(stamp=stamp(int(stamps[0])), frame_id="world"),
                child_frame_id="surface",
                transform=Transform(
                    translation=Vector3(x=origin[0], y=origin[1], z=origin[2]),
                    rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                ),
            )
            w.write(static, int(stamps[0]) - 1, TS.serialize_cdr(TFMessage(transforms=[surf]), TFMessage.__msgtype__))
        for i, (t, row) in enumerate(zip(stamps, q)):
            names = list(JOINTS)
            pos = list(row)
            if i % 3 == 0:
                names.append("gripper_finger")
                pos.append(0.04)
            order = rng.permutation(len(names))
            msg = JointState(
                header=Header(stamp=stamp(int(t)), frame_id=""),
                name=[names[k] for k in order],
                position=np.array([pos[k] for k in order], dtype=np.float64),
                velocity=np.array([], dtype=np.float64),
                effort=np.array([], dtype=np.float64),
            )
            raw = TS.serialize_cdr(msg, JointState.__msgtype__, little_endian=bool(i % 2 == 0))
            w.write(js, int(t) + 1_000_000, raw)
            if i % 5 == 0:
                w.write(chat, int(t) + 2_000_000, TS.serialize_cdr(String(data="hello"), String.__msgtype__))
            if tf is not None:
                c = tf[i]
                target = TransformStamped(
                    header=Header(stamp=stamp(int(t)), frame_id="surface"),
                    child_frame_id="target",
                    transform=Transform(
                        translation=Vector3(x=float(c[0]), y=float(c[1]), z=0.0),
                        rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                    ),
                )
                w.write(dyn, int(t), TS.serialize_cdr(TFMessage(transforms=[target]), TFMessage.__msgtype__))
            if pose is not None and i < len(pose):
                c = pose[i]
                ps = int(t if pose_stamps is None else pose_stamps[i])
                msg = PoseStamped(
                    header=Header(stamp=stamp(ps), frame_id="world"),
                    pose=Pose(
                        position=Point(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                        orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                    ),
                )
                w.write(target, ps + 500_000, TS.serialize_cdr(msg, PoseStamped.__msgtype__))


def write_csv(path, stamps, q, extra=None, names=("target.x", "target.y")):
    """The same samples as a ROS-bag CSV, joint names as columns (then `extra`, named `names`)."""
    cols = ["time", *JOINTS] + ([] if extra is None else list(names))
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for i, (t, row) in enumerate(zip(stamps, q)):
            vals = list(row) + ([] if extra is None else list(extra[i]))
            f.write(",".join([str(int(t))] + [repr(float(v)) for v in vals]) + "\n")


def close(a, b, path="", rtol=1e-12):
    """Recursive comparison of two JSON values, numbers to `rtol` relative."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            if k in ("file", "path"):
                continue
            close(a[k], b[k], f"{path}.{k}", rtol)
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f"{path}[{i}]", rtol)
    elif isinstance(a, float) or isinstance(b, float):
        assert abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300), f"{path}: {a} vs {b}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory, t32):
    """Table 3.2's eight surface trajectories as MCAP bags, SQLite bags and ROS-bag CSV files."""
    d = tmp_path_factory.mktemp("bags")
    rng = np.random.default_rng(7)
    out = {"mcap": [], "sqlite3": [], "csv": []}
    for k, (stamps, q, _) in enumerate(demonstrations(t32)):
        for storage in ("mcap", "sqlite3"):
            p = d / f"{storage}_{k}"
            write_bag(p, storage, stamps, q, rng)
            out[storage].append(p)
        c = d / f"demo_{k}.csv"
        write_csv(c, stamps, q)
        out["csv"].append(c)
    return out


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_learn_on_bags_equals_learn_on_the_csv(cli, tmp_path, recordings, storage):
    common = ["--robot", "lwr3", "--jacobian", "axes", "--scale", 25]
    cli("learn", *recordings["csv"], *common, "--out", tmp_path / "csv")
    out = cli("learn", *recordings[storage], "--joints", ",".join(JOINTS), *common, "--out", tmp_path / "bag")
    assert "8 groups (8 files)" in out
    for part in ["constraint.json", "policy.json"]:
        a = json.loads((tmp_path / "csv" / part).read_text())
        b = json.loads((tmp_path / "bag" / part).read_text())
        close(a, b, part)
    report = json.loads((tmp_path / "bag" / "report.json").read_text())
    assert report["files"][0]["format"] == "ros-bag"
    assert report["files"][0]["samples"] == 150
    # Python's learn goes through the same reader
    b = ns.learn(recordings[storage], joints=JOINTS, robot="lwr3", jacobian="axes", scale=25, out=tmp_path / "py")
    for part in ["constraint.json", "policy.json"]:
        assert (tmp_path / "py" / part).read_text() == (tmp_path / "bag" / part).read_text(), part
    assert b.groups == list(range(8))


def test_single_mcap_and_db3_files_are_bags(cli, tmp_path, recordings):
    bag = recordings["mcap"][0]
    single = tmp_path / "one.mcap"
    single.write_bytes(next(bag.glob("*.mcap")).read_bytes())
    db3 = tmp_path / "one.db3"
    db3.write_bytes(next(recordings["sqlite3"][0].glob("*.db3")).read_bytes())
    for f in (single, db3):
        out = cli("learn", f, "--joints", ",".join(JOINTS), "--out", tmp_path / f"m_{f.suffix[1:]}")
        assert "150 samples in 1 groups" in out


def test_bad_bags_are_one_line_errors(cli, tmp_path, recordings):
    bag = recordings["mcap"][0]
    # names that do not match
    r = cli("learn", bag, "--joints", "j1,j2", "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "none names any of the joints j1, j2" in r.stderr
    # a truncated file
    cut = tmp_path / "cut.mcap"
    data = next(bag.glob("*.mcap")).read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = cli("learn", cut, "--joints", ",".join(JOINTS), "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "truncated" in r.stderr, r.stderr
    # the default joint order is the first message's, which here has the gripper too
    r = cli("learn", bag, "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and "but not gripper_finger" in r.stderr and "--joints" in r.stderr, r.stderr
    # a topic that is not there
    r = cli("learn", bag, "--topic", "/nope", "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and "no topic /nope" in r.stderr and "/chatter" in r.stderr, r.stderr
    assert not (tmp_path / "m").exists()
    with pytest.raises(ValueError, match="none names any of the joints"):
        ns.learn([bag], joints=["j1"])


def same_bundles(a, b):
    """The constraint and policy files of bundles `a` and `b` agree to 1e-12 relative."""
    for part in ["constraint.json", "policy.json"]:
        close(json.loads((a / part).read_text()), json.loads((b / part).read_text()), part)


COMMON = ["--robot", "lwr3", "--jacobian", "axes", "--scale", 25, "--joints", ",".join(JOINTS)]


def test_task_points_from_tf_are_the_simulated_ones(cli, tmp_path, t32):
    """The wiping target on /tf (child of a /tf_static surface frame, under the base frame
    `world`) becomes two state columns after the joints: exactly the simulated target
    coordinates, with the simulated Dataset's task-point map, so that `learn-policy --model auto`
    on what `learn --data-out` read selects the task-space model it selects on the simulated
    file; the joints' velocities, hence the constraints, are those of the joints alone."""
    rng = np.random.default_rng(3)
    bags, csvs = [], []
    demos = demonstrations(t32)
    for k, (stamps, q, target) in enumerate(demos):
        bags.append(tmp_path / f"tf_{k}")
        write_bag(bags[-1], "mcap", stamps, q, rng, tf=target)
        csvs.append(tmp_path / f"tf_{k}.csv")
        write_csv(csvs[-1], stamps, q)
    cli("learn", *csvs, *COMMON[:-2], "--out", tmp_path / "csv")
    out = cli(
        "learn", *bags, *COMMON, "--task-frame", "target@surface:xy",
        "--data-out", tmp_path / "bag.npz", "--out", tmp_path / "bag",
    )
    assert "P = 9, Q = 7" in out, out
    a = json.loads((tmp_path / "csv" / "constraint.json").read_text())
    b = json.loads((tmp_path / "bag" / "constraint.json").read_text())
    assert (a.pop("p"), b.pop("p")) == (7, 9)
    close(a, b, "constraint.json")
    meta = json.loads((tmp_path / "bag" / "bundle.json").read_text())
    assert meta["state_names"] == [*JOINTS, "target.x", "target.y"]
    cli("simulate", "table-3.2", "--seed", 1, "--out", tmp_path / "sim.npz")
    read, sim = np.load(tmp_path / "bag.npz"), np.load(tmp_path / "sim.npz")
    assert np.array_equal(sim["X"], t32["X"])
    for k, (_, q, target) in enumerate(demos):
        rows = read["constraint"] == k
        assert np.array_equal(read["X"][rows, :7], q) and np.array_equal(read["X"][rows, 7:], target), k
    for key in ["task_point_columns", "task_point_origin", "task_point_axes"]:
        assert np.array_equal(read[key], sim[key]), key
    # --model auto on the bag's data selects the task-space model it selects on the simulated
    # file (whose actions are the true u = Nπ, not velocities of positions): the same class,
    # features and task-point map (the number of centres and the ridge, chosen by the
    # cross-validation on each data set, may differ)
    models = []
    for name in ["bag", "sim"]:
        p = tmp_path / f"policy-{name}.json"
        cli("learn-policy", tmp_path / f"{name}.npz", "--method", "lwcp",
            "--constraint-model", tmp_path / "bag" / "constraint.json", "--out", p)
        models.append(json.loads(p.read_text())["model"])
    assert models[0]["class"] == "task-space" and models[0]["spec"]["features"].get("point"), models[0]["spec"]
    for key in ["class", "task_points"]:
        assert models[0][key] == models[1][key], key
    same = ["features", "frame"]
    assert [models[0]["spec"].get(k) for k in same] == [models[1]["spec"].get(k) for k in same], models
    # and `learn` itself, not told to fit local models (no --scale), puts that selection into
    # the bundle: the policy learn-policy fits on the data learn read, with learn's constraints
    cli("learn", *bags, *COMMON[:4], *COMMON[6:], "--task-frame", "target@surface:xy", "--out", tmp_path / "auto")
    bundled = json.loads((tmp_path / "auto" / "policy.json").read_text())
    assert bundled["model"]["class"] == "task-space", bundled["model"]
    close(bundled, json.loads((tmp_path / "policy-bag.json").read_text()), "policy.json")
    # in the base frame (the TF root) the point is the surface origin plus its coordinates
    cli("learn", bags[0], *COMMON, "--task-frame", "target", "--data-out", tmp_path / "base.csv", "--out", tmp_path / "b")
    base = np.genfromtxt(tmp_path / "base.csv", delimiter=",", names=True)
    assert np.array_equal(base["x7"], demos[0][2][:, 0] + SURFACE[0]) and np.array_equal(base["x9"], np.full(150, SURFACE[2]))
    # a frame that is not in the tree, or not above the target: one-line errors
    r = cli("learn", bags[0], *COMMON, "--task-frame", "tool", "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "no transform to frame 'tool'" in r.stderr and "surface" in r.stderr, r.stderr
    r = cli("learn", bags[0], *COMMON, "--task-frame", "surface@target", "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and "is not above" in r.stderr, r.stderr
    assert not (tmp_path / "m").exists()


def test_task_points_from_a_pose_topic(cli, tmp_path, t32):
    """--task-topic: a geometry_msgs/msg/PoseStamped topic (base frame, header stamps half a step
    after the joint states') gives the chosen coordinates as state columns, interpolated to the
    joint-state stamps (linearly: exact for a point moving linearly); the joint states before the
    first pose are dropped and counted."""
    rng = np.random.default_rng(4)
    stamps, q, _ = demonstrations(t32)[0]
    # a point moving linearly in time, sampled at the midpoints between joint states
    mid = (stamps[:-1] + stamps[1:]) // 2
    t = (mid - mid[0]) * 1e-9
    point = np.column_stack([0.4 + 0.1 * t, -0.2 + 0.05 * t, np.full(len(t), 0.2)])
    bag = tmp_path / "pose"
    write_bag(bag, "sqlite3", stamps, q, rng, pose=point, pose_stamps=mid)
    out = cli(
        "learn", bag, *COMMON, "--task-topic", "/target_pose:xz",
        "--data-out", tmp_path / "d.npz", "--json", tmp_path / "r.json", "--out", tmp_path / "bag",
    )
    assert "P = 9, Q = 7" in out, out
    d = np.load(tmp_path / "d.npz")
    # joint states from the second (after the first pose) to the last but one (before the last)
    kept = stamps[1:-1]
    s = (kept - mid[0]) * 1e-9
    assert np.array_equal(d["X"][:, :7], q[1:-1])
    np.testing.assert_allclose(d["X"][:, 7], 0.4 + 0.1 * s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["X"][:, 8], np.full(len(s), 0.2), rtol=0, atol=1e-12)
    assert np.array_equal(d["task_point_axes"], [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["files"][0]["untimed"] == 2, report["files"][0]
    meta = json.loads((tmp_path / "bag" / "bundle.json").read_text())
    assert meta["state_names"] == [*JOINTS, "/target_pose.x", "/target_pose.z"]
    r = cli("learn", bag, *COMMON, "--task-topic", "/nope", "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and "task topic /nope is not in the bag" in r.stderr, r.stderr
    r = cli("learn", bag, *COMMON, "--task-topic", "/chatter", "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and "holds std_msgs/msg/String messages" in r.stderr, r.stderr


def test_split_on_gap_gives_the_demonstrations_of_separate_files(cli, tmp_path, t32):
    """Two bags each holding four surfaces' trajectories one after another, 2 s apart: with
    --split-on-gap 1 they are the eight demonstrations of eight CSV files; without, two."""
    rng = np.random.default_rng(5)
    demos = demonstrations(t32)
    bags, csvs = [], []
    for b in range(2):
        stamps, qs = [], []
        for k in range(4 * b, 4 * b + 4):
            s, q, _ = demos[k]
            if stamps:
                s = s - s[0] + stamps[-1][-1] + 2 * 10**9
            stamps.append(s)
            qs.append(q)
            csvs.append(tmp_path / f"piece_{k}.csv")
            write_csv(csvs[-1], s, q)
        bags.append(tmp_path / f"bag_{b}")
        write_bag(bags[-1], "mcap" if b == 0 else "sqlite3", np.concatenate(stamps), np.concatenate(qs), rng)
    cli("learn", *csvs, *COMMON[:-2], "--out", tmp_path / "csv")
    out = cli("learn", *bags, *COMMON, "--split-on-gap", 1, "--out", tmp_path / "bag")
    assert "1200 samples in 8 groups (8 files)" in out, out
    same_bundles(tmp_path / "csv", tmp_path / "bag")
    meta = json.loads((tmp_path / "bag" / "bundle.json").read_text())
    assert [g["file"] for g in meta["groups"]][:2] == [f"{bags[0]} [1/4]", f"{bags[0]} [2/4]"], meta["groups"]
    # a gap longer than every pause: one demonstration per bag (where one trajectory ends and
    # the next begins, the positions jump: those rows are dropped as glitches)
    out = cli("learn", *bags, *COMMON, "--split-on-gap", 3, "--out", tmp_path / "whole")
    assert "in 2 groups (2 files)" in out, out
    r = cli("learn", bags[0], *COMMON, "--split-on-gap", 0, "--out", tmp_path / "m", ok=False)
    assert r.returncode == 2 and "--split-on-gap must be a positive number" in r.stderr, r.stderr
