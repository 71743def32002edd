"""Joint sensors between the plant and the controller: encoder, velocity, noise, low-pass.

A :class:`JointSensor` implements :class:`~smnn_pin.simulate.Sensor`. At each
controller sample t_k it turns the true state (q, q') into what a real arm's
electronics would give the controller:

* position: an encoder of N counts per revolution, ``q_meas = r round(q / r)``
  with r = 2 pi / N [rad] (nearest count; ``None`` = exact position);
* velocity: either *measured* (the true q') or by *finite differences* of the
  measured position at the controller period, ``(q_meas_k - q_meas_{k-1}) / (t_k - t_{k-1})``
  (0 at the first sample, which has no predecessor);
* white Gaussian noise of standard deviation ``velocity_noise`` [rad/s] added
  to that velocity (seeded; ``reset()`` reseeds, so runs repeat exactly);
* an optional first-order low-pass of cutoff ``cutoff_hz`` on the velocity,
  discretised exactly for a held input (see :class:`LowPass`), started at the
  first sample's value.

The exact sensor is ``sensor=None`` in :func:`~smnn_pin.simulate.simulate`
(no object at all). Scenarios describe a sensor as a plain dict of the
:class:`JointSensor` arguments (see :func:`make_sensor`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from .exceptions import ConfigurationError

#: Velocity sources of :class:`JointSensor`.
VELOCITY_SOURCES = ("measured", "fd")


class LowPass:
    """First-order low-pass y' = 2 pi fc (x - y), exact for an input held over each step.

    ``y_k = y_{k-1} + (1 - exp(-2 pi fc dt)) (x_k - y_{k-1})``; the first call
    returns its input (the filter starts at rest on the first value).

    Args:
        cutoff_hz: Cutoff frequency fc > 0 in [Hz].

    Raises:
        ConfigurationError: Cutoff not finite or not > 0.
    """

    def __init__(self, cutoff_hz: float):
        if isinstance(cutoff_hz, bool) or not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise ConfigurationError(f"Low-pass cutoff must be finite and > 0 [Hz], got {cutoff_hz!r}")
        self.cutoff_hz = float(cutoff_hz)
        self._omega = 2.0 * math.pi * self.cutoff_hz
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next call starts the filter on its input."""
        self._y: np.ndarray | None = None

    def __call__(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Filter one sample ``x`` taken ``dt`` [s] after the previous one."""
        if self._y is None or dt <= 0:
            self._y = np.array(x, dtype=float)
        else:
            alpha = 1.0 - math.exp(-self._omega * dt)
            self._y = self._y + alpha * (x - self._y)
        return self._y.copy()


class JointSensor:
    """Encoder, velocity source, noise and low-pass (see the module docstring).

    Args:
        counts_per_rev: Encoder counts per revolution (integer >= 2), or None (exact position).
        velocity: ``"measured"`` (the true q') or ``"fd"`` (finite differences of the measured q).
        velocity_noise: Standard deviation >= 0 of the white noise on the velocity [rad/s].
        cutoff_hz: Cutoff of the velocity low-pass [Hz], or None (no filter).
        seed: Seed of the noise generator.

    Raises:
        ConfigurationError: A bad option (named, with its value and the valid range).
    """

    def __init__(
        self,
        counts_per_rev: int | None = None,
        velocity: str = "measured",
        velocity_noise: float = 0.0,
        cutoff_hz: float | None = None,
        seed: int = 0,
    ):
        if counts_per_rev is not None and (
            isinstance(counts_per_rev, bool)
            or not isinstance(counts_per_rev, (int, np.integer))
            or counts_per_rev < 2
        ):
            raise ConfigurationError(
                f"counts_per_rev must be None or an integer >= 2, got {counts_per_rev!r}"
            )
        if velocity not in VELOCITY_SOURCES:
            raise ConfigurationError(
                f'Unknown velocity source "{velocity}"; valid sources: {list(VELOCITY_SOURCES)}'
            )
        if isinstance(velocity_noise, bool) or not (np.isfinite(velocity_noise) and velocity_noise >= 0):
            raise ConfigurationError(
                f"velocity_noise must be finite and >= 0 [rad/s], got {velocity_noise!r}"
            )
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ConfigurationError(f"sensor seed must be an integer, got {seed!r}")
        #: Counts per revolution (None: exact position) and the resolution 2 pi / counts [rad].
        self.counts_per_rev: int | None = None
        self.resolution: float | None = None
        if counts_per_rev is not None:
            self.counts_per_rev = int(counts_per_rev)
            self.resolution = 2.0 * math.pi / self.counts_per_rev
        self.velocity = velocity
        self.velocity_noise = float(velocity_noise)
        self.filter = None if cutoff_hz is None else LowPass(cutoff_hz)
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        """Forget the previous sample and the filter; reseed the noise."""
        self._rng = np.random.default_rng(self.seed)
        self._t_prev: float | None = None
        self._q_prev: np.ndarray | None = None
        if self.filter is not None:
            self.filter.reset()

    def quantize(self, q: np.ndarray) -> np.ndarray:
        """Encoder reading of ``q``: the nearest multiple of the resolution (``q`` itself if exact)."""
        if self.resolution is None:
            return np.array(q, dtype=float)
        return self.resolution * np.round(np.asarray(q) / self.resolution)

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q, q') at sample time ``t`` [s] from the true state.

        Returns:
            (q_meas (nq,), v_meas (nv,)), fresh arrays.
        """
        if (self.resolution is not None or self.velocity == "fd") and np.shape(q) != np.shape(v):
            raise ConfigurationError(
                f"Encoder quantization and finite-difference velocity need nq == nv (no continuous "
                f"joints), got q {np.shape(q)} and v {np.shape(v)}"
            )
        q_meas = self.quantize(q)
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        if self.velocity == "fd":
            v_meas = np.zeros_like(q_meas) if dt <= 0 else (q_meas - self._q_prev) / dt
        else:
            v_meas = np.array(v, dtype=float)
        if self.velocity_noise > 0:
            v_meas = v_meas + self._rng.normal(0.0, self.velocity_noise, size=v_meas.shape)
        if self.filter is not None:
            v_meas = self.filter(v_meas, dt)
        self._t_prev, self._q_prev = t, q_meas
        return q_meas, v_meas

    def config(self) -> dict[str, Any]:
        """Plain-data description, for result files."""
        return {
            "type": "joint",
            "counts_per_rev": self.counts_per_rev,
            "resolution_rad": self.resolution,
            "quantization": "nearest count",
            "velocity": self.velocity,
            "velocity_noise": self.velocity_noise,
            "cutoff_hz": None if self.filter is None else self.filter.cutoff_hz,
            "filter": "first order, exact for held input" if self.filter is not None else None,
            "seed": self.seed,
        }


def make_sensor(spec: Mapping[str, Any] | None, seed: int = 0) -> JointSensor | None:
    """A :class:`JointSensor` from a plain-data spec (a scenario's ``sensor`` field).

    Args:
        spec: None (exact sensors) or the :class:`JointSensor` keyword arguments;
            ``seed`` defaults to ``seed``.
        seed: Default noise seed (the scenario's).

    Returns:
        The sensor, or None for exact sensors.

    Raises:
        ConfigurationError: Unknown keys (lists the valid ones) or bad values.
    """
    if spec is None:
        return None
    if not isinstance(spec, Mapping):
        raise ConfigurationError(f"A sensor spec must be None or a dict, got {type(spec).__name__}")
    valid = ("counts_per_rev", "velocity", "velocity_noise", "cutoff_hz", "seed")
    unknown = sorted(set(spec) - set(valid))
    if unknown:
        raise ConfigurationError(f"Unknown sensor options {unknown}; valid options: {list(valid)}")
    options = {"seed": seed, **spec}
    return JointSensor(**options)
