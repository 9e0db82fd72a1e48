"""nullspace.Robot against Pinocchio on the URDFs example-robot-data ships (Panda, UR5), and its
errors on bad files."""

import importlib.metadata
import json

import numpy as np
import pinocchio as pin
import pytest

import nullspace as ns

POSES = 1000


def shipped(path):
    """A URDF of the example-robot-data package (installed as a cmeel wheel)."""
    dist = importlib.metadata.distribution("example-robot-data")
    p = dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{path}")
    assert p.is_file(), p
    return str(p)


@pytest.mark.parametrize(
    "urdf, tip",
    [
        ("panda_description/urdf/panda.urdf", "panda_hand"),
        ("ur_description/urdf/ur5_robot.urdf", "tool0"),
        ("ur_description/urdf/ur5_robot.urdf", "ee_link"),
    ],
)
def test_kinematics_match_pinocchio(urdf, tip):
    path = shipped(urdf)
    ours = ns.Robot.load(path, tip=tip)
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    frame = model.getFrameId(tip)
    assert frame < len(model.frames), tip
    # our joints in Pinocchio's configuration vector, by name; its other joints (the Panda's
    # fingers) stay at their neutral value and do not move the tip
    idx = [model.joints[model.getJointId(n)].idx_q for n in ours.joint_names]
    vidx = [model.joints[model.getJointId(n)].idx_v for n in ours.joint_names]
    limits = ours.limits
    assert limits.shape == (ours.dof, 2)
    np.testing.assert_array_equal(limits[:, 0], model.lowerPositionLimit[idx])
    np.testing.assert_array_equal(limits[:, 1], model.upperPositionLimit[idx])
    rng = np.random.default_rng(25)
    worst = [0.0, 0.0, 0.0]
    for _ in range(POSES):
        q = rng.uniform(limits[:, 0], limits[:, 1])
        qp = pin.neutral(model)
        qp[idx] = q
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        placement = data.oMf[frame]
        # LOCAL_WORLD_ALIGNED: the frame origin's velocity and the angular velocity, both along
        # the world (base) axes — the geometric Jacobian, linear rows first
        jac = pin.computeFrameJacobian(model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)[:, vidx]
        position, rotation = ours.forward(q)
        assert position.shape == (3,) and rotation.shape == (3, 3)
        j = ours.jacobian(q)
        assert j.shape == (6, ours.dof)
        worst[0] = max(worst[0], np.abs(position - placement.translation).max())
        worst[1] = max(worst[1], np.abs(rotation - placement.rotation).max())
        worst[2] = max(worst[2], np.abs(j - jac).max())
    assert max(worst) < 1e-10, f"position, rotation, Jacobian off by {worst}"


def test_presets_and_names():
    panda = ns.Robot.load("panda")
    assert panda.dof == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    lwr = ns.Robot.load("lwr3")
    assert lwr.joint_names[2] == "lwr_e1_joint"
    np.testing.assert_allclose(lwr.limits[:, 1], np.radians([170, 120, 170, 120, 170, 120, 170]))
    # the shipped Panda preset is example-robot-data's chain to panda_hand
    full = ns.Robot.load(shipped("panda_description/urdf/panda.urdf"), tip="panda_hand")
    q = np.linspace(-0.5, 0.5, 7)
    for a, b in zip(panda.forward(q), full.forward(q)):
        np.testing.assert_array_equal(a, b)


def test_bad_input_raises_value_error(tmp_path):
    path = shipped("panda_description/urdf/panda.urdf")
    with pytest.raises(ValueError, match="no link named 'hand'"):
        ns.Robot.load(path, tip="hand")
    with pytest.raises(ValueError, match="--tip"):
        ns.Robot.load(path)  # the two fingers end equally long chains
    text = open(path).read()
    bad = tmp_path / "nolimit.urdf"
    bad.write_text(text.replace('<limit effort="87.0" lower="-2.8973" upper="2.8973" velocity="2.175"/>', "", 1))
    with pytest.raises(ValueError, match="no <limit"):
        ns.Robot.load(bad, tip="panda_hand")
    big = tmp_path / "big.urdf"
    links = "".join(f'<link name="l{i}"/>' for i in range(10_001))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(10_000)
    )
    big.write_text(f'<robot name="big">{links}{joints}</robot>')
    with pytest.raises(ValueError, match="more than 1000"):
        ns.Robot.load(big)
    robot = ns.Robot.load("ur5")
    with pytest.raises(ValueError):
        robot.forward(np.zeros(5))
    with pytest.raises(ValueError):
        robot.jacobian(np.full(6, np.nan))


def test_an_arm_nullspace_does_not_ship_wipes_in_its_derived_scene(cli, tmp_path):
    """The UFactory xArm 7 from example-robot-data (a URDF with no preset scene): `demo` derives
    a scene, simulates wiping from its ready pose under random surfaces, learns each constraint
    and reproduces the behaviour; the true policy wipes the held-out surface and most of the
    demonstrated ones, and the constraints are learnt to rounding (principal angle to the true
    Λ, whose row space Pinocchio-checked kinematics define)."""
    urdf = shipped("xarm_description/urdf/xarm7.urdf")
    out = tmp_path / "xarm"
    text = cli("demo", "--robot", urdf, "--out", out, "--no-plots", "--seed", "2")
    report = json.loads((out / "report.json").read_text())
    arm = ns.Robot.load(urdf)
    assert report["setting"]["robot"] == arm.name
    start = np.array(report["setting"]["start_pose"])
    limits = arm.limits
    assert start.shape == (7,) and np.all(start >= limits[:, 0]) and np.all(start <= limits[:, 1])
    assert all(c["subspace_error"] < 1e-5 for c in report["constraints"]), report["constraints"]
    rep = report["reproduction"]
    assert rep["rollouts"][0]["policy"] == "true" and rep["rollouts"][0]["metrics"]["wipes"], text
    shown = len(report["constraints"])
    assert rep["control_true_wiping"] >= (shown + 1) // 2, rep["control_true_wiping"]
