"""The suite's rounding-bound helper: its bound, its margin rule, and failures that explain themselves."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import (
    EPS,
    assert_at_least,
    assert_at_most,
    assert_within_rounding,
    rounding_bound,
    rounding_tolerance,
)


def test_bound_is_size_eps_scale_cond():
    assert rounding_bound(4, 2.0, 10.0) == 4 * EPS * 2.0 * 10.0
    assert rounding_bound(3, np.array([-5.0, 1.0])) == 3 * EPS * 5.0  # an array's largest magnitude
    assert rounding_tolerance(4, 2.0) == 1000 * rounding_bound(4, 2.0)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        (dict(n=0, scale=1.0), "n must"),
        (dict(n=4, scale=0.0), "scale must"),
        (dict(n=4, scale=np.nan), "scale must"),
        (dict(n=4, scale=1.0, cond=0.5), "cond must"),
    ],
)
def test_bad_arguments_are_refused(kwargs, word):
    with pytest.raises(ValueError, match=word):
        rounding_bound(**kwargs)


def test_margin_below_1000_is_refused():
    with pytest.raises(ValueError, match="margin must be >= 1000"):
        rounding_tolerance(4, 1.0, margin=10)
    with pytest.raises(ValueError, match="margin must be >= 1000"):
        assert_within_rounding(1.0, 1.0, n=1, scale=1.0, margin=999)


def test_within_rounding_passes_rounding_and_fails_a_real_gap():
    x = np.linspace(0.1, 4.0, 50)
    assert_within_rounding(np.sum(x[::-1]), np.sum(x), n=50, scale=np.sum(x))  # summation order
    with pytest.raises(AssertionError) as info:
        assert_within_rounding(x + np.r_[np.zeros(49), 1e-9], x, n=2, scale=4.0, what="shifted")
    msg = str(info.value)
    assert "shifted: 1 of 50 values" in msg and "at index (49,)" in msg
    assert "largest gap 1e-09" in msg and "margin 1000x" in msg and "rounding bound" in msg


def test_nan_fails():
    with pytest.raises(AssertionError, match="1 of 2"):
        assert_within_rounding([1.0, np.nan], [1.0, 1.0], n=1, scale=1.0)
    with pytest.raises(AssertionError, match="below the floor"):
        assert_at_least(np.nan, 0.0, n=1, scale=1.0)


def test_at_least_is_one_sided():
    assert_at_least(1e-6 - 1e-15, 1e-6, n=12, scale=4.0)  # the eigenvalue test's case
    assert_at_least(5.0, 1e-6, n=12, scale=4.0)  # far above the floor is fine
    with pytest.raises(AssertionError, match=r"below the floor 1e-06"):
        assert_at_least([1e-6, 0.0], 1e-6, n=12, scale=4.0, what="eigenvalues")


def test_at_most_is_one_sided():
    assert_at_most(4.0 * (1 + 4 * EPS), 4.0, n=4, scale=4.0)  # a limit met to rounding
    assert_at_most(-100.0, 4.0, n=4, scale=4.0)
    with pytest.raises(AssertionError, match=r"above the ceiling 4.0"):
        assert_at_most([3.0, 4.0 + 1e-9], 4.0, n=4, scale=4.0, what="acc")
