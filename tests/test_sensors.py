"""Sensor model: encoder quantization, finite-difference velocity, seeded noise, low-pass."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import assert_at_most, assert_within_rounding

from smnn_pin import Scenario, run
from smnn_pin.exceptions import ConfigurationError
from smnn_pin.sensors import JointSensor, LowPass, make_sensor


def measure1(sensor, t, q, v):
    """``measure`` for a sensor of one member with (n,) arrays (adds and drops the member axis)."""
    qm, vm = sensor.measure(t, np.asarray(q, dtype=float)[None], np.asarray(v, dtype=float)[None])
    return qm[0], vm[0]


def test_quantization_is_nearest_count(rng):
    sensor = JointSensor(counts_per_rev=2**16)
    r = 2 * math.pi / 2**16
    assert sensor.resolution == r  # the same division: exact
    q = rng.uniform(-3, 3, size=(1000, 2))
    qm = np.array([sensor.quantize(x[None])[0] for x in q])
    counts = qm / r
    # a whole count times r, divided by r again: rounds on the counts' scale
    assert_within_rounding(counts, np.round(counts), n=2, scale=np.abs(counts).max())
    # at most half a count away, up to the product's and the difference's rounding on |q| <= 3
    assert_at_most(np.abs(qm - q), r / 2, n=2, scale=3.0)


def test_finite_difference_velocity_of_a_ramp_at_the_sample_period():
    sensor = JointSensor(velocity="fd")
    ts, slope = 5e-3, np.array([0.3, -1.2])
    out = [measure1(sensor, k * ts, 0.1 + slope * k * ts, np.zeros(2)) for k in range(6)]
    np.testing.assert_array_equal(out[0][1], np.zeros(2))  # no predecessor at the first sample
    for _, v in out[1:]:
        # a difference of positions over ts: the positions' rounding (|q| <= 0.2) divided by ts
        assert_within_rounding(v, slope, n=4, scale=0.2 / ts)


def test_finite_difference_of_quantized_position_moves_in_counts():
    sensor = JointSensor(counts_per_rev=2**16, velocity="fd")
    r, ts = 2 * math.pi / 2**16, 1e-3
    vs = [measure1(sensor, k * ts, np.array([0.05 * k * ts]), np.zeros(1))[1][0] for k in range(200)]
    steps = np.array(vs) * ts / r
    # whole counts per sample, up to the positions' rounding in counts (|q| / r)
    assert_within_rounding(steps, np.round(steps), n=4, scale=0.05 * 0.2 / r)
    # the counts over the window: the mean is the slope to a count per window (r / 0.2 s = 5e-4, 1 %)
    assert np.mean(vs[1:]) == pytest.approx(0.05, rel=0.05)


def test_measured_velocity_is_exact_without_noise_and_a_copy():
    sensor = JointSensor()
    q, v = np.array([0.1, 0.2]), np.array([1.0, -2.0])
    qm, vm = measure1(sensor, 0.0, q, v)
    np.testing.assert_array_equal(qm, q)  # passed through: exact
    np.testing.assert_array_equal(vm, v)
    vm[0] = 5.0
    assert v[0] == 1.0


def test_noise_is_white_seeded_and_reset_reseeds():
    sensor = JointSensor(velocity_noise=0.01, seed=3)
    samples = np.array([measure1(sensor, k * 1e-3, np.zeros(2), np.zeros(2))[1] for k in range(20000)])
    # statistics of 40000 seeded draws: the std's standard error is 1 / sqrt(2 N) = 0.35 % (3 % is
    # 8 of them), the mean's sigma / sqrt(N) (3 of them), the lag-1 correlation's 1 / sqrt(N) = 0.007
    assert samples.std() == pytest.approx(0.01, rel=0.03)
    assert abs(samples.mean()) < 3 * 0.01 / math.sqrt(samples.size)
    lag1 = np.corrcoef(samples[1:, 0], samples[:-1, 0])[0, 1]
    assert abs(lag1) < 0.05
    sensor.reset()
    again = np.array([measure1(sensor, k * 1e-3, np.zeros(2), np.zeros(2))[1] for k in range(20000)])
    np.testing.assert_array_equal(samples, again)  # the same seed draws the same numbers: exact
    other = JointSensor(velocity_noise=0.01, seed=4)
    assert not np.array_equal(measure1(other, 0.0, np.zeros(2), np.zeros(2))[1], samples[0])


def test_low_pass_step_response_is_exact_for_a_held_input():
    lp = LowPass(20.0)
    dt = 1e-3
    y0 = lp(np.zeros(1), dt)
    np.testing.assert_array_equal(y0, np.zeros(1))  # starts on its first input
    ys = np.array([lp(np.ones(1), dt)[0] for _ in range(50)])
    k = np.arange(1, 51)
    # y_k = 1 - (1 - alpha)^k by recursion vs by exp(): k roundings of numbers near 1
    assert_within_rounding(ys, 1 - np.exp(-2 * math.pi * 20.0 * k * dt), n=2 * 50, scale=1.0)


def test_sensor_low_pass_filters_the_velocity():
    sensor = JointSensor(velocity_noise=0.1, cutoff_hz=20.0, seed=0)
    raw = JointSensor(velocity_noise=0.1, seed=0)
    f = np.array([measure1(sensor, k * 1e-3, np.zeros(1), np.zeros(1))[1][0] for k in range(5000)])
    r = np.array([measure1(raw, k * 1e-3, np.zeros(1), np.zeros(1))[1][0] for k in range(5000)])
    alpha = 1 - math.exp(-2 * math.pi * 20 * 1e-3)
    # white noise through y_k = y_{k-1} + alpha (x_k - y_{k-1}): variance ratio alpha / (2 - alpha)
    # (an estimate from 4900 correlated samples: a few % spread, 10 % allowed)
    assert f[100:].std() / r.std() == pytest.approx(math.sqrt(alpha / (2 - alpha)), rel=0.1)


def test_sensor_filter_keeps_its_gain_only_while_dt_repeats():
    """The sensor's filter is LowPass.step, bit for bit, through repeated, changed and zero steps."""
    sensor = JointSensor(cutoff_hz=20.0)
    times = np.cumsum([0.0, 1e-3, 1e-3, 2e-3, 2e-3, 0.0, 1e-3, 5e-4, 1e-3])
    rng = np.random.default_rng(0)
    y, t_prev = None, None
    for t in times:
        v = rng.normal(size=(1, 3))
        got = sensor.measure(float(t), np.zeros((1, 3)), v)[1]
        y = LowPass.step(y, v, sensor._omega, 0.0 if t_prev is None else float(t - t_prev))
        t_prev = t
        np.testing.assert_array_equal(got, y)  # one process, the same operations: bits


def test_config_records_everything():
    cfg = JointSensor(
        counts_per_rev=4096, velocity="fd", velocity_noise=0.02, cutoff_hz=15.0, seed=7
    ).config()
    assert cfg["counts_per_rev"] == 4096
    assert cfg["resolution_rad"] == 2 * math.pi / 4096  # the same division: exact
    assert cfg["velocity"] == "fd"
    assert cfg["velocity_noise"] == 0.02
    assert cfg["cutoff_hz"] == 15.0
    assert cfg["seed"] == 7


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"counts_per_rev": 1}, "counts_per_rev must be None or an integer >= 2, got 1"),
        ({"counts_per_rev": 100.5}, "counts_per_rev must be None or an integer >= 2, got 100.5"),
        ({"velocity": "gyro"}, "Unknown velocity source \"gyro\"; valid sources: ['measured', 'fd']"),
        ({"velocity_noise": -0.1}, "velocity_noise must be finite and >= 0 [rad/s], got -0.1"),
        ({"cutoff_hz": 0.0}, "Low-pass cutoff must be finite and > 0 [Hz], got 0.0"),
        ({"seed": 1.5}, "sensor seed must be an integer, got 1.5"),
    ],
)
def test_bad_options_are_refused_with_the_value(options, message):
    with pytest.raises(ConfigurationError) as err:
        JointSensor(**options)
    assert str(err.value) == message


def test_make_sensor_spec():
    assert make_sensor(None) is None
    sensor = make_sensor({"velocity": "fd"}, seed=5)
    assert sensor is not None and sensor.seed == 5 and sensor.velocity == "fd"
    assert make_sensor({"seed": 9}, seed=5).seed == 9
    with pytest.raises(ConfigurationError, match=r"Unknown sensor options \['bits'\]; valid options"):
        make_sensor({"bits": 16})
    with pytest.raises(ConfigurationError, match="A sensor spec must be None or a dict, got list"):
        make_sensor([1, 2])


def test_quantization_needs_nq_equal_nv():
    sensor = JointSensor(counts_per_rev=1024)
    with pytest.raises(ConfigurationError, match=r"need nq == nv \(no continuous joints\)"):
        measure1(sensor, 0.0, np.zeros(2), np.zeros(1))


def test_scenario_sensor_is_validated_recorded_and_deterministic():
    with pytest.raises(ConfigurationError, match="Unknown velocity source"):
        Scenario(sensor={"velocity": "gyro"})
    spec = {"counts_per_rev": 2**12, "velocity": "fd", "velocity_noise": 0.05}
    sc = Scenario(controller="ct", horizon=0.3, seed=4, sensor=spec)
    a, b = run(sc), run(sc)
    np.testing.assert_array_equal(a.tau, b.tau)  # one seed, one process, one code path: the same bits
    assert a.config["sensor"] == make_sensor(spec, 4).config()
    assert a.config["sensor"]["seed"] == 4
    assert a.config["scenario"]["sensor"] == spec
    exact = run(sc.with_(sensor=None))
    assert exact.config["sensor"] is None
    assert not np.array_equal(exact.tau, a.tau)
    # CT with a coarse encoder and noisy FD velocity still tracks (the sensor is in the loop)
    assert np.abs(a.e).max() < 0.01


# ------------------------------------------------------------------ continuous joints (cos, sin)
CONTINUOUS_URDF = """<?xml version="1.0"?>
<robot name="wheel_arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.005" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/><limit effort="20" velocity="3"/></joint>
</robot>
"""


@pytest.fixture
def continuous_robot(tmp_path):
    from smnn_pin.robot import load_robot

    path = tmp_path / "wheel_arm.urdf"
    path.write_text(CONTINUOUS_URDF)
    robot = load_robot(path)
    assert (robot.nq, robot.nv) == (3, 2)  # j1 one coordinate, j2 cos and sin
    return robot


def test_encoder_reads_a_continuous_joint_within_half_a_count(continuous_robot, rng):
    robot = continuous_robot
    sensor = JointSensor(counts_per_rev=2**12).bind(robot)
    r = sensor.resolution
    angles = rng.uniform(-math.pi, math.pi, size=(2000, 2))
    angles[:4, 1] = [math.pi, -math.pi, math.pi - 1e-12, -math.pi + r / 3]  # at and near the wrap
    q = np.array([robot.coords_to_config(a) for a in angles])
    qm = np.array([sensor.quantize(x[None])[0] for x in q])  # a sensor of one member
    read = np.array([robot.config_to_coords(x) for x in qm])
    # the angle the encoder gives is a whole count: atan2 of its own cos and sin, on |angle| <= pi
    counts = read[:, 1] / r
    assert_within_rounding(counts, np.round(counts), n=8, scale=math.pi / r)
    # within half a count of the true angle (wrapped: -pi and pi are one reading), up to atan2's,
    # cos's and sin's rounding on angles up to pi
    gap = (read[:, 1] - angles[:, 1] + math.pi) % (2 * math.pi) - math.pi
    assert_at_most(np.abs(gap), r / 2, n=8, scale=math.pi)
    assert np.abs(gap).max() > 0.3 * r  # it does quantize (2000 uniform angles: the largest gap ~ r / 2)
    # the revolute joint's coordinate: the nearest count of it, as before
    assert_at_most(np.abs(qm[:, 0] - q[:, 0]), r / 2, n=2, scale=math.pi)
    # cos^2 + sin^2 = 1 of the rebuilt pair, to rounding
    assert_within_rounding(qm[:, 1] ** 2 + qm[:, 2] ** 2, np.ones(len(qm)), n=4, scale=1.0)


def test_finite_differences_across_the_wrap_of_a_continuous_joint(continuous_robot):
    robot = continuous_robot
    ts, omega = 1e-3, 7.0  # rad/s: crosses +-pi several times in 2 s
    exact_fd = JointSensor(velocity="fd").bind(robot)
    coarse = JointSensor(counts_per_rev=2**14, velocity="fd").bind(robot)
    r = coarse.resolution
    v_exact, v_coarse = [], []
    for k in range(2000):
        angle = 2.5 + omega * k * ts  # unwrapped; the configuration holds it wrapped (cos, sin)
        q = robot.coords_to_config(np.array([0.1, angle]))[None]
        v_exact.append(exact_fd.measure(k * ts, q, np.zeros((1, 2)))[1][0])
        v_coarse.append(coarse.measure(k * ts, q, np.zeros((1, 2)))[1][0])
    v_exact, v_coarse = np.array(v_exact)[1:], np.array(v_coarse)[1:]
    wrapped = np.angle(np.exp(1j * (2.5 + omega * np.arange(2000) * ts)))
    wraps = np.sum(np.abs(np.diff(wrapped)) > math.pi)
    assert wraps >= 2  # the motion does cross the wrap
    # exact positions: every difference is omega (the wrap included), up to atan2's rounding on
    # angles up to pi divided by ts
    assert_within_rounding(v_exact[:, 1], np.full(len(v_exact), omega), n=16, scale=math.pi / ts)
    np.testing.assert_array_equal(v_exact[:, 0], 0.0)  # the revolute joint holds still
    # the encoder: whole counts per sample (the wrap included), and the right mean speed
    steps = v_coarse[:, 1] * ts / r
    assert_within_rounding(steps, np.round(steps), n=16, scale=math.pi / r)
    # omega ts / r = 18.25 counts a sample: 18 or 19 each time, the wrap (a turn, 16384 counts) never
    assert set(np.round(steps).astype(int)) == {18, 19}
    # the counts over the window: the mean is omega to a count per window (r / 2 s = 2e-4 rad/s)
    assert np.mean(v_coarse[:, 1]) == pytest.approx(omega, abs=2 * r / (len(v_coarse) * ts))


def test_an_unbound_sensor_names_bind_and_make_sensor_binds(continuous_robot):
    sensor = make_sensor({"counts_per_rev": 1024}, robot=continuous_robot)
    assert sensor is not None and sensor.layout is not None
    qm, _ = sensor.measure(0.0, continuous_robot.q_home[None], np.zeros((1, 2)))
    assert qm.shape == (1, 3)
    with pytest.raises(ConfigurationError, match=r"JointSensor\.bind"):
        JointSensor(velocity="fd").measure(0.0, np.zeros((1, 3)), np.zeros((1, 2)))


def test_kinova_runs_with_the_encoder(tmp_path):
    """Kinova's continuous joints with the real loop's encoder: the run no longer needs the exact sensor."""
    spec = {"counts_per_rev": 2**18, "velocity": "fd", "cutoff_hz": 200.0}
    sc = Scenario(robot="kinova", controller="ct", horizon=0.5, payload_time=None, disturbance_time=None)
    with_encoder = run(sc.with_(sensor=spec))
    exact = run(sc)
    assert with_encoder.config["sensor"]["counts_per_rev"] == 2**18
    assert not np.array_equal(with_encoder.tau, exact.tau)  # the encoder is in the loop
    # CT on the 2^18 encoder tracks as on exact states: the quantization (2.4e-5 rad) and the
    # filtered differences move the error by far less than a milliradian over 0.5 s
    assert np.all(np.isfinite(with_encoder.e))
    assert np.abs(with_encoder.e).max() < np.abs(exact.e).max() + 1e-3


def test_kinova_encoder_members_batch_as_they_run_alone():
    from smnn_pin.batch import simulate_batch

    spec = {"counts_per_rev": 2**14, "velocity": "fd", "cutoff_hz": 200.0}
    base = Scenario(robot="kinova", controller="ct", horizon=0.2, payload_time=None, disturbance_time=None)
    members = [
        base.with_(sensor=spec),
        base,  # an exact member beside them
        base.with_(sensor={**spec, "velocity_noise": 0.01}, seed=2),
    ]
    batch = simulate_batch(members, record="full", threads=1)
    for sc, member in zip(members, batch):
        single = run(sc)
        for name in ("tau", "q", "v", "e"):  # one process, one engine: bit for bit
            assert np.array_equal(getattr(single, name), getattr(member.result, name)), name
    assert not np.array_equal(batch[0].result.tau, batch[1].result.tau)
