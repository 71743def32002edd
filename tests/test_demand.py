"""The torque a reference asks of the nominal arm, and the one-line warning at build (issue 32)."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
from tolerances import assert_within_rounding

from smnn_pin.motion.demand import TorqueDemandWarning, demand_warning, peak_demand, warn_torque_demand
from smnn_pin.references import RefTrajectory
from smnn_pin.robot import load_robot


def _hold(robot, q, n=11, ts=1e-3):
    """A reference that holds q (coordinates) still for n samples."""
    qm = np.tile(q, (n, 1))
    zeros = np.zeros_like(qm)
    return RefTrajectory(np.arange(n) * ts, qm.copy(), qm, zeros.copy(), zeros)


class _Held:
    """A reference that is one sampled trajectory (what warn_torque_demand asks of a reference)."""

    def __init__(self, trajectory):
        self._trajectory = trajectory

    def trajectory(self, horizon, ts, substep):
        return self._trajectory

    def segments(self, horizon, ts, substep):
        yield self._trajectory

    def to_dict(self):
        return {"kind": "held", "q": self._trajectory.qm[0].tolist()}


def test_a_held_posture_demands_its_gravity(ur5):
    """Closed form: at rest the inverse dynamics is the gravity torque, G(q)."""
    q = ur5.config_to_coords(ur5.q_home) + 0.3
    peak = peak_demand(ur5, _hold(ur5, q))
    gravity = ur5.gravity(ur5.coords_to_config(q))
    assert_within_rounding(peak, np.abs(gravity), n=100, scale=float(np.abs(gravity).max()))


def test_the_warning_names_the_joint_its_peak_and_its_limit():
    arm = load_robot("two_link_wai2003")
    q = np.zeros(arm.nv)  # stretched out horizontally: the shoulder holds both links
    peak = peak_demand(arm, _hold(arm, q))
    limit = np.array([peak[0] * 0.9, np.inf])
    text = demand_warning(arm, peak, limit)
    assert text is not None and "\n" not in text
    assert f"{arm.joint_names[0]} {peak[0]:.3g} N m > {limit[0]:.3g} N m" in text
    assert arm.joint_names[1] not in text
    assert demand_warning(arm, peak, np.array([peak[0] * 1.1, np.inf])) is None
    held = _Held(_hold(arm, q))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert warn_torque_demand(arm, held, 0.01, 1e-3, 1e-3, limit) == text
        assert warn_torque_demand(arm, held, 0.01, 1e-3, 1e-3, limit) == text  # again: no second line
        assert warn_torque_demand(arm, held, 0.01, 1e-3, 1e-3, None) is None
    assert [str(w.message) for w in caught if w.category is TorqueDemandWarning] == [text]


def test_peak_is_the_inverse_dynamics_along_a_moving_reference(ur5):
    """Every 10 ms of a moving reference, RNEA's torque; the peak is the largest of them.

    The last sample (t = horizon) is left out: its torque is never applied.
    """
    t = np.arange(101) * 1e-3
    q0 = ur5.config_to_coords(ur5.q_home)
    qm = q0 + 0.5 * np.sin(2 * np.pi * t)[:, None]
    dqm = np.pi * np.cos(2 * np.pi * t)[:, None] * np.ones(ur5.nv)
    ddqm = -2 * np.pi**2 * np.sin(2 * np.pi * t)[:, None] * np.ones(ur5.nv)
    peak = peak_demand(ur5, RefTrajectory(t, qm.copy(), qm, dqm, ddqm))
    rows = [*range(0, 100, 10), 99]
    taus = [pin.rnea(ur5.model, ur5.data, ur5.coords_to_config(qm[k]), dqm[k], ddqm[k]) for k in rows]
    assert np.array_equal(peak, np.max(np.abs(taus), axis=0))


def test_a_reference_checked_a_segment_at_a_time_gives_the_whole_ones_peak(ur5):
    """A long run's check reads the reference in segments (bounded memory): the same rows, the same
    RNEA, so the same peak, bit for bit, as the whole sampled trajectory (same process)."""
    from smnn_pin.motion.demand import peak_demand_of_segments
    from smnn_pin.references import paper_reference

    reference = paper_reference(nv=ur5.nv)
    horizon, ts, substep = 10.0, 1e-3, 1e-4  # 10001 samples: three segments of SEGMENT_ROWS (4096)
    whole = peak_demand(ur5, reference.trajectory(horizon, ts, substep))
    parts = list(reference.segments(horizon, ts, substep))  # their ends off the check's 10 ms stride
    assert len(parts) == 3
    assert np.array_equal(peak_demand_of_segments(ur5, parts, 10001, ts), whole)
    assert np.all(whole > 0)
