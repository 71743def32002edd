"""RBF network (Eq. 8): output and Jacobians against finite differences."""

import numpy as np
import pytest
from tolerances import assert_within_rounding, rounding_tolerance

from smnn_pin.controllers.rbf import RBFNetwork
from smnn_pin.exceptions import ConfigurationError, ShapeError


@pytest.mark.parametrize("n_in,k,n_out", [(2, 20, 2), (6, 7, 6), (7, 33, 7), (1, 1, 1)])
def test_jacobians_match_finite_differences(n_in, k, n_out):
    rng = np.random.default_rng(n_in * 100 + k)
    for _ in range(5):
        net = RBFNetwork.random(n_in, k, n_out, rng)
        e = rng.uniform(-1, 1, n_in)
        ev = net.evaluate(e)
        h = 1e-6
        x = net.V @ e

        def q_of(x=x, m=net.m, s=net.s):
            return np.exp(-((x - m) ** 2) / s**2)

        # Each Jacobian is diagonal: dQ_j/dx_j, dQ_j/dm_j, dQ_j/ds_j.
        for j in range(k):
            dx = np.zeros(k)
            dx[j] = h
            fd_x = (q_of(x=x + dx) - q_of(x=x - dx)) / (2 * h)
            fd_m = (q_of(m=net.m + dx) - q_of(m=net.m - dx)) / (2 * h)
            fd_s = (q_of(s=net.s + dx) - q_of(s=net.s - dx)) / (2 * h)
            # a central difference: rounding of Q (<= 1) over 2h, and truncation h^2 / 6 |Q^(3)|, with
            # |Q^(3)| < 1e4 for widths |s| >= 0.5 and |x - m| <= 8: 2e-9, below the rounding part
            tol = rounding_tolerance(n=4, scale=1.0 / h) + h**2 / 6 * 1e4
            np.testing.assert_allclose(fd_x, ev.q_v[j] * (np.arange(k) == j), rtol=0, atol=tol)
            np.testing.assert_allclose(fd_m, ev.q_m[j] * (np.arange(k) == j), rtol=0, atol=tol)
            np.testing.assert_allclose(fd_s, ev.q_s[j] * (np.arange(k) == j), rtol=0, atol=tol)


def test_output_is_w_q_of_v_e():
    rng = np.random.default_rng(3)
    net = RBFNetwork.random(3, 5, 2, rng)
    e = np.array([0.3, -0.2, 0.9])
    ev = net.evaluate(e)
    u = np.array([(net.V[j] @ e - net.m[j]) ** 2 / net.s[j] ** 2 for j in range(5)])
    q = np.exp(-u)
    # exp(-u) turns u's rounding (a dot product over the inputs, a square, a quotient) into a
    # relative error of |u| times it
    assert_within_rounding(ev.q, q, n=3 + 4, scale=1.0, cond=max(1.0, u.max()))
    y_scale = np.abs(net.W).max() * np.abs(q).sum()
    assert_within_rounding(ev.y, net.W @ q, n=5 + 3 + 4, scale=y_scale, cond=max(1.0, u.max()))
    np.testing.assert_array_equal(net.output(e), ev.y)  # output() is evaluate()'s y: same process, same code


def test_initialisation_follows_spec_order_and_ranges():
    net = RBFNetwork.random(2, 20, 2, np.random.default_rng(7))
    rng = np.random.default_rng(7)
    # the same seed draws the same numbers in the same order: exact
    np.testing.assert_array_equal(net.W, rng.uniform(-1, 1, (2, 20)))
    np.testing.assert_array_equal(net.V, rng.uniform(-1, 1, (20, 2)))
    np.testing.assert_array_equal(net.m, rng.uniform(-1, 1, 20))
    np.testing.assert_array_equal(net.s, rng.uniform(0.5, 1.5, 20))
    assert np.all((net.s >= 0.5) & (net.s <= 1.5))


def test_bad_shapes_and_zero_width_rejected():
    with pytest.raises(ShapeError, match=r"Expected RBF V to have shape \(3, n_in\)"):
        RBFNetwork(np.zeros((2, 3)), np.zeros((4, 2)), np.zeros(3), np.ones(3))
    with pytest.raises(ConfigurationError, match="RBF widths s must be nonzero"):
        RBFNetwork(np.zeros((2, 3)), np.zeros((3, 2)), np.zeros(3), np.array([1.0, 0.0, 1.0]))
