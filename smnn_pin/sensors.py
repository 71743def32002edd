"""Joint sensors between the plant and the controller: encoder, velocity, noise, low-pass.

A :class:`JointSensor` implements :class:`~smnn_pin.sensors.Sensor`. At each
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

Continuous joints (nq = 2 per joint: cos, sin; nv = 1) need the sensor to know where each
joint's coordinates are (:meth:`JointSensor.bind` with the robot; :func:`make_sensor` binds it
when given the robot). Such a joint's encoder reads its angle ``atan2(sin, cos)`` in (-pi, pi],
quantized to the nearest count (a whole count: within half a count of the true angle), and gives
the controller the cos and sin of that reading. Its velocity by differences is the wrapped
difference of two readings, ``wrap(a_k - a_{k-1}) / (t_k - t_{k-1})`` with ``wrap`` into
[-pi, pi): the difference of the unwrapped angle for any motion slower than half a turn per
sample. Noise and low-pass act on that velocity as on any other.

The exact sensor is ``sensor=None`` in :func:`~smnn_pin.loop.simulate`
(no object at all). Scenarios describe a sensor as a plain dict of the
:class:`JointSensor` arguments (see :func:`make_sensor`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Mapping, Protocol, Sequence

import numpy as np

from .exceptions import ConfigurationError

#: Velocity sources of :class:`JointSensor`.
VELOCITY_SOURCES = ("measured", "fd")


class Sensor(Protocol):
    """What the controllers measure of the plant states (encoder, filters, noise), for B members."""

    def reset(self) -> None:
        """Forget internal state (filters, previous samples); reseed noise."""

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q, v) (B, nq), (B, nv) at sample time ``t`` from the true states."""

    def keep(self, mask: np.ndarray) -> None:
        """Keep only the members where ``mask`` (B,) is True."""

    def config(self) -> dict[str, Any]:
        """Plain-data description, for result files."""


class LowPass:
    """First-order low-pass y' = 2 pi fc (x - y), exact for an input held over each step.

    ``y_k = y_{k-1} + (1 - exp(-2 pi fc dt)) (x_k - y_{k-1})``; the first call
    returns its input (the filter starts at rest on the first value). The law
    is :meth:`step`, written over a leading member axis; the sensor and the
    practical SMNN's velocity filter call it with their members' cutoffs.

    Args:
        cutoff_hz: Cutoff frequency fc > 0 in [Hz].

    Raises:
        ConfigurationError: Cutoff not finite or not > 0.
    """

    def __init__(self, cutoff_hz: float):
        if isinstance(cutoff_hz, bool) or not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise ConfigurationError(f"Low-pass cutoff must be finite and > 0 [Hz], got {cutoff_hz!r}")
        self.cutoff_hz = float(cutoff_hz)
        #: 2 pi fc [rad/s], as a (1,) member array.
        self.omega = np.array([2.0 * math.pi * self.cutoff_hz])
        self.reset()

    @staticmethod
    def step(y: np.ndarray | None, x: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
        """One step of B filters: the new output (B, n).

        Args:
            y: The last outputs (B, n), or None (at rest: start on ``x``).
            x: The inputs (B, n).
            omega: 2 pi fc per member (B,) [rad/s].
            dt: Time since the previous step [s] (<= 0: restart on ``x``).
        """
        if y is None or dt <= 0:
            return np.array(x, dtype=float)
        return y + LowPass.gain(omega, dt) * (x - y)

    @staticmethod
    def gain(omega: np.ndarray, dt: float) -> np.ndarray:
        r"""The step's gain $1 - e^{-\omega\,dt}$ per member (B, 1), for ``dt`` > 0.

        A caller whose dt repeats may keep it: ``y + gain * (x - y)`` is then :meth:`step`.
        """
        return (1.0 - np.exp(-omega * dt))[:, None]

    def reset(self) -> None:
        """Forget the state: the next call starts the filter on its input."""
        self._y: np.ndarray | None = None

    def __call__(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Filter one sample ``x`` (n,) taken ``dt`` [s] after the previous one (a batch of one)."""
        self._y = self.step(self._y, np.asarray(x, dtype=float)[None], self.omega, dt)
        return self._y[0].copy()


@dataclass(frozen=True)
class JointLayout:
    """Where a robot's joints' coordinates are: (q, v) indices of 1-coordinate and continuous joints.

    Attributes:
        nq: Configuration size.
        nv: Velocity size.
        lin_q: q index of each 1-coordinate joint (revolute, prismatic).
        lin_v: Its v index.
        cont_q: q index of each continuous joint's cos (its sin follows).
        cont_v: Its v index.
    """

    nq: int
    nv: int
    lin_q: np.ndarray
    lin_v: np.ndarray
    cont_q: np.ndarray
    cont_v: np.ndarray

    @classmethod
    def of(cls, model: Any) -> JointLayout:
        """The layout of a Pinocchio model's joints (a joint with nq = 2, nv = 1 is continuous)."""
        joints = [model.joints[i] for i in range(1, model.njoints)]
        lin = [j for j in joints if j.nq == j.nv]
        cont = [j for j in joints if j.nq == 2 and j.nv == 1]
        if len(lin) + len(cont) != len(joints):
            raise ConfigurationError("The sensor reads revolute, prismatic and continuous joints only")

        def idx(js: list[Any], attr: str) -> np.ndarray:
            return np.array([getattr(j, attr) for j in js], dtype=int)

        return cls(
            int(model.nq),
            int(model.nv),
            idx(lin, "idx_q"),
            idx(lin, "idx_v"),
            idx(cont, "idx_q"),
            idx(cont, "idx_v"),
        )


class JointSensor:
    """Encoder, velocity source, noise and low-pass (see the module docstring), for B members.

    Built by its constructor it holds one member; :meth:`stack` puts B sensors
    (None: an exact one) into one object whose :meth:`measure` takes and gives
    (B, nq), (B, nv) states, each member as its own sensor would, bit for bit.

    Args:
        counts_per_rev: Encoder counts per revolution (integer >= 2), or None (exact position).
        velocity: ``"measured"`` (the true q') or ``"fd"`` (finite differences of the measured q).
        velocity_noise: Standard deviation >= 0 of the white noise on the velocity [rad/s].
        cutoff_hz: Cutoff of the velocity low-pass [Hz], or None (no filter).
        seed: Seed of the noise generator.

    Raises:
        ConfigurationError: A bad option (named, with its value and the valid range).
    """

    #: Per-member option arrays (leading member axis).
    member_arrays = ("_res", "_fd", "_noise", "_omega", "_seeds")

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
        self._res = np.array([np.nan if self.resolution is None else self.resolution])
        self._fd = np.array([velocity == "fd"])
        self._noise = np.array([self.velocity_noise])
        self._omega = np.array([0.0 if self.filter is None else self.filter.omega[0]])
        self._seeds = np.array([self.seed])
        self.size = 1
        #: The robot's joint layout (:meth:`bind`), or None: every coordinate is a joint's own.
        self.layout: JointLayout | None = None
        self.reset()

    def bind(self, robot: Any) -> JointSensor:
        """Tell the sensor where the robot's joint coordinates are (needed with continuous joints).

        Args:
            robot: A :class:`~smnn_pin.robot.Robot` (its Pinocchio model's joints are read).

        Returns:
            This sensor, bound.
        """
        self.layout = JointLayout.of(robot.model)
        return self

    @classmethod
    def stack(cls, sensors: Sequence[JointSensor | None]) -> JointSensor:
        """One sensor holding B members (None: an exact sensor), in order, reset."""
        if not sensors:
            raise ConfigurationError("Cannot stack zero sensors")
        members = [JointSensor() if s is None else s for s in sensors]
        out = copy.copy(members[0])
        out.layout = next((m.layout for m in members if m.layout is not None), None)
        for name in cls.member_arrays:
            setattr(out, name, np.concatenate([getattr(m, name) for m in members]))
        out.size = len(members)
        out.reset()
        return out

    def reset(self) -> None:
        """Forget the previous sample and the filter; reseed the noise."""
        self._rngs = [np.random.default_rng(int(sd)) for sd in self._seeds]
        self._t_prev: float | None = None
        self._q_prev: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self._quantized = np.flatnonzero(np.isfinite(self._res))
        self._noisy = np.flatnonzero(self._noise > 0)
        self._filtered = np.flatnonzero(self._omega > 0)
        self._lp_dt = 0.0  # the dt of the filter's gain below
        self._lp_gain = np.zeros((0, 1))

    def keep(self, mask: np.ndarray) -> None:
        """Keep only the members where ``mask`` (B,) is True."""
        idx = np.flatnonzero(mask)
        for name in self.member_arrays:
            setattr(self, name, getattr(self, name)[idx])
        self._rngs = [self._rngs[i] for i in idx]
        if self._q_prev is not None:
            self._q_prev = self._q_prev[idx]
        if self._y is not None:
            self._y = self._y[idx]
        self.size = len(idx)
        self._quantized = np.flatnonzero(np.isfinite(self._res))
        self._noisy = np.flatnonzero(self._noise > 0)
        self._filtered = np.flatnonzero(self._omega > 0)
        self._lp_gain = np.zeros((0, 1))  # other members: a new gain

    def quantize(self, q: np.ndarray) -> np.ndarray:
        """Encoder readings of ``q`` (B, nq): nearest multiple of each resolution (exact members: q).

        A continuous joint (a bound sensor) reads the nearest count of its angle, as its cos and sin.
        """
        out = np.array(q, dtype=float)
        rows = self._quantized
        if not rows.size:
            return out
        res = self._res[rows, None]
        layout = self.layout
        if layout is None or not layout.cont_q.size or layout.nq != out.shape[-1]:
            out[rows] = res * np.round(out[rows] / res)
            return out
        part, lin, cos = out[rows], layout.lin_q, layout.cont_q
        part[:, lin] = res * np.round(part[:, lin] / res)
        angle = res * np.round(np.arctan2(part[:, cos + 1], part[:, cos]) / res)
        part[:, cos], part[:, cos + 1] = np.cos(angle), np.sin(angle)
        out[rows] = part
        return out

    def _continuous(self, q: np.ndarray, v: np.ndarray) -> JointLayout | None:
        """The layout when the states have continuous joints, None when each coordinate is a joint.

        Raises:
            ConfigurationError: nq != nv and the sensor is not bound to such a robot.
        """
        nq, nv = np.shape(q)[-1], np.shape(v)[-1]
        layout = self.layout
        if layout is not None and layout.cont_q.size and (layout.nq, layout.nv) == (nq, nv):
            return layout
        if nq != nv:
            raise ConfigurationError(
                f"Encoder quantization and finite-difference velocity need nq == nv (no continuous "
                f"joints) or the sensor bound to the robot (JointSensor.bind), got q {np.shape(q)} "
                f"and v {np.shape(v)}"
            )
        return None

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q, q') at sample time ``t`` [s] from the true states (B, nq), (B, nv).

        Returns:
            (q_meas (B, nq), v_meas (B, nv)), fresh arrays.

        Raises:
            ConfigurationError: Continuous joints with an encoder or differences on an unbound sensor.
        """
        layout = self._continuous(q, v) if self._quantized.size or self._fd.any() else None
        q_meas = self.quantize(q)
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        v_meas = np.array(v, dtype=float)
        coords = q_meas
        if self._fd.any():
            fd = self._fd
            if layout is not None:  # the joints' coordinates: a continuous joint's angle
                coords = np.empty((q_meas.shape[0], layout.nv))
                coords[:, layout.lin_v] = q_meas[:, layout.lin_q]
                cos = layout.cont_q
                coords[:, layout.cont_v] = np.arctan2(q_meas[:, cos + 1], q_meas[:, cos])
            if dt <= 0:
                v_meas[fd] = 0.0
            else:
                step = coords[fd] - self._q_prev[fd]  # type: ignore[index]
                if layout is not None:  # an angle's step, wrapped into [-pi, pi)
                    cv = layout.cont_v
                    step[:, cv] = (step[:, cv] + math.pi) % (2.0 * math.pi) - math.pi
                v_meas[fd] = step / dt
        for b in self._noisy:
            v_meas[b] = v_meas[b] + self._rngs[b].normal(0.0, self._noise[b], size=v_meas.shape[1])
        rows = self._filtered
        if rows.size:
            y_prev = None if self._y is None else self._y[rows]
            if y_prev is None or dt <= 0:
                y = LowPass.step(y_prev, v_meas[rows], self._omega[rows], dt)
            else:  # LowPass.step, its gain kept while dt repeats
                if dt != self._lp_dt or len(self._lp_gain) != rows.size:
                    self._lp_dt, self._lp_gain = dt, LowPass.gain(self._omega[rows], dt)
                y = y_prev + self._lp_gain * (v_meas[rows] - y_prev)
            if self._y is None:
                self._y = np.zeros(v_meas.shape)
            self._y[rows] = y
            v_meas[rows] = y
        self._t_prev, self._q_prev = t, coords
        return q_meas, v_meas

    def config(self) -> dict[str, Any]:
        """Plain-data description of the first member, for result files."""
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


def make_sensor(spec: Mapping[str, Any] | None, seed: int = 0, robot: Any = None) -> JointSensor | None:
    """A :class:`JointSensor` from a plain-data spec (a scenario's ``sensor`` field).

    Args:
        spec: None (exact sensors) or the :class:`JointSensor` keyword arguments;
            ``seed`` defaults to ``seed``.
        seed: Default noise seed (the scenario's).
        robot: The robot it measures (:meth:`JointSensor.bind`: needed with continuous joints), or None.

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
    sensor = JointSensor(**options)
    return sensor if robot is None else sensor.bind(robot)
