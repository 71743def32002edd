"""The plant: the true robot, friction, disturbance torque, timed events, torque limits.

Paper Eq. 1: ``M(q) q'' + Vm(q, q') q' + G(q) + F(q') + TL(t) = tau``, so the
plant's acceleration is ``ABA(q, q', tau - F(q') - TL(t))`` on the *true* model.
The state is advanced by classical RK4 with a fixed step h while the torque is
held (zero-order hold of the digital controller).

Every ABA call uses Pinocchio's WORLD convention, the one its batched
``abaInParallel`` uses, so that a member of a lockstep batch
(:mod:`smnn_pin.batch`) reproduces the single run bit for bit (the two
conventions differ by rounding, which chattering controllers amplify).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError, ShapeError
from .robot import Payload, Robot

#: Convention of every ABA call (see the module docstring).
ABA_CONVENTION = pin.Convention.WORLD


def as_joint_vector(value: Any, nv: int, name: str, *, nonnegative: bool = True) -> np.ndarray:
    """Broadcast a scalar or (nv,) value to a float (nv,) array, checking it.

    Raises:
        ShapeError: Not a scalar nor (nv,).
        ConfigurationError: Not finite, or negative when ``nonnegative``.
    """
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.shape == (1,):
        arr = np.full(nv, arr[0])
    if arr.shape != (nv,):
        raise ShapeError(name, f"() or ({nv},)", arr.shape)
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite, got {arr.tolist()}")
    if nonnegative and np.any(arr < 0):
        raise ConfigurationError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr


@dataclass(frozen=True)
class Friction:
    """Per-joint viscous plus Coulomb friction F(q') = b q' + c sgn(q').

    Args:
        viscous: b (nv,) in [N m s/rad].
        coulomb: c (nv,) in [N m].
    """

    viscous: np.ndarray
    coulomb: np.ndarray

    @classmethod
    def create(cls, nv: int, viscous: Any = 0.0, coulomb: Any = 0.0) -> Friction:
        """Checked constructor broadcasting scalars to (nv,)."""
        return cls(
            as_joint_vector(viscous, nv, "viscous friction"),
            as_joint_vector(coulomb, nv, "Coulomb friction"),
        )

    @classmethod
    def paper_case2(cls, nv: int = 2) -> Friction:
        """The paper's Case 2: F = 12 q' + 0.5 sgn(q') on each joint."""
        return cls.create(nv, 12.0, 0.5)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """F(q') (nv,)."""
        return self.viscous * v + self.coulomb * np.sign(v)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        return {"viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist()}


@dataclass(frozen=True)
class Disturbance:
    """Disturbance torque TL(t) = amplitude sin(omega t), switched on at ``t_on``.

    Args:
        amplitude: (nv,) in [N m].
        omega: Angular frequency in [rad/s].
        t_on: Switch-on time in [s].
    """

    amplitude: np.ndarray
    omega: float = 5.0
    t_on: float = 6.0

    @classmethod
    def create(cls, nv: int, amplitude: Any, omega: float = 5.0, t_on: float = 6.0) -> Disturbance:
        """Checked constructor broadcasting a scalar amplitude to (nv,)."""
        if not (np.isfinite(omega) and np.isfinite(t_on) and t_on >= 0):
            raise ConfigurationError(
                f"Disturbance omega and t_on must be finite, t_on >= 0; got {omega}, {t_on}"
            )
        return cls(as_joint_vector(amplitude, nv, "disturbance amplitude", nonnegative=False), omega, t_on)

    def torque(self, t: float) -> np.ndarray | None:
        """TL(t) (nv,), or None before ``t_on``."""
        if t < self.t_on:
            return None
        return self.amplitude * np.sin(self.omega * t)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        return {"amplitude": self.amplitude.tolist(), "omega": self.omega, "t_on": self.t_on}


@dataclass(frozen=True)
class PayloadEvent:
    """At time ``t`` [s], the true robot carries ``payload`` (None removes it)."""

    t: float
    payload: Payload | None

    def describe(self) -> str:
        """One-line label for plots and logs."""
        if self.payload is None:
            return "payload removed"
        return f"payload {self.payload.mass:g} kg at {self.payload.frame}"

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        return {"t": self.t, "payload": None if self.payload is None else self.payload.to_dict()}


class Plant:
    """The simulated (true) system.

    Args:
        robot: The *true* robot; the plant takes its own copy. A payload it
            carries is part of the plant from t = 0 (events may change it).
        friction: Joint friction, or None.
        disturbance: Disturbance torque, or None.
        payload_events: Payload changes in time order.
        torque_limit: None (no limit), ``"urdf"`` (the URDF effort limits), or
            a scalar / (nv,) limit in [N m]; the applied torque is clipped per joint.

    Raises:
        ConfigurationError: Bad limits or events.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        friction: Friction | None = None,
        disturbance: Disturbance | None = None,
        payload_events: Sequence[PayloadEvent] = (),
        torque_limit: Any = None,
    ):
        self.robot = robot.copy()
        #: Payload the true robot carries at t = 0 (restored by :meth:`reset`).
        self.initial_payload = robot.payload
        self.nv = robot.nv
        self.friction = friction
        self.disturbance = disturbance
        self.payload_events = tuple(sorted(payload_events, key=lambda e: e.t))
        arrays = {}
        if friction is not None:
            arrays.update({"viscous friction": friction.viscous, "Coulomb friction": friction.coulomb})
        if disturbance is not None:
            arrays["disturbance amplitude"] = disturbance.amplitude
        for label, arr in arrays.items():
            if np.shape(arr) != (self.nv,):
                raise ShapeError(label, (self.nv,), np.shape(arr))
        self.torque_limit_spec = torque_limit
        if torque_limit is None:
            self.torque_limit: np.ndarray | None = None
        elif isinstance(torque_limit, str):
            if torque_limit != "urdf":
                raise ConfigurationError(
                    f'torque_limit must be None, "urdf" or numbers, got "{torque_limit}"'
                )
            limit = robot.effort_limit
            if np.any(limit <= 0) or not np.all(np.isfinite(limit)):
                raise ConfigurationError(
                    f"The URDF of {robot.name} has no usable effort limits: {limit.tolist()}"
                )
            self.torque_limit = limit
        else:
            limit = as_joint_vector(torque_limit, self.nv, "torque limit", nonnegative=False)
            if np.any(limit <= 0):
                raise ConfigurationError(f"torque limit must be > 0, got {limit.tolist()}")
            self.torque_limit = limit
        self._next_event = 0

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the start: the initial payload (if any), no event applied."""
        self.robot.set_payload(self.initial_payload)
        self._next_event = 0

    def scheduled_events(self) -> list[tuple[float, str]]:
        """(time, label) of every planned change: payload events and the disturbance switch-on."""
        planned = [(float(e.t), e.describe()) for e in self.payload_events]
        if self.disturbance is not None:
            planned.append((float(self.disturbance.t_on), "disturbance on"))
        return sorted(planned, key=lambda item: item[0])

    def apply_events(self, t: float) -> list[str]:
        """Apply the payload events due at or before ``t``; return their labels."""
        applied = []
        events = self.payload_events
        while self._next_event < len(events) and events[self._next_event].t <= t + 1e-12:
            event = events[self._next_event]
            self.robot.set_payload(event.payload)
            applied.append(event.describe())
            self._next_event += 1
        return applied

    def limit(self, tau: np.ndarray) -> np.ndarray:
        """The torque the actuators apply (clipped per joint when limited)."""
        if self.torque_limit is None:
            return tau
        return np.clip(tau, -self.torque_limit, self.torque_limit)

    def external_torque(self, t: float, v: np.ndarray) -> np.ndarray | None:
        """F(q') + TL(t), or None when both are absent."""
        out = None
        if self.friction is not None:
            out = self.friction.torque(v)
        if self.disturbance is not None:
            tl = self.disturbance.torque(t)
            if tl is not None:
                out = tl if out is None else out + tl
        return out

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Q'' = ABA(q, q', tau - F(q') - TL(t)) on the true model."""
        ext = self.external_torque(t, v)
        tau_net = tau if ext is None else tau - ext
        return pin.aba(self.robot.model, self.robot.data, q, v, tau_net, ABA_CONVENTION)

    # ------------------------------------------------------------- integrate
    def advance(
        self, t0: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n_sub: int, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``n_sub`` RK4 steps of size ``h`` from (q, v) at ``t0`` with ``tau`` held.

        Returns:
            (q, v) at ``t0 + n_sub h``.
        """
        if not self.robot.is_euclidean:
            return self._advance_lie(t0, q, v, tau, n_sub, h)
        model, data, aba, world = self.robot.model, self.robot.data, pin.aba, ABA_CONVENTION
        smooth = self.friction is None and (
            self.disturbance is None or t0 + n_sub * h <= self.disturbance.t_on
        )
        if smooth:  # no state- or time-dependent external torque: ABA directly

            def acc(t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
                return aba(model, data, q, v, tau, world)

        else:
            acc = self.acceleration
        h2, h6, hh2, hh6 = 0.5 * h, h / 6.0, 0.5 * h * h, h * h / 6.0
        hh4 = 0.25 * h * h
        for j in range(n_sub):
            # Classical RK4 on (q' = v, v' = a) with the q stages folded:
            # q2 = q + h/2 v, q3 = q2 + h^2/4 a1, q4 = q + h v + h^2/2 a2,
            # q+ = q + h v + h^2/6 (a1 + a2 + a3). 24 vector operations per step.
            t = t0 + j * h
            a1 = acc(t, q, v, tau)
            q2 = q + h2 * v
            a2 = acc(t + h2, q2, v + h2 * a1, tau)
            a3 = acc(t + h2, q2 + hh4 * a1, v + h2 * a2, tau)
            qhv = q + h * v
            a4 = acc(t + h, qhv + hh2 * a2, v + h * a3, tau)
            q = qhv + hh6 * (a1 + a2 + a3)
            v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        return q, v

    def _advance_lie(
        self, t0: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n_sub: int, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """RK4 on the configuration manifold (continuous joints): stages via pin.integrate."""
        model = self.robot.model
        integ = pin.integrate
        acc = self.acceleration
        h2 = 0.5 * h
        for j in range(n_sub):
            t = t0 + j * h
            a1 = acc(t, q, v, tau)
            v2 = v + h2 * a1
            a2 = acc(t + h2, integ(model, q, h2 * v), v2, tau)
            v3 = v + h2 * a2
            a3 = acc(t + h2, integ(model, q, h2 * v2), v3, tau)
            v4 = v + h * a3
            a4 = acc(t + h, integ(model, q, h * v3), v4, tau)
            q = integ(model, q, (h / 6.0) * (v + 2.0 * (v2 + v3) + v4))
            v = v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        return q, v

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        limit = self.torque_limit
        return {
            "robot": self.robot.source,
            "initial_payload": None if self.initial_payload is None else self.initial_payload.to_dict(),
            "friction": None if self.friction is None else self.friction.to_dict(),
            "disturbance": None if self.disturbance is None else self.disturbance.to_dict(),
            "payload_events": [e.to_dict() for e in self.payload_events],
            "torque_limit": None if limit is None else limit.tolist(),
            "torque_limit_spec": self.torque_limit_spec
            if isinstance(self.torque_limit_spec, (str, type(None)))
            else np.atleast_1d(self.torque_limit_spec).tolist(),
        }
