"""Tolerances from rounding bounds: the suite's one place for the reason (tests import it).

Why: CPUs and libraries round differently (AVX-512 vs AVX2 paths in numpy, OpenBLAS's
kernels per core type, LAPACK's blocking, threads' summation order, our compiled kernels vs
their numpy path). A result is reproducible bit for bit only between two computations in one
process along one code path; anything else differs by rounding. A tolerance is therefore
either a stated physical or modelling reason (a comment next to it), or a rounding bound:

    bound = n * eps * scale * cond

with ``n`` the number of floating-point operations that accumulate into the compared value
(a matrix's size, a sum's length, the steps of a loop), ``scale`` the size of the quantities
involved (a norm, the largest term), and ``cond`` how much the computation amplifies relative
errors (a condition number; 1 for a sum or a product). The assertion allows
``margin * bound`` with a margin of at least 1000x: the bound is a first-order estimate,
and a tolerance near it fails on the next machine, as ``eigh``'s 4e-15 once did in
``test_projection_mass_and_physical``. The margin stays small against the size of a real
bug (a wrong sign, a missing term, a lost factor), so the test can still fail.

Usage::

    from tolerances import assert_within_rounding, rounding_tolerance

    assert_within_rounding(got, want, n=4, scale=np.abs(j).max())
    np.testing.assert_allclose(got, want, rtol=0, atol=rounding_tolerance(n=4, scale=s))
    assert_at_least(w.min(), delta, n=4, scale=np.abs(j).max())
    assert_at_most(np.abs(acc).max(), limit, n=4, scale=limit)

For one pass of Pinocchio's recursions (RNEA, CRBA, ABA) over nv joints, take n = 10 nv (a
few spatial products per joint); a loop of N steps accumulates N of them.
"""

from __future__ import annotations

import numpy as np

#: Machine epsilon of float64 (2.2e-16): the relative spacing of doubles at 1.
EPS = float(np.finfo(np.float64).eps)

#: Machine epsilon of float32 (1.2e-7), for values stored as float32 on their way.
F32_EPS = float(np.finfo(np.float32).eps)

#: The least margin the suite's rule allows above a rounding bound.
MIN_MARGIN = 1000.0


def rounding_bound(n: float, scale: float, cond: float = 1.0, eps: float = EPS) -> float:
    """First-order rounding error of a computation: ``n * eps * scale * cond``.

    Args:
        n: How many operations accumulate into the value (size, sum length, step count).
        scale: Size of the quantities involved (a norm or the largest term; an array gives
            its largest magnitude); > 0.
        cond: Amplification of relative errors (condition number); >= 1.
        eps: The precision's epsilon: float64's by default, ``F32_EPS`` for values that went
            through float32 (a browser's animation times, meshcat's line points).
    """
    n, scale, cond = float(n), float(np.max(np.abs(scale))), float(cond)
    if not (n >= 1 and np.isfinite(n)):
        raise ValueError(f"rounding_bound: n must be >= 1 and finite, got {n}")
    if not (scale > 0 and np.isfinite(scale)):
        raise ValueError(f"rounding_bound: scale must be > 0 and finite, got {scale}")
    if not (cond >= 1 and np.isfinite(cond)):
        raise ValueError(f"rounding_bound: cond must be >= 1 and finite, got {cond}")
    return n * eps * scale * cond


def rounding_tolerance(
    n: float, scale: float, cond: float = 1.0, margin: float = MIN_MARGIN, eps: float = EPS
) -> float:
    """An absolute tolerance: ``margin`` x the rounding bound (margin >= 1000, the suite's rule)."""
    if not margin >= MIN_MARGIN:
        raise ValueError(f"rounding_tolerance: margin must be >= {MIN_MARGIN:g}, got {margin}")
    return margin * rounding_bound(n, scale, cond, eps)


def _worst(gap: np.ndarray, bad: np.ndarray) -> tuple[int, ...]:
    """Index of the largest failing gap (NaN counts as the largest)."""
    score = np.where(bad, np.where(np.isnan(gap), np.inf, gap), -np.inf)
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(score)), gap.shape))


def _explain(n: float, scale: float, cond: float, margin: float) -> str:
    bound = rounding_bound(n, scale, cond)
    return (
        f"rounding bound n*eps*scale*cond = {n:g}*{EPS:.3g}*{float(np.max(np.abs(scale))):.3g}*{cond:g}"
        f" = {bound:.3g}, margin {margin:g}x, tolerance {margin * bound:.3g}"
    )


def assert_within_rounding(
    actual,
    expected,
    *,
    n: float,
    scale: float,
    cond: float = 1.0,
    margin: float = MIN_MARGIN,
    what: str = "",
) -> None:
    """``|actual - expected| <= margin * rounding_bound(n, scale, cond)`` elementwise.

    On failure the message names the bound, the margin, the largest gap and where it is.
    """
    tol = rounding_tolerance(n, scale, cond, margin)
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    a, e = np.broadcast_arrays(a, e)
    gap = np.abs(a - e)
    bad = ~(gap <= tol)  # NaN counts as a failure
    if bad.any():
        worst = _worst(gap, bad)
        where = f" at index {worst}" if gap.ndim else ""
        raise AssertionError(
            f"{what + ': ' if what else ''}{int(bad.sum())} of {gap.size} values differ by more than"
            f" the tolerance; largest gap {gap[worst]:.3g}{where} (actual {float(a[worst])!r}, expected"
            f" {float(e[worst])!r}); {_explain(n, scale, cond, margin)}"
        )


def assert_at_least(
    actual,
    floor,
    *,
    n: float,
    scale: float,
    cond: float = 1.0,
    margin: float = MIN_MARGIN,
    what: str = "",
) -> None:
    """``actual >= floor - margin * rounding_bound(n, scale, cond)`` elementwise (a one-sided bound).

    For a value a computation guarantees to be at least ``floor`` in exact arithmetic (a clipped
    eigenvalue, a projected mass), measured through another rounded computation.
    """
    _assert_one_sided(actual, floor, -1.0, "below the floor", n, scale, cond, margin, what)


def assert_at_most(
    actual,
    ceiling,
    *,
    n: float,
    scale: float,
    cond: float = 1.0,
    margin: float = MIN_MARGIN,
    what: str = "",
) -> None:
    """``actual <= ceiling + margin * rounding_bound(n, scale, cond)`` elementwise (a one-sided bound).

    For a value a computation guarantees to be at most ``ceiling`` in exact arithmetic (a limit
    a trajectory generator or a clip respects), measured through another rounded computation.
    """
    _assert_one_sided(actual, ceiling, 1.0, "above the ceiling", n, scale, cond, margin, what)


def _assert_one_sided(actual, bound, sign: float, word: str, n, scale, cond, margin, what: str) -> None:
    """``sign * (actual - bound) <= margin * rounding_bound`` elementwise; else name the worst value."""
    tol = rounding_tolerance(n, scale, cond, margin)
    a = np.asarray(actual, dtype=float)
    bounds = np.broadcast_to(np.asarray(bound, dtype=float), a.shape)
    excess = sign * (a - bounds)
    bad = ~(excess <= tol)  # NaN counts as a failure
    if bad.any():
        worst = _worst(excess, bad)
        where = f" at index {worst}" if a.ndim else ""
        raise AssertionError(
            f"{what + ': ' if what else ''}{float(a[worst])!r}{where} is {excess[worst]:.3g} {word}"
            f" {float(bounds[worst])!r}, more than the tolerance; {_explain(n, scale, cond, margin)}"
        )
