"""The sampled-data closed loop (SPEC "Initial state and sampling").

At each sample t_k = k Ts the controller reads the (measured) state and the
reference, and its torque is held over [t_k, t_k + Ts) (zero-order hold) while
the plant is integrated by RK4 with n = Ts/h substeps. All signals are stored
at the samples, k = 0..N with N = horizon / Ts (the torque at t_N is computed
and logged but not applied).

One loop, :class:`Lockstep`, runs B members that share a robot, a horizon, Ts
and h: states (B, nq), (B, nv), the controllers' batch-first ``compute``, the
sensors' batch-first ``measure``, :class:`~smnn_pin.plant.PlantBatch`.
:func:`simulate` is that loop with B = 1; :func:`smnn_pin.batch.simulate_batch`
is the same loop with B > 1, so a batch member is its single run, bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Collection, Protocol, Sequence

import numpy as np

from . import kernels
from .controllers.base import Controller
from .exceptions import ConfigurationError, ShapeError, SimulationDiverged
from .plant import Plant, PlantBatch
from .references import Reference, RefSample, RefTrajectory
from .versions import versions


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


#: The per-sample arrays of a :class:`SimulationResult`, in file order.
ARRAY_FIELDS: tuple[str, ...] = ("t", "q", "v", "qd", "qm", "dqm", "ddqm", "e", "tau", "tau_cmd")


@dataclass(frozen=True)
class SimulationResult:
    """Everything a run produced; arrays are read-only copies.

    Attributes:
        t: Sample times (N+1,) in [s].
        q: Configuration (N+1, nq).
        v: Joint velocity (N+1, nv).
        qd, qm, dqm, ddqm: Command and reference-model outputs (N+1, nv).
        e: Tracking error q_m - q (N+1, nv) (on the manifold for continuous joints).
        tau: Applied torque (N+1, nv) (after the plant's limits).
        tau_cmd: Commanded torque (N+1, nv) (before the plant's limits).
        logs: Controller signals, name -> (N+1, ...).
        events: (time, label) of what happened (payload changes, disturbance on).
        config: Full configuration that produced the run.
        diverged: True if the run was stopped early.
        divergence: Reason when diverged.
        wall_time_s: Wall-clock duration of the loop in [s].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    qd: np.ndarray
    qm: np.ndarray
    dqm: np.ndarray
    ddqm: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray
    logs: dict[str, np.ndarray]
    events: list[tuple[float, str]]
    config: dict[str, Any]
    diverged: bool = False
    divergence: str | None = None
    wall_time_s: float = 0.0
    arrays: tuple[str, ...] = field(default=ARRAY_FIELDS, repr=False)

    def __post_init__(self) -> None:
        for name in self.arrays:
            getattr(self, name).setflags(write=False)
        for arr in self.logs.values():
            arr.setflags(write=False)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.v.shape[1])


def check_times(horizon: float, ts: float, substep: float) -> tuple[int, int]:
    """Check the time grid; return (N samples after t = 0, RK4 substeps per sample).

    Raises:
        ConfigurationError: A time not > 0, Ts not a multiple of h, or the horizon not of Ts.
    """
    for name, val in (("horizon", horizon), ("ts", ts), ("substep", substep)):
        if not (np.isfinite(val) and val > 0):
            raise ConfigurationError(f"{name} must be > 0 [s], got {val}")
    n_sub = int(round(ts / substep))
    if n_sub < 1 or abs(n_sub * substep - ts) > 1e-9 * ts:
        raise ConfigurationError(f"ts = {ts} s must be an integer multiple of substep = {substep} s")
    n = int(round(horizon / ts))
    if abs(n * ts - horizon) > 1e-9 * horizon:
        raise ConfigurationError(f"horizon = {horizon} s must be an integer multiple of ts = {ts} s")
    return n, n_sub


class Lockstep:
    """The closed loop of B members sharing robot, horizon, Ts and h (``simulate`` is B = 1).

    Args:
        plants: The members' plants, batched.
        groups: (controller, member ids): each controller object holds the members
            ``ids`` (ascending) of one stack; every member is in one group.
        sensor: Measurement model of all B members, or None (exact).
        refs: (q_d, q_m, q_m', q_m'') sampled, each (N+1, R, nv) for R distinct references.
        ref_idx: Reference of each member (B,).
        t_arr: Sample times (N+1,).
        n_sub: RK4 substeps per sample; h: their size [s].
        q0, v0: Initial states (B, nq), (B, nv).
        divergence_limit: As in :func:`simulate`.
        full: Record q, v and the commanded torque too (else e, tau and ``log_names``).
        log_names: Controller logs to record (None: all).

    After :meth:`run`: ``e_log``, ``tau_log`` (N+1, B, nv), with ``full`` also ``q_log``,
    ``v_log``, ``cmd_log``; ``logs`` (name -> (N+1, B, ...)), ``log_members``
    (name -> members that have it), ``events`` per member, ``last`` (last sample
    kept), ``k_fail``, ``divergence`` per member, ``wall`` [s].
    """

    def __init__(
        self,
        plants: PlantBatch,
        groups: Sequence[tuple[Controller, np.ndarray]],
        sensor: Sensor | None,
        refs: tuple[np.ndarray, ...],
        ref_idx: np.ndarray,
        t_arr: np.ndarray,
        n_sub: int,
        h: float,
        q0: np.ndarray,
        v0: np.ndarray,
        *,
        divergence_limit: float = 1e3,
        full: bool = True,
        log_names: Collection[str] | None = None,
    ):
        self.plants = plants
        self.groups = [(c, np.asarray(ids)) for c, ids in groups]
        self.sensor = sensor
        self.refs = refs
        self.ref_idx = np.asarray(ref_idx)
        self.t_arr = t_arr
        self.n = len(t_arr) - 1
        self.n_sub, self.h = n_sub, h
        self.q, self.v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        self.B, self.nq, self.nv = self.q.shape[0], self.q.shape[1], self.v.shape[1]
        self.limit = float(divergence_limit)
        self.full = full
        n1 = self.n + 1
        self.e_log = np.full((n1, self.B, self.nv), np.nan)
        self.tau_log = np.full((n1, self.B, self.nv), np.nan)
        if full:
            self.q_log = np.full((n1, self.B, self.nq), np.nan)
            self.v_log = np.full((n1, self.B, self.nv), np.nan)
            self.cmd_log = np.full((n1, self.B, self.nv), np.nan)
        shapes: dict[str, tuple[int, ...]] = {}
        self.log_members: dict[str, set[int]] = {}
        for ctrl, ids in self.groups:
            for name, shape in ctrl.log_shapes().items():
                if log_names is None or name in log_names:
                    shapes[name] = shape
                    self.log_members.setdefault(name, set()).update(int(i) for i in ids)
        self.logs = {name: np.full((n1, self.B, *shape), np.nan) for name, shape in shapes.items()}
        self.events: list[list[tuple[float, str]]] = [[] for _ in range(self.B)]
        self.active = np.arange(self.B)
        self.last = np.full(self.B, self.n)
        self.k_fail = np.full(self.B, self.n)
        self.divergence: list[str | None] = [None] * self.B
        self.wall = 0.0

    # ------------------------------------------------------------ bookkeeping
    def _layout(self) -> None:
        """Where each group's members sit in the active arrays; the reference rows."""
        act = self.active
        self.pos = [
            slice(None) if ids.size == act.size else np.searchsorted(act, ids) for _, ids in self.groups
        ]
        #: Rows of the records the active members write (a slice while nobody has diverged).
        self.rows: slice | np.ndarray = slice(None) if act.size == self.B else act
        self.one_trajectory = self.refs[0].shape[1] == 1
        if self.one_trajectory and not hasattr(self, "_samples"):
            # Every member follows one trajectory: its samples, made once ((1, nv) views).
            self._samples = [RefSample(*rows) for rows in zip(*self.refs)]
        self.a_ref = self.ref_idx[act]
        self.one_ref = bool(np.all(self.a_ref == self.a_ref[0])) if act.size else True

    def _drop(self, dead: np.ndarray) -> None:
        """Stop the active members flagged in ``dead`` (a mask over the active arrays)."""
        keep = ~dead
        gone = self.active[dead]
        self.active = self.active[keep]
        self.q, self.v = self.q[keep], self.v[keep]
        self.plants.keep(keep)
        if self.sensor is not None:
            self.sensor.keep(keep)
        groups = []
        for ctrl, ids in self.groups:
            mine = ~np.isin(ids, gone)
            if mine.all():
                groups.append((ctrl, ids))
            elif mine.any():
                ctrl.keep(mine)
                groups.append((ctrl, ids[mine]))
        self.groups = groups
        self._layout()

    def _sample(self, k: int) -> RefSample:
        if self.one_trajectory:
            return self._samples[k]
        if self.one_ref:
            r = self.a_ref[0]
            return RefSample(*(arr[k, r : r + 1] for arr in self.refs))
        return RefSample(*(arr[k][self.a_ref] for arr in self.refs))

    def _diverged(self, peak: np.ndarray, what_fmt: str, k_last: int, k: int, prefix: str) -> bool:
        bad = ~(peak < (self.limit if prefix == "state" else self.limit * 1e3))
        if not bad.any():
            return False
        for i in np.flatnonzero(bad):
            p = peak[i]
            what = "is not finite" if not np.isfinite(p) else what_fmt.format(p)
            b = self.active[i]
            self.divergence[b] = (
                f"state {what} (limit {self.limit:g})" if prefix == "state" else f"controller torque {what}"
            )
            self.last[b], self.k_fail[b] = k_last, k
        self._drop(bad)
        return True

    # ----------------------------------------------------------------- loop
    def run(self) -> Lockstep:
        """Run the loop to the horizon (or until every member diverged)."""
        plants, sensor, n, n_sub, h = self.plants, self.sensor, self.n, self.n_sub, self.h
        self.active = np.arange(self.B)
        self._layout()
        plants.reset()
        for ctrl, _ in self.groups:
            ctrl.reset()
        if sensor is not None:
            sensor.reset()
        names = frozenset(self.logs)
        t_on = np.array([p.disturbance.t_on if p.disturbance is not None else np.inf for p in plants.plants])
        dist_pending = np.isfinite(t_on)
        next_dist = float(t_on.min()) if self.B else np.inf
        next_event = plants.next_event_time()
        state_limit2 = self.limit**2
        torque_limit2 = (self.limit * 1e3) ** 2
        full, q_log, v_log, cmd_log = self.full, None, None, None
        if full:
            q_log, v_log, cmd_log = self.q_log, self.v_log, self.cmd_log
        e_log, tau_log, logs = self.e_log, self.tau_log, self.logs
        samples = self._samples if self.one_trajectory else None
        # With full records of a Euclidean robot, e = q_m - q is taken from q's record after the
        # loop (the same subtraction); with no torque limit the applied torque is the command.
        e_after = full and plants.euclidean and self.one_trajectory
        cmd_after = full and not plants.any_limit
        vdot, subtract = np.vdot, np.subtract
        step = plants.stepper(n_sub, h)
        # |q|^2 + |v|^2 of all members: a cheap test first, the per-member one only when it fails
        sq = float(vdot(self.q, self.q) + vdot(self.v, self.v))
        start = time.perf_counter()
        with np.errstate(all="ignore"):
            for k, t in enumerate(self.t_arr.tolist()):
                if not self.active.size:
                    break
                if t >= next_event - 1e-12:
                    for i, label in plants.apply_events(t):
                        self.events[self.active[i]].append((t, label))
                    next_event = plants.next_event_time()
                if t >= next_dist - 1e-12:
                    now = dist_pending & (t >= t_on - 1e-12)
                    for b in np.flatnonzero(now):
                        if b in self.active:
                            self.events[b].append((t, "disturbance on"))
                    dist_pending &= ~now
                    rest = t_on[dist_pending]
                    next_dist = float(rest.min()) if rest.size else np.inf
                q, v = self.q, self.v
                if not sq < state_limit2:
                    qmax, vmax = np.abs(q).max(axis=1), np.abs(v).max(axis=1)
                    peak = np.where(vmax > qmax, vmax, qmax)  # max(|q|.max(), |v|.max()), Python semantics
                    if self._diverged(peak, "reached {:.3g}", k - 1, k, "state"):
                        if not self.active.size:
                            break
                        plants = self.plants
                        step = plants.stepper(n_sub, h)
                        q, v = self.q, self.v
                act, rows = self.active, self.rows
                every = act.size == self.B  # nobody has diverged: the records' rows are a slice
                ref = samples[k] if samples is not None else self._sample(k)
                if full:
                    if every:
                        q_log[k] = q  # type: ignore[index]
                        v_log[k] = v  # type: ignore[index]
                    else:
                        q_log[k, rows] = q  # type: ignore[index]
                        v_log[k, rows] = v  # type: ignore[index]
                if not e_after:
                    if not plants.euclidean:
                        e_log[k, rows] = self.groups[0][0].tracking_error(q, v, ref)[0]
                    elif every:
                        subtract(ref.qm, q, out=e_log[k])
                    else:
                        e_log[k, rows] = ref.qm - q
                qs, vs = (q, v) if sensor is None else sensor.measure(t, q, v)
                groups = self.groups
                if len(groups) == 1:
                    ctrl = groups[0][0]
                    tau_c = ctrl.compute(t, qs, vs, ref)
                    if names:
                        for name, val in ctrl.log_values(names).items():
                            if name in names:
                                logs[name][k, rows] = val
                else:
                    tau_c = np.empty((act.size, self.nv))
                    for (ctrl, ids), pos in zip(groups, self.pos):
                        gref = ref if self.one_ref else RefSample(*(r[pos] for r in ref))
                        tau_c[pos] = ctrl.compute(t, qs[pos], vs[pos], gref)
                        if names:
                            for name, val in ctrl.log_values(names).items():
                                if name in names:
                                    logs[name][k, ids] = val
                tau = plants.limit(tau_c) if plants.any_limit else tau_c
                if every:
                    if full and not cmd_after:
                        cmd_log[k] = tau_c  # type: ignore[index]
                    tau_log[k] = tau
                else:
                    if full and not cmd_after:
                        cmd_log[k, rows] = tau_c  # type: ignore[index]
                    tau_log[k, rows] = tau
                if not vdot(tau, tau) < torque_limit2:
                    peak = np.abs(tau).max(axis=1)
                    if self._diverged(peak, "reached {:.3g} N m", k, k, "torque"):
                        if not self.active.size:
                            break
                        tau = tau[np.isin(act, self.active)]
                        plants = self.plants
                        step = plants.stepper(n_sub, h)
                if k < n:
                    self.q, self.v, sq = step(t, self.q, self.v, tau)
            if e_after:
                # NaN where a member no longer runs
                subtract(self.refs[1], q_log, out=e_log)  # type: ignore[arg-type]
            if cmd_after:
                cmd_log[...] = tau_log  # type: ignore[index]
        self.wall = time.perf_counter() - start
        return self


def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference | RefTrajectory,
    *,
    horizon: float = 10.0,
    ts: float = 1e-3,
    substep: float = 1e-4,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    sensor: Sensor | None = None,
    divergence_limit: float = 1e3,
    extra_config: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run the sampled-data closed loop of one member (:class:`Lockstep` with B = 1).

    Args:
        plant: The true system (its robot must match the controller's in size).
        controller: The controller (one member); it is reset first.
        reference: Reference (sampled here) or an already sampled trajectory.
        horizon: Final time in [s].
        ts: Controller period Ts in [s].
        substep: RK4 step h in [s]; Ts must be an integer multiple of h.
        q0: Initial configuration (nq,); default: the configuration of q_m(0).
        v0: Initial velocity (nv,); default zero.
        sensor: Measurement model between plant and controller (default: exact).
        divergence_limit: A state entry or torque whose magnitude exceeds this,
            or any non-finite value, stops the run.
        extra_config: Added to the result's ``config`` (scenario description).

    Returns:
        The result.

    Raises:
        ConfigurationError: Bad times or sizes.
        SimulationDiverged: Non-finite or runaway state; carries the partial result.
    """
    robot = plant.robot
    nv, nq = robot.nv, robot.nq
    if controller.nv != nv:
        raise ConfigurationError(f"Controller has {controller.nv} joints, plant has {nv}")
    if controller.size != 1:
        raise ConfigurationError(f"simulate runs one member; the controller holds {controller.size}")
    n, n_sub = check_times(horizon, ts, substep)

    ref = reference.trajectory(horizon, ts, substep) if isinstance(reference, Reference) else reference
    if ref.qm.shape != (n + 1, nv):
        raise ShapeError("reference", (n + 1, nv), ref.qm.shape)

    q = robot.coords_to_config(ref.qm[0]) if q0 is None else np.array(q0, dtype=float)
    v = np.zeros(nv) if v0 is None else np.array(v0, dtype=float)
    if q.shape != (nq,):
        raise ShapeError("q0", (nq,), q.shape)
    if v.shape != (nv,):
        raise ShapeError("v0", (nv,), v.shape)

    plant.reset()
    config: dict[str, Any] = {
        "robot": robot.source,
        "nv": nv,
        "controller": controller.config(),
        "plant": plant.to_dict(),
        "reference": reference.to_dict() if isinstance(reference, Reference) else "sampled",
        "sensor": None if sensor is None else sensor.config(),
        "events": [[t_event, label] for t_event, label in plant.scheduled_events()],
        "horizon": horizon,
        "ts": ts,
        "substep": substep,
        "divergence_limit": divergence_limit,
        "versions": versions(),
        "kernel": kernels.active(),
    }
    if extra_config:
        config.update(extra_config)

    refs = tuple(np.asarray(a)[:, None, :] for a in (ref.qd, ref.qm, ref.dqm, ref.ddqm))
    loop = Lockstep(
        plant.batch_of_one(),
        [(controller, np.array([0]))],
        sensor,
        refs,
        np.zeros(1, dtype=int),
        ref.t,
        n_sub,
        substep,
        q[None],
        v[None],
        divergence_limit=divergence_limit,
    ).run()
    result = member_result(loop, 0, ref.t, (ref.qd, ref.qm, ref.dqm, ref.ddqm), config)
    if result.diverged:
        raise SimulationDiverged(float(ref.t[loop.k_fail[0]]), result.divergence or "", result)
    return result


def member_result(
    loop: Lockstep, b: int, t_arr: np.ndarray, ref: tuple[np.ndarray, ...], config: dict[str, Any]
) -> SimulationResult:
    """The :class:`SimulationResult` of member ``b`` of a finished full-record loop.

    Args:
        loop: The loop, run with ``full=True``.
        b: The member.
        t_arr: Sample times (N+1,).
        ref: The member's (q_d, q_m, q_m', q_m'') (N+1, nv).
        config: The run's configuration.
    """
    divergence = loop.divergence[b]
    diverged = divergence is not None
    cut = slice(0, loop.last[b] + 1) if diverged else slice(None)
    qd, qm, dqm, ddqm = (np.array(a[cut]) for a in ref)
    return SimulationResult(
        t=np.array(t_arr[cut]),
        q=loop.q_log[cut, b].copy(),
        v=loop.v_log[cut, b].copy(),
        qd=qd,
        qm=qm,
        dqm=dqm,
        ddqm=ddqm,
        e=loop.e_log[cut, b].copy(),
        tau=loop.tau_log[cut, b].copy(),
        tau_cmd=loop.cmd_log[cut, b].copy(),
        logs={name: arr[cut, b].copy() for name, arr in loop.logs.items() if b in loop.log_members[name]},
        events=loop.events[b],
        config=config,
        diverged=diverged,
        divergence=divergence,
        wall_time_s=loop.wall / loop.B,
    )
