"""The plant: the true robot, friction, disturbance torque, timed events, torque limits.

Paper Eq. 1: ``M(q) q'' + Vm(q, q') q' + G(q) + F(q') + TL(t) = tau``, so the
plant's acceleration is ``ABA(q, q', tau - F(q') - TL(t))`` on the *true* model.
The state is advanced by classical RK4 with a fixed step h while the torque is
held (zero-order hold of the digital controller).

The law is written once, over a leading member axis: :class:`PlantBatch`
advances B plants of one robot together ((B, nq), (B, nv) states; one ABA call
per RK4 stage, ``pin.aba`` for a batch of one, ``pin.abaInParallel`` per
distinct true model for more, see :mod:`smnn_pin.dynamics`). :class:`Plant`
describes one plant (its robot, friction, disturbance, events, limits); its
:meth:`Plant.advance` is a batch of one.

:class:`Plant` implements the plant contract :class:`smnn_pin.plants.SampledPlant`
(``reset(q0, v0)``, ``apply_events(t)``, ``step(t, tau, ts)``, ``state()``): the same
compiled (or numpy) RK4 as the batch, one member, its state held by the plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import pinocchio as pin

from . import kernels
from .checks import as_joint_vector, effort_limits, positive_joint_vector
from .dynamics import ABA_CONVENTION, MIN_COLUMNS, BatchModel, ModelPools, model_key
from .exceptions import ConfigurationError, ShapeError
from .robot import Payload, Robot

__all__ = [
    "ABA_CONVENTION",
    "Disturbance",
    "Friction",
    "PayloadEvent",
    "Plant",
    "PlantBatch",
    "as_joint_vector",
]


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
        """F(q') for velocities of any leading shape ((nv,), or (B, nv) with (B, nv) coefficients)."""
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

    @staticmethod
    def law(amplitude: np.ndarray, omega: float, t: float) -> np.ndarray:
        """TL = amplitude sin(omega t) once switched on; ``amplitude`` (nv,) or (B, nv)."""
        return amplitude * np.sin(omega * t)

    def torque(self, t: float) -> np.ndarray | None:
        """TL(t) (nv,), or None before ``t_on``."""
        if t < self.t_on:
            return None
        return self.law(self.amplitude, self.omega, t)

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


def initial_state(q0: np.ndarray, v0: np.ndarray | None, nq: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """A plant's initial state as float copies: q0 (nq,) and v0 (nv,), v0 zero when None.

    Raises:
        ShapeError: q0 or v0 of the wrong size.
    """
    q = np.array(q0, dtype=float)
    v = np.zeros(nv) if v0 is None else np.array(v0, dtype=float)
    if q.shape != (nq,):
        raise ShapeError("q0", (nq,), q.shape)
    if v.shape != (nv,):
        raise ShapeError("v0", (nv,), v.shape)
    return q, v


class Plant:
    """The simulated (true) system, behind the plant contract :class:`~smnn_pin.plants.SampledPlant`.

    Args:
        robot: The *true* robot; the plant takes its own copy. A payload it
            carries is part of the plant from t = 0 (events may change it).
        friction: Joint friction, or None.
        disturbance: Disturbance torque, or None.
        payload_events: Payload changes in time order.
        torque_limit: None (no limit), ``"urdf"`` (the URDF effort limits), or
            a scalar / (nv,) limit in [N m]; the applied torque is clipped per joint
            (by the control loop, which hands the plant the clipped torque).
        substep: RK4 step h [s] of :meth:`step` (the contract's one-sample advance);
            :func:`~smnn_pin.simulate.simulate` and batches take theirs as an argument.

    Raises:
        ConfigurationError: Bad limits, events or substep.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        friction: Friction | None = None,
        disturbance: Disturbance | None = None,
        payload_events: Sequence[PayloadEvent] = (),
        torque_limit: Any = None,
        substep: float = 1e-4,
    ):
        if not (np.isfinite(substep) and substep > 0):
            raise ConfigurationError(f"substep must be > 0 [s], got {substep}")
        self.robot = robot.copy()
        self.nq = robot.nq
        self.substep = float(substep)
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
            self.torque_limit = effort_limits(robot.effort_limit, robot.name)  # inf: a joint without one
        else:
            self.torque_limit = positive_joint_vector(torque_limit, self.nv, "torque limit")
        self._next_event = 0
        self._one: PlantBatch | None = None
        self._q: np.ndarray | None = None
        self._v: np.ndarray | None = None
        self._step: tuple[float, Callable[..., Any]] | None = None

    # ------------------------------------------------------------------ state
    def reset(self, q0: np.ndarray | None = None, v0: np.ndarray | None = None) -> None:
        """Back to the start: the initial payload (if any), no event applied; the state (q0, v0).

        Args:
            q0: Configuration (nq,) at t = 0; None leaves the plant without a state (the
                batch path holds the states itself).
            v0: Velocity (nv,) at t = 0; default zero.

        Raises:
            ShapeError: q0 or v0 of the wrong size.
        """
        self.robot.set_payload(self.initial_payload)
        self._next_event = 0
        self._step = None
        if self._one is not None:
            self._one.choose_kernel()
        if q0 is None:
            self._q = self._v = None
            return
        self._q, self._v = initial_state(q0, v0, self.nq, self.nv)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The state (q (nq,), v (nv,)) now, as copies.

        Raises:
            ConfigurationError: No state yet (``reset(q0, v0)`` first).
        """
        if self._q is None or self._v is None:
            raise ConfigurationError("The plant has no state yet: call reset(q0, v0) first")
        return self._q.copy(), self._v.copy()

    def step(self, t: float, tau: np.ndarray, ts: float) -> None:
        """Advance the state from ``t`` to ``t + ts`` with ``tau`` (nv,) held (RK4 at :attr:`substep`).

        The same call of the compiled kernel (or the same numpy RK4) as a batch of one, so a
        loop driving this method gets the bits of :func:`~smnn_pin.simulate.simulate`.

        Raises:
            ConfigurationError: No state yet, or ``ts`` not an integer multiple of the substep.
            ShapeError: ``tau`` not (nv,).
        """
        if self._q is None or self._v is None:
            raise ConfigurationError("The plant has no state yet: call reset(q0, v0) first")
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.nv,):
            raise ShapeError("tau", (self.nv,), tau.shape)
        if self._step is None or self._step[0] != ts:
            n_sub = int(round(ts / self.substep))
            if n_sub < 1 or abs(n_sub * self.substep - ts) > 1e-9 * ts:
                raise ConfigurationError(
                    f"ts = {ts} s must be an integer multiple of the plant's substep = {self.substep} s"
                )
            self._step = (ts, self.batch_of_one().stepper(n_sub, self.substep))
        q, v, _ = self._step[1](float(t), self._q[None], self._v[None], tau[None])
        self._q, self._v = q[0], v[0]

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

    def batch_of_one(self) -> PlantBatch:
        """This plant as a :class:`PlantBatch` of one (it reads this plant's robot as it is now)."""
        if self._one is None:
            self._one = PlantBatch([self])
        return self._one

    def limit(self, tau: np.ndarray) -> np.ndarray:
        """The torque (nv,) the actuators apply (clipped per joint when limited)."""
        return self.batch_of_one().limit(np.asarray(tau)[None])[0]

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Q'' = ABA(q, q', tau - F(q') - TL(t)) (nv,) on the true model."""
        return self.batch_of_one().acceleration(t, q[None], v[None], tau[None])[0]

    def advance(
        self, t0: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n_sub: int, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``n_sub`` RK4 steps of size ``h`` from (q, v) at ``t0`` with ``tau`` held.

        Returns:
            (q, v) at ``t0 + n_sub h``.
        """
        qb, vb = self.batch_of_one().advance(t0, q[None], v[None], np.asarray(tau)[None], n_sub, h)
        return qb[0], vb[0]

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


class PlantBatch:
    """B plants of one robot advanced together: the plant's law, written once over the member axis.

    Members may differ in friction, disturbance, payload events and torque limits;
    they share the robot (configuration space). An absent option is a neutral row
    (zero friction or amplitude, an infinite limit), and a member whose row is
    neutral gets the numbers it would get alone.

    Args:
        plants: The members' plants (kept by reference: their robots carry the payloads).
        threads: Threads of the batched ABA calls (B > 1).
        min_columns: Fewest members per thread in a batched call.
    """

    def __init__(self, plants: Sequence[Plant], threads: int = 1, min_columns: int = MIN_COLUMNS):
        if not plants:
            raise ConfigurationError("A plant batch needs at least one plant")
        self.plants = list(plants)
        robot = self.plants[0].robot
        self.nv, self.nq = robot.nv, robot.nq
        self.euclidean = robot.is_euclidean
        self.threads = threads
        self.min_columns = min_columns
        self.pools = ModelPools(threads)
        b, nv = len(self.plants), self.nv
        visc, coul = np.zeros((b, nv)), np.zeros((b, nv))
        self.amp = np.zeros((b, nv))
        self.omega = np.zeros(b)
        self.t_on = np.full(b, np.inf)
        self.tlim = np.full((b, nv), np.inf)
        self.fric = np.zeros(b, dtype=bool)
        for i, plant in enumerate(self.plants):
            if plant.friction is not None:
                self.fric[i] = True
                visc[i], coul[i] = plant.friction.viscous, plant.friction.coulomb
            if plant.disturbance is not None:
                self.amp[i] = plant.disturbance.amplitude
                self.omega[i] = plant.disturbance.omega
                self.t_on[i] = plant.disturbance.t_on
            if plant.torque_limit is not None:
                self.tlim[i] = plant.torque_limit
        self.friction = Friction(visc, coul)
        self._refresh()

    @property
    def size(self) -> int:
        """Members B."""
        return len(self.plants)

    def _refresh(self) -> None:
        self.any_fric = bool(self.fric.any())
        self.any_limit = bool(np.isfinite(self.tlim).any())
        self.omegas = sorted({float(w) for w in self.omega[np.isfinite(self.t_on)]})
        self.first_on = float(self.t_on.min()) if self.size else np.inf
        self._groups: list[tuple[Any, Any]] | None = None
        self._stages: tuple[Any, ...] | None = None
        self._single = (
            BatchModel(self.plants[0].robot.model, self.plants[0].robot.data) if self.size else None
        )
        self._kernel: Any = None
        self._compiled = kernels.compiled()
        self._nthreads = self._threads_for(self.size)

    def reset(self) -> None:
        """Every plant back to its start (initial payload, no event applied); choose the kernel.

        The implementation (:mod:`smnn_pin.kernels`) is chosen here, once per run.
        """
        for plant in self.plants:
            plant.reset()
        self.choose_kernel()

    def choose_kernel(self) -> None:
        """Choose the implementation (:mod:`smnn_pin.kernels`) again; forget the model groups."""
        self._groups = None
        self._compiled = kernels.compiled()

    @property
    def kernel(self) -> str:
        """``"compiled"`` or ``"numpy"``: the implementation :meth:`advance` runs."""
        return "numpy" if self._compiled is None else "compiled"

    def _compiled_kernel(self) -> Any:
        """The compiled kernel of these members (their models by reference), made on first use."""
        if self._kernel is None:
            kern = self._compiled.Kernel([p.robot.model for p in self.plants])  # type: ignore[union-attr]
            kern.set_external(
                self.friction.viscous, self.friction.coulomb, self.amp, self.omega, self.t_on, self.any_fric
            )
            self._kernel = kern
        return self._kernel

    def keep(self, mask: np.ndarray) -> None:
        """Keep only the members where ``mask`` (B,) is True."""
        idx = np.flatnonzero(mask)
        self.plants = [self.plants[i] for i in idx]
        self.friction = Friction(self.friction.viscous[idx], self.friction.coulomb[idx])
        for name in ("amp", "omega", "t_on", "tlim", "fric"):
            setattr(self, name, getattr(self, name)[idx])
        self._refresh()

    def next_event_time(self) -> float:
        """Earliest pending payload event of any member (inf if none)."""
        times = [
            p.payload_events[p._next_event].t for p in self.plants if p._next_event < len(p.payload_events)
        ]
        return min(times, default=np.inf)

    def apply_events(self, t: float) -> list[tuple[int, str]]:
        """Apply the payload events due at or before ``t``; (member, label) of each."""
        out = [(i, label) for i, plant in enumerate(self.plants) for label in plant.apply_events(t)]
        if out:
            self._groups = None
        return out

    def limit(self, tau: np.ndarray) -> np.ndarray:
        """The torques (B, nv) the actuators apply (clipped per joint where limited)."""
        if not self.any_limit:
            return tau
        return np.clip(tau, -self.tlim, self.tlim)

    # ------------------------------------------------------------- dynamics
    def _aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if len(q) == 1:
            return self._single.aba(q, v, tau)  # type: ignore[union-attr]
        if self._groups is None:
            by_key: dict[bytes, list[int]] = {}
            for i, plant in enumerate(self.plants):
                by_key.setdefault(model_key(plant.robot.model), []).append(i)
            self._groups = [
                (
                    self.pools.pool(key, self.plants[pos[0]].robot.model),
                    slice(None) if len(pos) == self.size else np.array(pos),
                )
                for key, pos in by_key.items()
            ]
        groups = self._groups
        threads = self._threads_for
        if len(groups) == 1:
            out = np.empty(v.shape)
            pin.abaInParallel(threads(len(out)), groups[0][0], q.T, v.T, tau.T, out.T)
            return out
        out = np.empty(v.shape)
        for pool, pos in groups:
            part = np.empty((len(pos), self.nv))
            pin.abaInParallel(threads(len(pos)), pool, q[pos].T, v[pos].T, tau[pos].T, part.T)
            out[pos] = part
        return out

    def _threads_for(self, columns: int) -> int:
        return max(1, min(self.threads, columns // self.min_columns))

    def _external(self, t: float, v: np.ndarray, dist: bool) -> np.ndarray | None:
        """F(q') + TL(t) (B, nv), or None when no member has either now (``dist``: TL may be on)."""
        ext = self.friction.torque(v) if self.any_fric else None
        if dist and t >= self.first_on:
            on = t >= self.t_on
            tl = np.zeros(v.shape)
            law = Disturbance.law
            for w in self.omegas:
                sel = on & (self.omega == w)
                if sel.all():
                    tl = law(self.amp, w, t)
                elif sel.any():
                    tl[sel] = law(self.amp[sel], w, t)
            ext = tl if ext is None else ext + tl
        return ext

    def acceleration(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dist: bool = True
    ) -> np.ndarray:
        """Q'' = ABA(q, q', tau - F(q') - TL(t)) (B, nv) on each member's true model."""
        ext = self._external(t, v, dist)
        return self._aba(q, v, tau if ext is None else tau - ext)

    def stepper(
        self, n_sub: int, h: float
    ) -> Callable[[float, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, float]]:
        """``step(t0, q, v, tau) -> (q, v, |q|^2 + |v|^2)``: :meth:`advance` by one sample.

        The loop's per-sample call (with the compiled kernel it goes straight to it); the
        squared norm of the new states of all members feeds the loop's divergence check.
        Valid until the members change (:meth:`keep`) or :meth:`reset` (take a new one then).
        """
        if self._compiled is None:
            vdot = np.vdot

            def step_numpy(t0: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Any:
                q, v = self.advance(t0, q, v, tau, n_sub, h)
                return q, v, float(vdot(q, q) + vdot(v, v))

            return step_numpy
        kernel = self._compiled_kernel()
        kernel.configure(n_sub, h, self.euclidean, self._nthreads)
        step, span, first_on = kernel.step, n_sub * h, self.first_on

        def step_compiled(t0: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Any:
            return step(q, v, tau, t0, t0 + span > first_on)

        return step_compiled

    def advance(
        self, t0: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, n_sub: int, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``n_sub`` RK4 steps of size ``h`` from (q, v) (B, nq), (B, nv) at ``t0``, tau held.

        With the compiled kernel this is one call of :meth:`stepper`'s step. On the numpy
        path a batch of one integrates its row as (nq,), (nv,) vectors with plain
        ``pin.aba`` calls: the same elementwise operations, so the same bits,
        without the batch's indexing.
        """
        if self._compiled is not None:  # the same RK4 in C++ (new arrays; the inputs are kept)
            q, v, _ = self.stepper(n_sub, h)(t0, q, v, tau)
            return q, v
        dist = t0 + n_sub * h > self.first_on  # some member's disturbance may act in this period
        if self.size == 1:
            q1, v1 = self._rk4(self._acc_one(tau[0], dist), t0, q[0], v[0], n_sub, h, self._integ_one)
            return q1[None], v1[None]
        return self._rk4(self._acc_many(tau, dist), t0, q, v, n_sub, h, self._integ_many)

    def _acc_one(self, tau: np.ndarray, dist: bool) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
        """Q''(t, q, v) of the only member, on (n,) vectors."""
        robot, aba, world = self.plants[0].robot, pin.aba, ABA_CONVENTION
        model, data = robot.model, robot.data
        if not self.any_fric and not dist:  # no state- or time-dependent external torque: ABA directly

            def smooth(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
                return aba(model, data, q, v, tau, world)

            return smooth
        friction = Friction(self.friction.viscous[0], self.friction.coulomb[0]) if self.any_fric else None
        amp, omega, t_on, law = self.amp[0], float(self.omega[0]), float(self.t_on[0]), Disturbance.law

        def acc(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            ext = None if friction is None else friction.torque(v)
            if dist and t >= t_on:
                tl = law(amp, omega, t)
                ext = tl if ext is None else ext + tl
            return aba(model, data, q, v, tau if ext is None else tau - ext, world)

        return acc

    def _acc_many(self, tau: np.ndarray, dist: bool) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
        """Q''(t, q, v) of every member, on (B, n) arrays."""
        if not self.any_fric and not dist:  # no state- or time-dependent external torque: ABA directly
            aba = self._aba

            def smooth_many(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
                return aba(q, v, tau)

            return smooth_many
        accel = self.acceleration

        def acc(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return accel(t, q, v, tau, dist)

        return acc

    def _integ_one(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        return pin.integrate(self.plants[0].robot.model, q, dv)

    def _integ_many(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        model, integrate = self.plants[0].robot.model, pin.integrate
        return np.array([integrate(model, qi, dvi) for qi, dvi in zip(q, dv)])

    def _rk4(
        self,
        acc: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
        t0: float,
        q: np.ndarray,
        v: np.ndarray,
        n_sub: int,
        h: float,
        integ: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray]:
        """Classical RK4 with the torque held, on (n,) or (B, n) states."""
        if not self.euclidean:
            return self._rk4_lie(acc, t0, q, v, n_sub, h, integ)
        if self._stages is None or self._stages[0].shape[2:] != q.shape:
            self._stages = self._stage_views(q.shape)
        buf, x, tmp, states, slopes, accs = self._stages
        x[0] = q
        x[1] = v
        h2, h6 = 0.5 * h, h / 6.0
        mul, add, copyto = np.multiply, np.add, np.copyto
        (q1, q2, q3, q4), (v1, v2, v3, v4) = states[0], states[1]
        (k1, k2, k3, k4), (a1, a2, a3, a4) = slopes, accs
        x2, x3, x4 = buf[1, :2], buf[2, :2], buf[3, :2]
        for j in range(n_sub):
            # Classical RK4 on X = (q, v), X' = K = (v, a): stage s keeps (q_s, v_s, a_s) in one
            # buffer, so K_s = (v_s, a_s) is a view and each stage is one multiply-add over q and v.
            t = t0 + j * h
            copyto(a1, acc(t, q1, v1))
            add(x, mul(k1, h2, out=tmp), out=x2)
            copyto(a2, acc(t + h2, q2, v2))
            add(x, mul(k2, h2, out=tmp), out=x3)
            copyto(a3, acc(t + h2, q3, v3))
            add(x, mul(k3, h, out=tmp), out=x4)
            copyto(a4, acc(t + h, q4, v4))
            add(k2, k3, out=tmp)  # X+ = X + h/6 (K1 + 2 (K2 + K3) + K4)
            tmp *= 2.0
            tmp += k1
            tmp += k4
            tmp *= h6
            x += tmp
        return x[0].copy(), x[1].copy()

    @staticmethod
    def _stage_views(shape: tuple[int, ...]) -> tuple[Any, ...]:
        """The RK4 buffer (4 stages x (q, v, a)) for states of ``shape`` and its views, made once."""
        buf = np.empty((4, 3, *shape))
        states = ([buf[s, 0] for s in range(4)], [buf[s, 1] for s in range(4)])
        slopes = [buf[s, 1:] for s in range(4)]
        accs = [buf[s, 2] for s in range(4)]
        return buf, buf[0, :2], np.empty((2, *shape)), states, slopes, accs

    @staticmethod
    def _rk4_lie(
        acc: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
        t0: float,
        q: np.ndarray,
        v: np.ndarray,
        n_sub: int,
        h: float,
        integ: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> tuple[np.ndarray, np.ndarray]:
        """RK4 on the configuration manifold (continuous joints): stages via pin.integrate."""
        h2 = 0.5 * h
        for j in range(n_sub):
            t = t0 + j * h
            a1 = acc(t, q, v)
            v2 = v + h2 * a1
            a2 = acc(t + h2, integ(q, h2 * v), v2)
            v3 = v + h2 * a2
            a3 = acc(t + h2, integ(q, h2 * v2), v3)
            v4 = v + h * a3
            a4 = acc(t + h, integ(q, h * v3), v4)
            q = integ(q, (h / 6.0) * (v + 2.0 * (v2 + v3) + v4))
            v = v + (h / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
        return q, v
