"""Computed torque (Eq. 34), PD + gravity, and the controller registry."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import assert_within_rounding

from smnn_pin.controllers import REGISTRY, ComputedTorque, PDGravity, make_controller
from smnn_pin.exceptions import ConfigurationError, ShapeError
from smnn_pin.references import RefSample
from smnn_pin.robot import load_robot


def one(ctrl, t, q, v, ref):
    """``compute`` for a controller of one member with (nv,) arrays (adds and drops the member axis)."""
    return ctrl.compute(t, q[None], v[None], RefSample(*(a[None] for a in ref)))[0]


def random_sample(rng, nv):
    return RefSample(*(rng.uniform(-1, 1, nv) for _ in range(4)))


def test_computed_torque_formula(two_link, rng):
    ct = ComputedTorque(two_link, lam=[12.0, 8.0])
    lam = np.array([12.0, 8.0])
    for _ in range(10):
        q, v, ref = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2), random_sample(rng, 2)
        e, de = ref.qm - q, ref.dqm - v
        m, a, nle = two_link.mass_matrix(q), ref.ddqm + 2 * lam * de + lam**2 * e, two_link.nle(q, v)
        # the law is one RNEA at a; this is CRBA, a product and RNEA at 0: two paths, equal to
        # rounding in recursions over nv joints (n = 10 nv) on terms of size |M| |a| + |nle|
        scale = np.abs(m).max() * np.abs(a).max() + np.abs(nle).max()
        assert_within_rounding(one(ct, 0.0, q, v, ref), m @ a + nle, n=10 * 2, scale=scale)


@pytest.mark.parametrize("name", ["two_link", "ur5"])
def test_computed_torque_imposes_the_error_dynamics(name, request, rng):
    """With the exact model, e'' + 2 lam e' + lam^2 e = 0 holds at every instant (Eq. 7 for CT)."""
    robot = request.getfixturevalue(name)
    ct = ComputedTorque(robot, lam=12.0)
    for _ in range(10):
        q, v, ref = rng.uniform(-2, 2, robot.nv), rng.uniform(-2, 2, robot.nv), random_sample(rng, robot.nv)
        acc = robot.aba(q, v, one(ct, 0.0, q, v, ref))
        e, de, dde = ref.qm - q, ref.dqm - v, ref.ddqm - acc
        # RNEA then ABA: zero to rounding, on accelerations of size |a| + |M^-1 nle|, which ABA's
        # solve with M amplifies by cond(M)
        free = np.abs(robot.aba(q, v, np.zeros(robot.nv))).max()
        scale = np.abs(ref.ddqm + 24.0 * de + 144.0 * e).max() + free
        cond = np.linalg.cond(robot.mass_matrix(q))
        assert_within_rounding(dde + 24.0 * de + 144.0 * e, 0.0, n=10 * robot.nv, scale=scale, cond=cond)


def test_computed_torque_error_on_the_manifold(rng):
    """Continuous joints: e is the shortest rotation from q to q_m (wraps at pi)."""
    robot = load_robot("double_pendulum_continuous")
    ct = ComputedTorque(robot)
    q = robot.coords_to_config(np.array([np.pi - 0.1, 0.0]))
    ref = RefSample(np.zeros(2), np.array([-np.pi + 0.1, 0.0]), np.zeros(2), np.zeros(2))
    e, de = ct.tracking_error(q[None], np.zeros((1, 2)), RefSample(*(a[None] for a in ref)))
    assert_within_rounding(e, [[0.2, 0.0]], n=4, scale=2 * np.pi)  # a difference of angles near pi, wrapped
    np.testing.assert_array_equal(de, [[0.0, 0.0]])  # 0 - 0: exact on any machine


def test_pd_gravity_formula_and_default_gains(two_link, rng):
    pd = PDGravity(two_link)
    diag = np.diag(two_link.mass_matrix(two_link.q_home))
    # gains: one product of the diagonal of M (same CRBA): a rounding or two
    assert_within_rounding(pd.kp, 144.0 * diag, n=2, scale=144.0 * diag)
    assert_within_rounding(pd.kd, 24.0 * diag, n=2, scale=24.0 * diag)
    q, v, ref = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2), random_sample(rng, 2)
    terms = [pd.kp * (ref.qm - q), pd.kd * (ref.dqm - v), two_link.gravity(q)]
    # gravity by RNEA over 2 joints (n = 10 nv), plus the two gain terms
    assert_within_rounding(one(pd, 0.0, q, v, ref), sum(terms), n=10 * 2, scale=np.abs(terms).max())
    per_joint = PDGravity(two_link, lam=[10.0, 5.0])
    assert_within_rounding(per_joint.kp, [100.0, 25.0] * diag, n=2, scale=100.0 * diag)
    assert pd.config() == {"name": "pd", "kp": pd.kp.tolist(), "kd": pd.kd.tolist()}


def test_computed_torque_config(two_link):
    assert ComputedTorque(two_link).config() == {"name": "ct", "lam": [12.0, 12.0]}


@pytest.mark.parametrize(
    "lam, error, message",
    [
        ([1.0, 2.0, 3.0], ShapeError, "Expected lam to have shape () or (2,) but got (3,)"),
        (np.ones((2, 2)), ShapeError, "Expected lam to have shape () or (2,) but got (2, 2)"),
        (-12.0, ConfigurationError, "lam must be > 0, got [-12.0, -12.0]"),
        ([12.0, 0.0], ConfigurationError, "lam must be > 0, got [12.0, 0.0]"),
        (np.inf, ConfigurationError, "lam must be finite, got [inf, inf]"),
    ],
)
def test_computed_torque_bad_gains(two_link, lam, error, message):
    with pytest.raises(error) as err:
        ComputedTorque(two_link, lam=lam)
    assert str(err.value) == message


@pytest.mark.parametrize(
    "options, error, message",
    [
        (dict(kp=[1.0, -1.0]), ConfigurationError, "kp must be > 0, got [1.0, -1.0]"),
        (dict(kd=-1.0), ConfigurationError, "kd must be >= 0, got [-1.0, -1.0]"),
        (dict(kd=[1.0, 2.0, 3.0]), ShapeError, "Expected kd to have shape () or (2,) but got (3,)"),
        (dict(lam=0.0), ConfigurationError, "lam must be > 0, got [0.0, 0.0]"),
    ],
)
def test_pd_bad_gains(two_link, options, error, message):
    with pytest.raises(error) as err:
        PDGravity(two_link, **options)
    assert str(err.value) == message


def test_registry(two_link):
    assert {"ct", "pd"} <= set(REGISTRY)
    assert isinstance(make_controller("ct", two_link, lam=5.0), ComputedTorque)
    with pytest.raises(ConfigurationError) as err:
        make_controller("lqr", two_link)
    assert str(err.value) == f'Unknown controller "lqr"; valid controllers: {sorted(REGISTRY)}'
    with pytest.raises(ConfigurationError, match=r'^Bad options for controller "ct": .*gain'):
        make_controller("ct", two_link, gain=3.0)
