"""The practical SMNN's per-joint options and the rule that makes its defaults from the URDF (issue 24)."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import assert_within_rounding

from smnn_pin.controllers import Controller
from smnn_pin.controllers.practical import PracticalSMNN
from smnn_pin.exceptions import ConfigurationError


def test_per_joint_eps_max_caps_each_joints_robust_term(two_link):
    """eps_max (nv,): joint j's Us is bounded by min(eps, eps_max_j)."""
    ctrl = PracticalSMNN(
        two_link, boundary="adaptive", gain=100.0, eps_law="deadzone", eps_max=[50.0, 5.0], eps0=20.0
    )
    us = ctrl.robust_term(np.array([[1.0, 1.0], [0.1, -0.01], [-1.0, -1.0]]))
    np.testing.assert_array_equal(us, [[20.0, 5.0], [10.0, -1.0], [-20.0, -5.0]])
    # the dead-zone law: each joint's layer ends where its cap does (|S_2| - 5/100 counts)
    assert_within_rounding(
        ctrl.eps_rate(np.array([[0.1, 0.3]]))[0], 48.0 * (0.3 - 0.05), n=4, scale=48.0 * 0.3
    )
    assert ctrl.config()["eps_max"] == [50.0, 5.0]
    with pytest.raises(ConfigurationError, match="eps0 = 60.0 must be < eps_max"):
        PracticalSMNN(two_link, eps_max=[50.0, 5.0], eps0=60.0)


def test_scalar_eps_max_is_the_old_law_bit_for_bit(two_link):
    s = np.array([[0.7, -0.2], [3.0, 0.01]])
    one = PracticalSMNN(two_link, boundary="adaptive", gain=100.0, eps_max=50.0, eps0=20.0)
    both = PracticalSMNN(two_link, boundary="adaptive", gain=100.0, eps_max=[50.0, 50.0], eps0=20.0)
    np.testing.assert_array_equal(one.robust_term(s), both.robust_term(s))
    assert one.config()["eps_max"] == 50.0


def test_per_joint_fallback_threshold(two_link):
    """fallback_s (nv,): the fallback looks at max_j |S_j| / fallback_s_j."""
    ctrl = PracticalSMNN(two_link, torque_limit=1.0, fallback_s=[10.0, 0.1])
    assert ctrl.config()["fallback_s"] == [10.0, 0.1]
    assert ctrl._fb_s.shape == (1, 2)
    other = PracticalSMNN(two_link, torque_limit=1.0, fallback_s=1.0)
    with pytest.raises(ConfigurationError, match="cannot be stacked"):
        Controller.stack([ctrl, other])
    stacked = Controller.stack([ctrl, PracticalSMNN(two_link, torque_limit=1.0, fallback_s=[5.0, 0.2])])
    np.testing.assert_array_equal(stacked._fb_s, [[10.0, 0.1], [5.0, 0.2]])


@pytest.mark.parametrize(("thresholds", "engaged"), [([10.0, 0.1], True), ([10.0, 10.0], False)])
def test_per_joint_fallback_engages_on_the_joint_past_its_threshold(two_link, thresholds, engaged):
    """Always scaled (a 1 mN m limit), S = 2 lam e = 0.24 rad/s on both joints: joint 2's 0.1 trips it."""
    from smnn_pin.references import RefSample

    ctrl = PracticalSMNN(two_link, torque_limit=1e-3, fallback_s=thresholds)
    ref = RefSample(np.full((1, 2), 0.01), np.full((1, 2), 0.01), np.zeros((1, 2)), np.zeros((1, 2)))
    for k in range(400):  # 0.4 s > FALLBACK_ENTER
        ctrl.compute(k * 1e-3, np.zeros((1, 2)), np.zeros((1, 2)), ref)
    assert bool(ctrl._in_fb[0]) is engaged
