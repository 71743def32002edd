"""Robot loading and dynamics: closed forms against Pinocchio, payloads, refusals."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from tolerances import assert_within_rounding, rounding_tolerance

from smnn_pin.exceptions import (
    ConfigurationError,
    FrameNameError,
    JointNameError,
    RobotNotFoundError,
    ShapeError,
    UnsupportedModelError,
    URDFError,
)
from smnn_pin.robot import Payload, example_robot_data_arms, load_robot, shipped_robots

L1 = L2 = 1.0
M1, M2 = 0.8, 2.3
G0 = 9.8
N_STATES = 100

INERTIAL = (
    "<inertial><origin xyz='0 0 0'/><mass value='1.5'/>"
    "<inertia ixx='0.01' ixy='0' ixz='0' iyy='0.01' iyz='0' izz='0.01'/></inertial>"
)


def closed_form(q, v, m2=M2, m1=M1, l1=L1, l2=L2, g=G0):
    """SPEC Eq. 29/30: M(q), Vm(q, q') q' and G(q) of the paper's arm."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = l2**2 * m2 + l1**2 * (m1 + m2) + 2 * l1 * l2 * m2 * c2
    m12 = l2**2 * m2 + l1 * l2 * m2 * c2
    mass = np.array([[m11, m12], [m12, l2**2 * m2]])
    coriolis = np.array(
        [-2 * l1 * l2 * m2 * s2 * (v[0] * v[1] + 0.5 * v[1] ** 2), m2 * l1 * l2 * s2 * v[0] ** 2]
    )
    gravity = np.array(
        [
            (m1 + m2) * l1 * g * np.cos(q[0]) + m2 * l2 * g * np.cos(q[0] + q[1]),
            m2 * l2 * g * np.cos(q[0] + q[1]),
        ]
    )
    return mass, coriolis, gravity


def assert_recursion(actual, expected, nv, scale=None, cond=1.0):
    """Equal to the rounding of Pinocchio's recursions over nv joints (n = 10 nv) on ``scale``.

    Default scale: the expected values' largest magnitude (a closed form of the same size).
    """
    scale = np.abs(expected).max() if scale is None else scale
    assert_within_rounding(actual, expected, n=10 * nv, scale=scale, cond=cond)


def random_states(rng, n=N_STATES, nv=2, vmax=3.0):
    return [(rng.uniform(-np.pi, np.pi, nv), rng.uniform(-vmax, vmax, nv)) for _ in range(n)]


# ------------------------------------------------------------- closed form
@pytest.mark.parametrize("payload, m2", [(None, M2), (Payload(1.0, "tip2"), M2 + 1.0)])
def test_two_link_equals_closed_form(two_link, rng, payload, m2):
    robot = two_link.copy()
    robot.set_payload(payload)
    for q, v in random_states(rng):
        mass, coriolis, gravity = closed_form(q, v, m2=m2)
        assert_recursion(robot.mass_matrix(q), mass, 2)
        assert_recursion(robot.gravity(q), gravity, 2)
        # a difference of two recursions: rounds on their scale, not on the Coriolis term's
        scale = np.abs(robot.nle(q, v)).max() + np.abs(gravity).max()
        assert_recursion(robot.nle(q, v) - robot.gravity(q), coriolis, 2, scale=scale)


def test_payload_is_not_an_m1_change(two_link, rng):
    """The payload sits on link 2: the closed form with m1 + 1 must NOT match."""
    robot = two_link.copy()
    robot.set_payload(Payload(1.0, "tip2"))
    q, _ = random_states(rng, 1)[0]
    wrong, _, _ = closed_form(q, np.zeros(2), m1=M1 + 1.0)
    assert np.linalg.norm(robot.mass_matrix(q) - wrong) > 0.1


def test_payload_offset_moves_the_mass_along_link2(two_link, rng):
    """1 kg at 0.5 m past tip2 (1.5 m from joint 2): G and M22 of two point masses on link 2."""
    robot = two_link.copy()
    robot.set_payload(Payload(1.0, "tip2", offset=(0.5, 0.0, 0.0)))
    for q, _ in random_states(rng, 20):
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        moment2 = M2 * L2 + 1.0 * 1.5  # first moment of link 2's masses about joint 2
        expected_g = np.array([(M1 + M2 + 1.0) * L1 * G0 * c1 + moment2 * G0 * c12, moment2 * G0 * c12])
        assert_recursion(robot.gravity(q), expected_g, 2)
        assert_recursion(robot.mass_matrix(q)[1, 1], M2 * L2**2 + 1.0 * 1.5**2, 2)


def test_clear_payload_restores_the_original(two_link, rng):
    robot = two_link.copy()
    states = random_states(rng, 10)
    before = [(robot.mass_matrix(q), robot.nle(q, v)) for q, v in states]
    robot.set_payload(Payload(1.0, "tip2"))
    robot.set_payload(Payload(2.0, "tip2"))  # replaces, does not accumulate
    q, _ = states[0]
    assert_recursion(robot.mass_matrix(q)[1, 1], (M2 + 2.0) * L2**2, 2)
    robot.clear_payload()
    assert robot.payload is None
    for (q, v), (mass, nle) in zip(states, before):  # the original inertias restored: the same bits
        np.testing.assert_array_equal(robot.mass_matrix(q), mass)
        np.testing.assert_array_equal(robot.nle(q, v), nle)
    assert_within_rounding(robot.total_mass(), M1 + M2, n=2, scale=M1 + M2)


def test_set_payload_none_removes_it(two_link):
    robot = two_link.copy()
    robot.set_payload(Payload(1.0, "tip2"))
    robot.set_payload(None)
    assert robot.payload is None
    assert_recursion(robot.mass_matrix(np.zeros(2))[1, 1], M2, 2, scale=M2 + 1.0)


def test_copies_are_independent(two_link):
    true = two_link.copy()
    true.set_payload(Payload(1.0, "tip2"))
    q = np.array([0.3, -0.4])
    assert two_link.payload is None
    # M22 = m2 l2^2 (+ the payload's): CRBA over 2 joints
    assert_recursion(two_link.mass_matrix(q)[1, 1], M2, 2, scale=M2 + 1.0)
    again = true.copy()
    assert again.payload == Payload(1.0, "tip2")
    assert_recursion(again.mass_matrix(q)[1, 1], M2 + 1.0, 2)
    again.clear_payload()  # the copy kept the payload-free originals
    assert_recursion(again.mass_matrix(q)[1, 1], M2, 2, scale=M2 + 1.0)
    assert_recursion(true.mass_matrix(q)[1, 1], M2 + 1.0, 2)


def test_bad_payload_changes_nothing(two_link):
    robot = two_link.copy()
    robot.set_payload(Payload(1.0, "tip2"))
    with pytest.raises(FrameNameError) as err:
        robot.set_payload(Payload(1.0, "tip3"))
    assert str(err.value) == f'Frame "tip3" is not a frame of the model; frames are {robot.frame_names}'
    assert err.value.valid == robot.frame_names
    with pytest.raises(ConfigurationError, match=r"^Payload mass must be finite and >= 0, got -1.0$"):
        robot.set_payload(Payload(-1.0, "tip2"))
    with pytest.raises(ConfigurationError, match=r"^Payload mass must be finite and >= 0, got nan$"):
        robot.set_payload(Payload(float("nan"), "tip2"))
    with pytest.raises(ShapeError, match=r"^Expected payload offset to have shape \(3,\) but got \(2,\)$"):
        robot.set_payload(Payload(1.0, "tip2", offset=(0.0, 0.0)))  # type: ignore[arg-type]
    assert robot.payload == Payload(1.0, "tip2")
    assert_recursion(robot.mass_matrix(np.zeros(2))[1, 1], M2 + 1.0, 2)


# --------------------------------------------------------------- dynamics
def test_mass_matrix_symmetric_positive_definite(two_link, ur5, rng):
    for robot in (two_link, ur5):
        for _ in range(20):
            mass = robot.mass_matrix(pin.randomConfiguration(robot.model))
            np.testing.assert_array_equal(mass, mass.T)  # the lower triangle is a copy of the upper: exact
            # positive definite by physics, its smallest eigenvalue far above eigh's rounding (n eps |M|)
            assert np.linalg.eigvalsh(mass).min() > 0


@pytest.mark.parametrize("name", ["two_link", "ur5"])
def test_aba_equals_solve_mass_nle(name, request, rng):
    robot = request.getfixturevalue(name)
    for _ in range(50):
        q = pin.randomConfiguration(robot.model)
        v = rng.uniform(-2, 2, robot.nv)
        tau = rng.uniform(-50, 50, robot.nv)
        mass = robot.mass_matrix(q)
        expected = np.linalg.solve(mass, tau - robot.nle(q, v))
        # ABA vs a solve: both amplify the torques' rounding by cond(M), on accelerations of the
        # size of M^-1 tau and M^-1 nle
        scale = (
            np.abs(np.linalg.solve(mass, tau)).max() + np.abs(np.linalg.solve(mass, robot.nle(q, v))).max()
        )
        assert_recursion(robot.aba(q, v, tau), expected, robot.nv, scale=scale, cond=np.linalg.cond(mass))


def test_gravity_is_nle_at_rest_and_energy_gradient(ur5, rng):
    """G(q) = nle(q, 0) = dV/dq (central differences of the potential energy)."""
    for _ in range(10):
        q = pin.randomConfiguration(ur5.model)
        assert_recursion(ur5.gravity(q), ur5.nle(q, np.zeros(ur5.nv)), ur5.nv)  # two RNEA paths
        step = 1e-4
        grad = np.array(
            [
                (ur5.potential_energy(q + step * d) - ur5.potential_energy(q - step * d)) / (2 * step)
                for d in np.eye(ur5.nv)
            ]
        )
        # a central difference: the potential's rounding (|V| <= m g reach, reach < 1 m) over 2 step,
        # and truncation step^2 / 6 |V'''| with |V'''| <= m g reach as well
        v_scale = ur5.total_mass() * 9.81 * 1.0
        tol = rounding_tolerance(n=10 * ur5.nv, scale=v_scale / step) + step**2 / 6 * v_scale
        np.testing.assert_allclose(ur5.gravity(q), grad, rtol=0, atol=tol)


def test_kinetic_energy_is_half_vMv(ur5, rng):
    q = pin.randomConfiguration(ur5.model)
    v = rng.uniform(-1, 1, ur5.nv)
    mass = ur5.mass_matrix(q)
    # two paths (Pinocchio's energy vs CRBA and two products), on terms |v| |M| |v|
    scale = np.abs(v).max() ** 2 * np.abs(mass).sum()
    assert_recursion(ur5.kinetic_energy(q, v), 0.5 * v @ mass @ v, ur5.nv, scale=scale)


def test_two_link_geometry_and_sidecar(two_link):
    assert two_link.joint_names == ["joint1", "joint2"]
    assert two_link.end_effector == "tip2"
    np.testing.assert_array_equal(two_link.model.gravity.linear, [0.0, 0.0, -9.8])  # the sidecar's, as read
    # q measured from the horizontal, positive upwards: tip at (cos q1 + cos(q1+q2), sin q1 + sin(q1+q2)).
    q = np.array([0.4, 0.7])
    x, _, z = two_link.frame_position(q)
    assert_recursion([x, z], [np.cos(0.4) + np.cos(1.1), np.sin(0.4) + np.sin(1.1)], 2, scale=2.0)
    assert_within_rounding(two_link.total_mass(), M1 + M2, n=2, scale=M1 + M2)
    assert "two_link_wai2003" in shipped_robots()


def test_prismatic_joint_closed_form(write_urdf):
    """A 1.5 kg slider along z: M = m, G = m g, q'' = tau / m - g."""
    path = write_urdf(
        "slider",
        "<robot name='slider'><link name='base'/><link name='carriage'>" + INERTIAL + "</link>"
        "<joint name='lift' type='prismatic'><parent link='base'/><child link='carriage'/>"
        "<axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='100' velocity='1'/></joint></robot>",
    )
    robot = load_robot(path)
    assert (robot.nq, robot.nv, robot.joint_types) == (1, 1, ["JointModelPZ"])
    q = np.array([0.3])
    assert_recursion(robot.mass_matrix(q)[0, 0], 1.5, 1)
    assert_recursion(robot.gravity(q)[0], 1.5 * 9.81, 1)
    assert_recursion(robot.aba(q, np.zeros(1), np.array([3.0]))[0], 3.0 / 1.5 - 9.81, 1, scale=9.81 + 2.0)
    lower, upper = robot.coordinate_limits()
    assert (lower[0], upper[0]) == (-1.0, 1.0)


# ------------------------------------------------------------- continuous
def test_continuous_joints_from_example_robot_data():
    robot = load_robot("double_pendulum_continuous")
    assert (robot.nq, robot.nv) == (4, 2)
    assert robot.joint_types == ["JointModelRUBX", "JointModelRUBX"]
    assert not robot.is_euclidean
    theta = np.array([0.3, -2.0])
    q = robot.coords_to_config(theta)
    # cos and sin of the angles, atan2 back: a few roundings on the angles' scale (pi; 2 pi + 2
    # once wrapped, the argument's own rounding)
    assert_within_rounding(q, [np.cos(0.3), np.sin(0.3), np.cos(-2.0), np.sin(-2.0)], n=4, scale=1.0)
    assert_within_rounding(robot.config_to_coords(q), theta, n=4, scale=np.pi)
    # Angles wrap: 2 pi + 0.3 is the same configuration.
    assert_within_rounding(robot.coords_to_config(theta + 2 * np.pi), q, n=4, scale=2 * np.pi + 2.0)
    # Integration and difference stay on the manifold and invert each other.
    q1 = robot.integrate(q, np.array([0.5, 0.25]))
    assert_within_rounding(q1[0::2] ** 2 + q1[1::2] ** 2, 1.0, n=4, scale=1.0)
    assert_within_rounding(robot.difference(q, q1), [0.5, 0.25], n=8, scale=np.pi)
    lower, upper = robot.coordinate_limits()
    assert np.all(np.isinf(lower)) and np.all(np.isinf(upper))


def test_continuous_joint_from_tmp_urdf(continuous_urdf):
    robot = load_robot(continuous_urdf)
    assert (robot.nq, robot.nv, robot.joint_types) == (2, 1, ["JointModelRUBY"])
    q = robot.coords_to_config(np.array([0.0]))
    np.testing.assert_array_equal(q, [1.0, 0.0])  # cos 0, sin 0: exact
    # 1 kg at 0.5 m from a horizontal y axis, arm along x: |G| = m g l at theta = 0.
    assert_recursion(abs(robot.gravity(q)[0]), 1.0 * 9.81 * 0.5, 1)
    assert_recursion(robot.mass_matrix(q)[0, 0], 0.01 + 1.0 * 0.5**2, 1)


# ---------------------------------------------------------------- locking
def test_locked_panda_fingers_reduce_the_model(rng):
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    robot = load_robot("panda", locked_joints=fingers)
    assert (robot.nq, robot.nv) == (7, 7)
    assert robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert robot.locked_joints == tuple(fingers)
    full = robot.full_model
    assert full.nq == 9
    np.testing.assert_array_equal(robot.q_home, robot.q_lock[:7])  # a copy: exact
    # The reduced M is the arm block of the full model's M with the fingers held at q_lock.
    data = full.createData()
    for _ in range(5):
        q_full = robot.q_lock.copy()
        q_full[:7] = pin.randomConfiguration(robot.model)
        full_mass = pin.crba(full, data, q_full)
        # the reduced model lumps the fingers into the hand: another sum of the same inertias
        assert_recursion(robot.mass_matrix(q_full[:7]), full_mass[:7, :7], full.nv)


def test_lock_values_hold_the_locked_joint():
    # finger 2 mimics finger 1 in the URDF: it is the one to lock (a controlled mimic joint is refused)
    robot = load_robot(
        "panda", locked_joints=["panda_finger_joint2"], lock_values={"panda_finger_joint2": 0.02}
    )
    finger = robot.full_model.joints[robot.full_model.getJointId("panda_finger_joint2")]
    assert robot.q_lock[finger.idx_q] == 0.02
    assert robot.nv == 8


# ----------------------------------------------------------------- errors
def test_missing_urdf(tmp_path):
    path = tmp_path / "absent.urdf"
    with pytest.raises(URDFError) as err:
        load_robot(path)
    assert str(err.value) == f"URDF {path}: file does not exist"
    assert err.value.reason == "file does not exist"


def test_malformed_xml_urdf(write_urdf):
    path = write_urdf("broken", "<robot name='broken'><link name='a'></robot>")
    with pytest.raises(URDFError) as err:
        load_robot(path)
    assert str(err.value) == f"URDF {path}: malformed XML: mismatched tag: line 1, column 38"


def test_xml_that_is_not_a_urdf(write_urdf):
    path = write_urdf("svg", "<svg><rect/></svg>")
    with pytest.raises(URDFError) as err:
        load_robot(path)
    assert str(err.value) == f"URDF {path}: the root element is <svg>, a URDF's is <robot>"


def test_unknown_robot_name_lists_valid_names():
    with pytest.raises(RobotNotFoundError) as err:
        load_robot("no_such_robot")
    valid = sorted(shipped_robots() + example_robot_data_arms())
    assert err.value.valid == valid
    assert {"two_link_wai2003", "ur5", "panda", "double_pendulum_continuous"} <= set(valid)
    assert str(err.value) == (
        'Robot "no_such_robot" is neither a URDF file, a URDF shipped in robots/, nor an '
        f"example-robot-data fixed-base arm. Valid names: {', '.join(valid)}"
    )


def test_floating_base_robot_name_is_refused():
    """solo12 is a quadruped with a free flyer: not offered, so not found."""
    with pytest.raises(RobotNotFoundError) as err:
        load_robot("solo12")
    assert "solo12" not in err.value.valid
    assert err.value.name == "solo12"


def test_floating_joint_urdf_is_refused(write_urdf):
    path = write_urdf(
        "drone",
        "<robot name='drone'><link name='world'/><link name='body'>" + INERTIAL + "</link>"
        "<joint name='fly' type='floating'><parent link='world'/><child link='body'/></joint></robot>",
    )
    with pytest.raises(UnsupportedModelError) as err:
        load_robot(path)
    assert str(err.value) == (
        "Robot drone has a floating base (joint 'fly' is a free flyer); smnn_pin controls fixed-base "
        "chains only. Supported joint kinds: revolute, prismatic, continuous"
    )


def test_planar_joint_urdf_is_refused(write_urdf):
    path = write_urdf(
        "puck",
        "<robot name='puck'><link name='world'/><link name='body'>" + INERTIAL + "</link>"
        "<joint name='slide' type='planar'><parent link='world'/><child link='body'/>"
        "<axis xyz='0 0 1'/></joint></robot>",
    )
    with pytest.raises(UnsupportedModelError) as err:
        load_robot(path)
    assert str(err.value) == (
        "Robot puck: joint 'slide' is a JointModelPlanar; supported joint kinds are "
        "revolute, prismatic and continuous"
    )


def test_model_without_actuated_joint_is_refused(write_urdf):
    path = write_urdf(
        "statue",
        "<robot name='statue'><link name='world'/><link name='body'>" + INERTIAL + "</link>"
        "<joint name='weld' type='fixed'><parent link='world'/><child link='body'/></joint></robot>",
    )
    with pytest.raises(UnsupportedModelError) as err:
        load_robot(path)
    assert str(err.value) == "Robot statue has no actuated joint (nv = 0): nothing to control"


def test_locking_every_joint_is_refused(two_link):
    with pytest.raises(UnsupportedModelError, match="no actuated joint"):
        load_robot("two_link_wai2003", locked_joints=["joint1", "joint2"])


def test_unknown_joint_to_lock():
    with pytest.raises(JointNameError) as err:
        load_robot("two_link_wai2003", locked_joints=["elbow"])
    assert str(err.value) == "Joint \"elbow\" is not a joint of the model; joints are ['joint1', 'joint2']"
    with pytest.raises(JointNameError, match='^Joint "wrist" is not a joint'):
        load_robot("two_link_wai2003", lock_values={"wrist": 0.0})


def test_unknown_end_effector_frame(two_link):
    with pytest.raises(FrameNameError) as err:
        load_robot("two_link_wai2003", end_effector="gripper")
    assert str(err.value) == f'Frame "gripper" is not a frame of the model; frames are {two_link.frame_names}'
    with pytest.raises(FrameNameError, match='^Frame "nowhere" is not a frame'):
        two_link.frame_position(np.zeros(2), "nowhere")


def test_configuration_of_wrong_shape(two_link):
    with pytest.raises(ShapeError, match=r"^Expected q_home to have shape \(2,\) but got \(3,\)$"):
        type(two_link)(two_link.model, name="x", source="x", q_home=np.zeros(3))
