"""Writes the fuzzer's two bag seeds, joints.mcap and joints.db3, with the `rosbags` package (run
once, from this directory: `python make_bags.py`; the files are kept in the repository): 40
JointState messages of a 7-joint arm at 50 Hz (joint order permuted per message, big-endian CDR on
every other one), a /tf target frame under a /tf_static surface frame, and an unrelated topic."""

import pathlib
import shutil
import tempfile

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
JOINTS = [f"joint{k + 1}" for k in range(7)]
START = 1_700_000_000 * 10**9


def stamp(ns):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def frame(parent, child, t, x, y, z):
    return T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )


def write(path, plugin):
    rng = np.random.default_rng(0)
    tf_type = "tf2_msgs/msg/TFMessage"
    with Writer(path, version=8, storage_plugin=plugin) as w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=TS)
        chat = w.add_connection("/chatter", "std_msgs/msg/String", typestore=TS)
        dyn = w.add_connection("/tf", tf_type, typestore=TS)
        static = w.add_connection("/tf_static", tf_type, typestore=TS)
        msg = T[tf_type](transforms=[frame("world", "surface", START, 0.4, 0.0, 0.2)])
        w.write(static, START - 1, TS.serialize_cdr(msg, tf_type))
        for i in range(40):
            t = START + i * 20_000_000
            order = rng.permutation(7)
            q = np.sin(0.1 * i + np.arange(7))
            m = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=""),
                name=[JOINTS[k] for k in order],
                position=q[order],
                velocity=np.array([], dtype=np.float64),
                effort=np.array([], dtype=np.float64),
            )
            w.write(js, t, TS.serialize_cdr(m, "sensor_msgs/msg/JointState", little_endian=i % 2 == 0))
            msg = T[tf_type](transforms=[frame("surface", "target", t, 0.1 * np.cos(i), 0.1 * np.sin(i), 0.0)])
            w.write(dyn, t, TS.serialize_cdr(msg, tf_type))
            if i % 10 == 0:
                w.write(chat, t, TS.serialize_cdr(T["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))


here = pathlib.Path(__file__).resolve().parent
for plugin, ext in [(StoragePlugin.MCAP, "mcap"), (StoragePlugin.SQLITE3, "db3")]:
    with tempfile.TemporaryDirectory() as d:
        bag = pathlib.Path(d) / "bag"
        write(bag, plugin)
        (storage,) = bag.glob(f"*.{ext}")
        shutil.copyfile(storage, here / f"joints.{ext}")
