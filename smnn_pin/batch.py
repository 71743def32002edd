"""Lockstep batches: B runs of one robot advanced together, each equal to its single run.

:func:`simulate_batch` runs B scenarios that share a robot, a horizon, Ts and h
in lockstep: the state is a pair of (B, nq), (B, nv) arrays, the controller
maths is numpy over the leading batch axis, and the plant's forward dynamics
goes through Pinocchio's batched ``abaInParallel`` (a ``pin.ModelPool`` with
one Data per thread) for every group of members whose true models are equal;
members whose models differ (different payloads after their payload event)
are in different groups, one pool and one batched call each.

**Bit for bit.** A member gives *the same numbers* as the same scenario run
alone by :func:`~smnn_pin.scenario.run`, not merely close ones: the sampled
sliding-mode controllers are chaotic (a 1e-16 change in one torque grows to
1e-4 rad within 10 s), so anything short of the same floating-point
operations in the same order would make a batch member a different run. So:

* every elementwise expression repeats the single run's, in its order;
* matrix-vector products are stacked ``np.matmul`` (one BLAS gemv per member,
  the kernel ``M @ x`` uses), not ``einsum`` or sums (other rounding);
* the plant's ABA uses Pinocchio's WORLD convention on both paths
  (:data:`smnn_pin.plant.ABA_CONVENTION`, the one ``abaInParallel`` uses);
* the controllers' nominal Vbar q' + Gbar is ``rneaInParallel`` with zero
  acceleration (``Robot.nle`` is RNEA, not nonLinearEffects, which rounds
  differently); their Mbar(q) is one CRBA call per member: Pinocchio's Python
  API has no batched CRBA.

A member that diverges (same tests and messages as
:func:`~smnn_pin.simulate.simulate`) is stopped and flagged; the others go on.

Vectorised controllers: ``ct``, ``pd``, ``smnn``, ``nn`` (exact classes, not
subclasses). A scenario with another controller, a sensor model or a robot
with continuous joints is not batchable (:func:`unbatchable_reason`);
:mod:`smnn_pin.sweep` runs those alone.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence, cast

import numpy as np
import pinocchio as pin

from .controllers import REGISTRY
from .controllers.computed_torque import ComputedTorque
from .controllers.pd_gravity import PDGravity
from .controllers.smnn import SMNN, NNOnly
from .exceptions import ConfigurationError
from .metrics import compute_metrics
from .robot import Robot, load_robot
from .scenario import Built, Scenario, build, default_locked_joints
from .simulate import SimulationResult, check_times

#: Controllers with a vectorised implementation (exact classes).
BATCH_CONTROLLERS: tuple[type, ...] = (ComputedTorque, PDGravity, SMNN, NNOnly)
#: What a batch records: ``metrics`` (e, tau and eps, enough for
#: :func:`~smnn_pin.metrics.compute_metrics`) or ``full`` (a whole
#: :class:`~smnn_pin.simulate.SimulationResult` per member).
RECORD_MODES = ("metrics", "full")
#: Fewest members per thread in a batched ABA call: below it, thread start-up and
#: synchronisation cost more than they save (and much more on a loaded machine).
MIN_COLUMNS = 32


def default_threads() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _matvec(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Stacked M @ x: (G, a, b) @ (G, b) -> (G, a), one gemv per member (same bits as M[i] @ x[i])."""
    return np.matmul(m, x[..., None])[..., 0]


def robot_key(scenario: Scenario) -> tuple[Any, ...]:
    """What identifies the robot a scenario loads."""
    locked = tuple(scenario.locked_joints or default_locked_joints(scenario.robot))
    return (scenario.robot, locked, tuple(scenario.package_dirs))


def batch_key(scenario: Scenario) -> tuple[Any, ...]:
    """Scenarios with equal keys may share a batch: same robot, horizon, Ts and h."""
    return (*robot_key(scenario), float(scenario.horizon), float(scenario.ts), float(scenario.substep))


class RobotCache:
    """Loads each robot once and builds scenarios with copies of it.

    Loading a robot from example-robot-data takes about a second (meshes);
    a sweep of 256 runs must not pay it 256 times.
    """

    def __init__(self) -> None:
        self._robots: dict[tuple[Any, ...], Robot] = {}

    def robot(self, scenario: Scenario) -> Robot:
        """The (shared, do not modify) loaded robot of a scenario."""
        key = robot_key(scenario)
        if key not in self._robots:
            self._robots[key] = load_robot(scenario.robot, locked_joints=key[1], package_dirs=key[2])
        return self._robots[key]

    def build(self, scenario: Scenario) -> Built:
        """:func:`~smnn_pin.scenario.build` with the cached robot."""
        return build(scenario, robot=self.robot(scenario))


def unbatchable_reason(scenario: Scenario, built: Built | None = None) -> str | None:
    """Why a scenario cannot be a batch member, or None if it can.

    Args:
        scenario: The scenario.
        built: The scenario built (to check the controller object and the robot); optional.
    """
    if getattr(scenario, "sensor", None) is not None:
        return "sensor model (not vectorised)"
    factory = REGISTRY.get(scenario.controller)
    if factory not in BATCH_CONTROLLERS:
        return f'controller "{scenario.controller}" has no batch implementation'
    if built is not None:
        if type(built.controller) not in BATCH_CONTROLLERS:
            return f'controller "{scenario.controller}" has no batch implementation'
        if not built.robot.is_euclidean:
            return "continuous joints (manifold RK4 is not vectorised)"
    return None


@dataclass
class MemberResult:
    """What a batch gives back for one member.

    Attributes:
        scenario: The member's scenario (None when built outside a scenario).
        metrics: :func:`~smnn_pin.metrics.compute_metrics` of the member's run;
            ``wall_time_s`` is the batch's loop time divided by its size.
        record: What the metrics are computed from (t, e, tau, logs, events,
            config), usable as a :class:`~smnn_pin.simulate.SimulationResult`
            by the functions of :mod:`smnn_pin.metrics`.
        result: The whole run when recorded with ``record="full"``, else None.
    """

    scenario: Scenario | None
    metrics: dict[str, Any]
    record: SimulationResult
    result: SimulationResult | None = None

    @property
    def diverged(self) -> bool:
        """True if the member was stopped early."""
        return bool(self.metrics["diverged"])


@dataclass
class _MetricsView:
    """The part of a run :func:`~smnn_pin.metrics.compute_metrics` reads."""

    t: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    logs: dict[str, np.ndarray]
    events: list[tuple[float, str]]
    config: dict[str, Any]
    diverged: bool
    divergence: str | None
    wall_time_s: float

    @property
    def nv(self) -> int:
        return int(self.e.shape[1])


# --------------------------------------------------------------- controllers
class _Group:
    """Members of one vectorised controller; ``pos`` locates them in the active arrays."""

    log_shapes: dict[str, tuple[int, ...]] = {}

    def __init__(self, ids: np.ndarray, nominal: Robot):
        self.ids = ids
        self.model = nominal.model
        self.data = nominal.model.createData()
        self.pos: slice | np.ndarray = slice(None)
        #: Pool of the nominal model for batched RNEA, and threads for a call of n members.
        self.pool: Any = None
        self.threads: Callable[[int], int] = lambda n: 1

    def keep(self, mask: np.ndarray) -> None:
        """Drop the members where ``mask`` is False (arrays aligned with ``ids``)."""
        self.ids = self.ids[mask]
        for name, val in list(vars(self).items()):
            if isinstance(val, np.ndarray) and name != "ids" and val.ndim >= 1 and val.shape[0] == mask.size:
                setattr(self, name, val[mask])

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """Mbar(q) per member (G, nv, nv) by CRBA, as ``Robot.mass_matrix`` computes it."""
        crba, model, data = pin.crba, self.model, self.data
        return np.array([crba(model, data, qi) for qi in q])

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Vbar q' + Gbar per member (G, nv): ``Robot.nle`` (RNEA, a = 0) by ``pin.rneaInParallel``."""
        out = np.empty(v.shape)
        pin.rneaInParallel(self.threads(len(out)), self.pool, q.T, v.T, np.zeros(v.shape).T, out.T)
        return out

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, ...]) -> np.ndarray:
        """Torques (G, nv) of the members for states (G, nq), (G, nv) and the reference sample."""
        raise NotImplementedError

    def write_logs(self, k: int, logs: dict[str, np.ndarray]) -> None:
        """Write this sample's signals into ``logs[name][k, ids]``."""


class _CTGroup(_Group):
    """Computed torque (Eq. 34), as :class:`~smnn_pin.controllers.ComputedTorque`."""

    def __init__(self, ids: np.ndarray, nominal: Robot, ctrls: Sequence[ComputedTorque]):
        super().__init__(ids, nominal)
        lam = np.stack([c.lam for c in ctrls])
        self.kd = 2.0 * lam
        self.kp = lam**2

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, ...]) -> np.ndarray:
        _, qm, dqm, ddqm = ref
        e, de = qm - q, dqm - v
        return _matvec(self.mass_matrices(q), ddqm + self.kd * de + self.kp * e) + self.nle(q, v)


class _PDGroup(_Group):
    """PD plus nominal gravity, as :class:`~smnn_pin.controllers.PDGravity`."""

    def __init__(self, ids: np.ndarray, nominal: Robot, ctrls: Sequence[PDGravity]):
        super().__init__(ids, nominal)
        self.kp = np.stack([c.kp for c in ctrls])
        self.kd = np.stack([c.kd for c in ctrls])

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, ...]) -> np.ndarray:
        _, qm, dqm, _ = ref
        e, de = qm - q, dqm - v
        grav, model, data = pin.computeGeneralizedGravity, self.model, self.data
        return self.kp * e + self.kd * de + np.array([grav(model, data, qi) for qi in q])


class _SMNNGroup(_Group):
    """SMNN (Eqs. 2, 8, 10, 17-22) or NN alone, as :class:`~smnn_pin.controllers.SMNN`.

    Same operations in the same order as ``SMNN.compute`` / ``SMNN._advance`` /
    ``RBFNetwork.evaluate`` / ``adaptation_rates``; the network of member b is
    ``W[b]`` (n, k), ``V[b]`` (k, n), ``m[b]``, ``s[b]`` (k,).
    """

    def __init__(self, ids: np.ndarray, nominal: Robot, ctrls: Sequence[SMNN]):
        super().__init__(ids, nominal)
        first = ctrls[0]
        self.robust = first.robust
        self.nominal_map = first.torque_map == "nominal"
        for c in ctrls:
            c.reset()
        self.W = np.stack([c.net.W for c in ctrls])
        self.V = np.stack([c.net.V for c in ctrls])
        self.m = np.stack([c.net.m for c in ctrls])
        self.s = np.stack([c.net.s for c in ctrls])
        lam = np.stack([c.lam for c in ctrls])
        self.kd = 2.0 * lam
        self.kp = lam**2
        eta = np.stack([c.eta for c in ctrls])
        self.eta0, self.eta1 = eta[:, 0, None, None], eta[:, 1, None, None]
        self.eta2, self.eta3, self.eta4 = eta[:, 2, None], eta[:, 3, None], eta[:, 4]
        self.s_min = np.array([c.s_min for c in ctrls])
        self.int_e = np.zeros((len(ctrls), first.nv))
        self.eps = np.array([c.eps for c in ctrls], dtype=float)
        self.n_clamped = np.zeros(len(ctrls), dtype=int)
        self.t_prev: float | None = None
        self.pending: tuple[np.ndarray, ...] | None = None
        self.last_s = np.zeros((len(ctrls), first.nv))
        self.last_y = np.zeros((len(ctrls), first.nv))
        self.log_shapes = first.log_shapes()

    def keep(self, mask: np.ndarray) -> None:
        super().keep(mask)
        if self.pending is not None:
            self.pending = tuple(x[mask] for x in self.pending)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, ...]) -> np.ndarray:
        _, qm, dqm, _ = ref
        dt = 0.0 if self.t_prev is None else t - self.t_prev
        self.t_prev = t
        e, de = qm - q, dqm - v
        if dt > 0:
            self._advance(dt)
        s_vec = de + self.kd * e + self.kp * self.int_e  # Eq. 2
        # RBFNetwork.evaluate (Eq. 8)
        x = _matvec(self.V, e)
        d = x - self.m
        inv_s2 = 1.0 / (self.s * self.s)
        qh = np.exp(-d * d * inv_s2)
        g = 2.0 * d * inv_s2 * qh
        y = _matvec(self.W, qh)
        if self.robust:
            u = y + self.eps[:, None] * np.sign(s_vec)  # Eq. 10, 21
        else:
            u = y + 0.0  # NN alone: U = y + 0 (the single run adds a zero vector)
        tau = _matvec(self.mass_matrices(q), u) if self.nominal_map else u
        self.pending = (e, s_vec, qh, g, d)
        self.last_s, self.last_y = s_vec, y
        return tau

    def _advance(self, dt: float) -> None:
        """Explicit Euler step of int e, W, V, m, s, eps (SMNN._advance with adaptation_rates)."""
        assert self.pending is not None
        e, s_vec, qh, g, d = self.pending
        wts = _matvec(self.W.transpose(0, 2, 1), s_vec)  # W^T S (G, k)
        d_w = self.eta0 * (s_vec[:, :, None] * qh[:, None, :])  # Eq. 17
        d_v = self.eta1 * (((-g) * wts)[:, :, None] * e[:, None, :])  # Eq. 18
        d_m = self.eta2 * (g * wts)  # Eq. 19
        d_s = self.eta3 * ((g * d / self.s) * wts)  # Eq. 20
        self.W += dt * d_w
        self.V += dt * d_v
        self.m += dt * d_m
        self.s += dt * d_s
        small = np.abs(self.s) < self.s_min[:, None]
        self.n_clamped = small.sum(axis=1)
        if small.any():
            floor = np.broadcast_to(self.s_min[:, None], self.s.shape)[small]
            self.s[small] = np.where(self.s[small] < 0, -floor, floor)
        if self.robust:
            self.eps = self.eps + dt * (self.eta4 * np.abs(s_vec).sum(axis=1))  # Eq. 22
        self.int_e += dt * e

    def write_logs(self, k: int, logs: dict[str, np.ndarray]) -> None:
        ids = self.ids
        logs["eps"][k, ids] = self.eps
        if "nn" in logs:  # full records only
            logs["S"][k, ids] = self.last_s
            logs["nn"][k, ids] = self.last_y
            norm = np.linalg.norm
            for j, b in enumerate(ids):
                logs["norm_W"][k, b] = norm(self.W[j])
                logs["norm_V"][k, b] = norm(self.V[j])
                logs["norm_m"][k, b] = norm(self.m[j])
                logs["norm_s"][k, b] = norm(self.s[j])
            logs["s_clamped"][k, ids] = self.n_clamped


def _controller_groups(builts: Sequence[Built], nominal: Robot) -> list[_Group]:
    """Members grouped by controller class (and, for SMNN, hidden size and torque map)."""
    keys: dict[tuple[Any, ...], list[int]] = {}
    for b, built in enumerate(builts):
        ctrl = built.controller
        key: tuple[Any, ...] = (type(ctrl),)
        if isinstance(ctrl, SMNN):
            key += (ctrl.hidden, ctrl.torque_map)
        keys.setdefault(key, []).append(b)
    groups: list[_Group] = []
    for key, members in keys.items():
        ids = np.array(members)
        ctrls = [builts[b].controller for b in members]
        cls = key[0]
        if cls is ComputedTorque:
            groups.append(_CTGroup(ids, nominal, cast(Sequence[ComputedTorque], ctrls)))
        elif cls is PDGravity:
            groups.append(_PDGroup(ids, nominal, cast(Sequence[PDGravity], ctrls)))
        else:
            groups.append(_SMNNGroup(ids, nominal, cast(Sequence[SMNN], ctrls)))
    return groups


# -------------------------------------------------------------------- plants
def model_key(model: pin.Model) -> bytes:
    """Bytes that differ when two models of the same robot have different dynamics."""
    parts = [np.asarray(model.gravity.linear, dtype=float).ravel()]
    for inertia in model.inertias:
        parts.append(np.array([inertia.mass]))
        parts.append(np.asarray(inertia.lever, dtype=float).ravel())
        parts.append(np.asarray(inertia.inertia, dtype=float).ravel())
    for placement in model.jointPlacements:
        parts.append(np.asarray(placement.homogeneous, dtype=float).ravel())
    return np.concatenate(parts).tobytes()


class _Pools:
    """One ``pin.ModelPool`` per distinct true model."""

    def __init__(self, threads: int):
        self.threads = threads
        self._pools: dict[bytes, Any] = {}

    def pool(self, key: bytes, model: pin.Model) -> Any:
        if key not in self._pools:
            self._pools[key] = pin.ModelPool(pin.Model(model), self.threads)
        return self._pools[key]


# --------------------------------------------------------------------- batch
def _reference_key(built: Built) -> str:
    ref = built.reference
    if ref.command.kind == "callable":
        return f"callable:{id(ref.command.func)}"
    return json.dumps(ref.to_dict(), sort_keys=True)


def simulate_batch(
    members: Sequence[Scenario | Built],
    *,
    threads: int | None = None,
    record: str = "metrics",
    divergence_limit: float = 1e3,
    robots: RobotCache | None = None,
) -> list[MemberResult]:
    """Run scenarios in lockstep; each member gives the numbers of its single run.

    Args:
        members: Scenarios (or already built scenarios) sharing a robot, horizon,
            Ts and h, each :func:`unbatchable_reason`-free.
        threads: Threads of Pinocchio's batched ABA and RNEA calls (default: the cores of
            this process; a call uses one thread per :data:`MIN_COLUMNS` members at most).
            On a busy machine set ``OMP_WAIT_POLICY=PASSIVE`` before Pinocchio is imported.
        record: ``metrics`` (default; what :func:`~smnn_pin.metrics.compute_metrics`
            needs: e, tau, eps) or ``full`` (every array and controller log, as
            :class:`~smnn_pin.simulate.SimulationResult`).
        divergence_limit: As in :func:`~smnn_pin.simulate.simulate`.
        robots: Robot cache used to build scenarios (default: a fresh one).

    Returns:
        One :class:`MemberResult` per member, in order.

    Raises:
        ConfigurationError: Empty batch, members that do not share robot and
            times, an unbatchable member, a bad ``record`` or ``threads``.
    """
    if not members:
        raise ConfigurationError("A batch needs at least one member")
    if record not in RECORD_MODES:
        raise ConfigurationError(f'Unknown record mode "{record}"; valid modes: {list(RECORD_MODES)}')
    threads = default_threads() if threads is None else threads
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ConfigurationError(f"threads must be an integer >= 1, got {threads!r}")
    robots = robots or RobotCache()
    builts = [m if isinstance(m, Built) else robots.build(m) for m in members]
    for built in builts:
        reason = unbatchable_reason(built.scenario, built)
        if reason is not None:
            raise ConfigurationError(f"Scenario cannot be batched: {reason}")
    return _Lockstep(builts, int(threads), divergence_limit, record).run()


class _Lockstep:
    """The lockstep loop of :func:`simulate_batch` (mirrors ``simulate`` step for step)."""

    def __init__(self, builts: Sequence[Built], threads: int, divergence_limit: float, record: str):
        self.builts = list(builts)
        self.record = record
        self.limit = float(divergence_limit)
        sc0 = builts[0].scenario
        times = {(float(b.scenario.horizon), float(b.scenario.ts), float(b.scenario.substep)) for b in builts}
        if len(times) > 1:
            raise ConfigurationError(f"Batch members must share horizon, ts and substep; got {sorted(times)}")
        self.horizon, self.ts, self.h = float(sc0.horizon), float(sc0.ts), float(sc0.substep)
        self.n, self.n_sub = check_times(self.horizon, self.ts, self.h)
        self.nominal = builts[0].robot
        key0 = model_key(self.nominal.model)
        for other in builts:
            if other.robot.nv != self.nominal.nv or model_key(other.robot.model) != key0:
                raise ConfigurationError(
                    f"Batch members must share a robot; {other.robot.name} differs from {self.nominal.name}"
                )
        self.B, self.nv, self.nq = len(builts), self.nominal.nv, self.nominal.nq

        # references: one trajectory per distinct reference
        ref_index: dict[str, int] = {}
        trajs: list[Any] = []
        self.ref_idx = np.empty(self.B, dtype=int)
        for b, built in enumerate(builts):
            key = _reference_key(built)
            if key not in ref_index:
                ref_index[key] = len(trajs)
                trajs.append(built.reference.trajectory(self.horizon, self.ts, self.h))
            self.ref_idx[b] = ref_index[key]
        self.t_arr = trajs[0].t
        self.refs = tuple(
            np.stack([getattr(tr, f) for tr in trajs], axis=1) for f in ("qd", "qm", "dqm", "ddqm")
        )

        # plants
        self.plants = [b.plant for b in builts]
        for plant in self.plants:
            plant.reset()
        zeros = np.zeros((self.B, self.nv))
        self.visc, self.coul = zeros.copy(), zeros.copy()
        self.fric = np.zeros(self.B, dtype=bool)
        self.amp = zeros.copy()
        self.omega = np.zeros(self.B)
        self.t_on = np.full(self.B, np.inf)
        self.has_dist = np.zeros(self.B, dtype=bool)
        self.tlim = np.full((self.B, self.nv), np.inf)
        for b, plant in enumerate(self.plants):
            if plant.friction is not None:
                self.fric[b] = True
                self.visc[b], self.coul[b] = plant.friction.viscous, plant.friction.coulomb
            if plant.disturbance is not None:
                self.has_dist[b] = True
                self.amp[b] = plant.disturbance.amplitude
                self.omega[b] = plant.disturbance.omega
                self.t_on[b] = plant.disturbance.t_on
            if plant.torque_limit is not None:
                self.tlim[b] = plant.torque_limit
        self.any_limit = bool(np.isfinite(self.tlim).any())
        self.n_applied = np.zeros(self.B, dtype=int)
        self.next_event = np.array(
            [p.payload_events[0].t if p.payload_events else np.inf for p in self.plants]
        )
        self.pools = _Pools(threads)
        self.threads = threads
        self.model_keys = [model_key(p.robot.model) for p in self.plants]

        self.groups = _controller_groups(builts, self.nominal)
        for g in self.groups:
            g.pool = self.pools.pool(key0, self.nominal.model)
            g.threads = self._threads
        self.active = np.arange(self.B)
        self.q = np.empty((self.B, self.nq))
        self.v = np.empty((self.B, self.nv))
        self.log_members: dict[str, set[int]] = {}
        for g in self.groups:
            for log in g.log_shapes:
                self.log_members.setdefault(log, set()).update(int(i) for i in g.ids)
        self.events: list[list[tuple[float, str]]] = [[] for _ in range(self.B)]
        self.dist_pending = self.has_dist.copy()
        self.last = np.full(self.B, self.n)
        self.divergence: list[str | None] = [None] * self.B

        # records, (N+1, B, ...) so that one sample is one contiguous row
        n1 = self.n + 1
        self.e_log = np.full((n1, self.B, self.nv), np.nan)
        self.tau_log = np.full((n1, self.B, self.nv), np.nan)
        self.full = record == "full"
        if self.full:
            self.q_log = np.full((n1, self.B, self.nq), np.nan)
            self.v_log = np.full((n1, self.B, self.nv), np.nan)
            self.cmd_log = np.full((n1, self.B, self.nv), np.nan)
        shapes: dict[str, tuple[int, ...]] = {}
        for g in self.groups:
            shapes.update(g.log_shapes)
        if not self.full:
            shapes = {k: v for k, v in shapes.items() if k == "eps"}
        self.logs = {name: np.full((n1, self.B, *shape), np.nan) for name, shape in shapes.items()}

    # ------------------------------------------------------------ bookkeeping
    def _layout(self) -> None:
        """Positions of controller groups and plant groups in the active arrays."""
        act = self.active
        for g in self.groups:
            g.pos = slice(None) if g.ids.size == act.size else np.searchsorted(act, g.ids)
        by_key: dict[bytes, list[int]] = {}
        for i, b in enumerate(act):
            by_key.setdefault(self.model_keys[b], []).append(i)
        self.plant_groups: list[tuple[Any, Any]] = []
        for key, pos in by_key.items():
            b0 = act[pos[0]]
            pool = self.pools.pool(key, self.plants[b0].robot.model)
            self.plant_groups.append((pool, slice(None) if len(pos) == act.size else np.array(pos)))
        a = act
        self.a_visc, self.a_coul, self.a_fric = self.visc[a], self.coul[a], self.fric[a]
        self.a_amp, self.a_omega, self.a_t_on = self.amp[a], self.omega[a], self.t_on[a]
        self.a_has_dist, self.a_tlim = self.has_dist[a], self.tlim[a]
        self.any_fric = bool(self.a_fric.any())
        self.any_dist = bool(self.a_has_dist.any())
        self.omegas = sorted({float(w) for w in self.a_omega[self.a_has_dist]})
        self.a_ref = self.ref_idx[a]
        self.one_ref = bool(np.all(self.a_ref == self.a_ref[0])) if a.size else True

    def _drop(self, dead: np.ndarray) -> None:
        """Stop the active members flagged in ``dead`` (a mask over the active arrays)."""
        keep = ~dead
        gone = set(self.active[dead].tolist())
        self.active = self.active[keep]
        self.q, self.v = self.q[keep], self.v[keep]
        for g in self.groups:
            g.keep(np.array([b not in gone for b in g.ids], dtype=bool))
        self.groups = [g for g in self.groups if g.ids.size]
        self._layout()

    def _ref(self, k: int) -> tuple[np.ndarray, ...]:
        """Reference sample k for the active members ((nv,) when they share one)."""
        if self.one_ref:
            r = self.a_ref[0]
            return tuple(arr[k, r] for arr in self.refs)
        return tuple(arr[k][self.a_ref] for arr in self.refs)

    # ------------------------------------------------------------- dynamics
    def _threads(self, columns: int) -> int:
        """Threads for a batched call of ``columns`` members (no thread gets fewer than MIN_COLUMNS)."""
        return max(1, min(self.threads, columns // MIN_COLUMNS))

    def _aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.empty(v.shape)
        if len(self.plant_groups) == 1:
            pool = self.plant_groups[0][0]
            pin.abaInParallel(self._threads(len(out)), pool, q.T, v.T, tau.T, out.T)
            return out
        for pool, pos in self.plant_groups:
            part = np.empty((len(pos), self.nv))
            pin.abaInParallel(self._threads(len(pos)), pool, q[pos].T, v[pos].T, tau[pos].T, part.T)
            out[pos] = part
        return out

    def _tl(self, t: float, on: np.ndarray) -> np.ndarray:
        """TL(t) = amplitude sin(omega t) for the members in ``on``, zero for the others."""
        tl = np.zeros((on.size, self.nv))
        for w in self.omegas:
            sel = on & (self.a_omega == w)
            tl[sel] = self.a_amp[sel] * np.sin(w * t)
        return tl

    def _acc(
        self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dist: tuple[Any, ...] | None
    ) -> np.ndarray:
        """Plant.acceleration / the smooth path: ABA(q, v, tau - F(v) - TL(t)) for every active member.

        ``dist`` (from :meth:`_advance`): the members that may feel TL in this
        period, the earliest and latest of their switch-on times, and whether they
        are all the members with a disturbance and share one omega.
        """
        ext = None
        if self.any_fric:
            ext = self.a_visc * v + self.a_coul * np.sign(v)
        if dist is not None:
            mask, t_first, t_last, simple = dist
            tl = None
            if t >= t_last:  # Disturbance.torque: None while t < t_on
                # members without a disturbance have zero amplitude rows
                tl = self.a_amp * np.sin(self.omegas[0] * t) if simple else self._tl(t, mask)
            elif t >= t_first:
                tl = self._tl(t, mask & ~(t < self.a_t_on))
            if tl is not None:
                ext = tl if ext is None else ext + tl
        return self._aba(q, v, tau if ext is None else tau - ext)

    def _advance(self, t0: float, tau: np.ndarray) -> None:
        """Plant.advance for every active member (Euclidean RK4, torque held)."""
        h, n_sub = self.h, self.n_sub
        q, v = self.q, self.v
        dist = None
        if self.any_dist:
            # members without friction take the smooth path (no TL) while t0 + n h <= t_on
            smooth = ~self.a_fric & (t0 + n_sub * h <= self.a_t_on)
            mask = self.a_has_dist & ~smooth
            if mask.any():
                t_on = self.a_t_on[mask]
                simple = len(self.omegas) == 1 and bool(np.array_equal(mask, self.a_has_dist))
                dist = (mask, float(t_on.min()), float(t_on.max()), simple)
        h2, h6, hh2, hh6 = 0.5 * h, h / 6.0, 0.5 * h * h, h * h / 6.0
        hh4 = 0.25 * h * h
        acc = self._acc
        for j in range(n_sub):
            t = t0 + j * h
            a1 = acc(t, q, v, tau, dist)
            a2 = acc(t + h2, q + h2 * v, v + h2 * a1, tau, dist)
            v3 = v + h2 * a2
            a3 = acc(t + h2, q + h2 * v + hh4 * a1, v3, tau, dist)
            qhv = q + h * v
            a4 = acc(t + h, qhv + hh2 * a2, v + h * a3, tau, dist)
            q = qhv + hh6 * (a1 + a2 + a3)
            v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        self.q, self.v = q, v

    def _apply_events(self, t: float) -> bool:
        """Payload events due at t (per member); True if a model changed."""
        act = self.active
        due = act[self.next_event[act] <= t + 1e-12]
        for b in due:
            plant = self.plants[b]
            labels = plant.apply_events(t)
            self.events[b].extend((float(t), label) for label in labels)
            self.n_applied[b] += len(labels)
            ev = plant.payload_events
            self.next_event[b] = ev[self.n_applied[b]].t if self.n_applied[b] < len(ev) else np.inf
            self.model_keys[b] = model_key(plant.robot.model)
        return due.size > 0

    # ----------------------------------------------------------------- loop
    def run(self) -> list[MemberResult]:
        self.active = np.arange(self.B)
        self.q = np.array(self.refs[1][0][self.ref_idx])  # coords_to_config(q_m(0)) (Euclidean)
        self.v = np.zeros((self.B, self.nv))
        self._layout()
        n, limit = self.n, self.limit
        start = time.perf_counter()
        with np.errstate(all="ignore"):
            for k in range(n + 1):
                if not self.active.size:
                    break
                t = self.t_arr[k]
                if self._apply_events(t):
                    self._layout()
                if self.dist_pending.any():
                    now = self.active[self.dist_pending[self.active] & (t >= self.t_on[self.active] - 1e-12)]
                    for b in now:
                        self.events[b].append((float(t), "disturbance on"))
                        self.dist_pending[b] = False
                # state divergence (simulate: peak = max(|q|.max(), |v|.max()), Python max semantics)
                qmax, vmax = np.abs(self.q).max(axis=1), np.abs(self.v).max(axis=1)
                peak = np.where(vmax > qmax, vmax, qmax)
                bad = ~(peak < limit)
                if bad.any():
                    for i in np.flatnonzero(bad):
                        p = peak[i]
                        what = "is not finite" if not np.isfinite(p) else f"reached {p:.3g}"
                        b = self.active[i]
                        self.divergence[b] = f"state {what} (limit {limit:g})"
                        self.last[b] = k - 1
                    self._drop(bad)
                    if not self.active.size:
                        break
                act = self.active
                ref = self._ref(k)
                if self.full:
                    self.q_log[k, act] = self.q
                    self.v_log[k, act] = self.v
                self.e_log[k, act] = ref[1] - self.q
                tau_c = np.empty((act.size, self.nv))
                for g in self.groups:
                    pos = g.pos
                    gref = ref if self.one_ref else tuple(r[pos] for r in ref)
                    tau_c[pos] = g.compute(t, self.q[pos], self.v[pos], gref)
                    g.write_logs(k, self.logs)
                if self.full:
                    self.cmd_log[k, act] = tau_c
                tau = np.clip(tau_c, -self.a_tlim, self.a_tlim) if self.any_limit else tau_c
                self.tau_log[k, act] = tau
                peak = np.abs(tau).max(axis=1)
                bad = ~(peak < limit * 1e3)
                if bad.any():
                    for i in np.flatnonzero(bad):
                        p = peak[i]
                        what = "is not finite" if not np.isfinite(p) else f"reached {p:.3g} N m"
                        b = act[i]
                        self.divergence[b] = f"controller torque {what}"
                        self.last[b] = k
                    self._drop(bad)
                    tau = tau[~bad]
                    if not self.active.size:
                        break
                if k < n:
                    self._advance(t, tau)
        wall = time.perf_counter() - start
        return [self._member(b, wall / self.B) for b in range(self.B)]

    # -------------------------------------------------------------- results
    def _member(self, b: int, wall: float) -> MemberResult:
        built = self.builts[b]
        diverged = self.divergence[b] is not None
        cut = slice(0, self.last[b] + 1) if diverged else slice(None)
        plant = self.plants[b]
        logs = {name: arr[cut, b].copy() for name, arr in self.logs.items() if b in self.log_members[name]}
        view = _MetricsView(
            t=np.array(self.t_arr[cut]),
            e=self.e_log[cut, b].copy(),
            tau=self.tau_log[cut, b].copy(),
            logs=logs,
            events=self.events[b],
            config={"horizon": self.horizon, "plant": plant.to_dict()},
            diverged=diverged,
            divergence=self.divergence[b],
            wall_time_s=wall,
        )
        record = cast(SimulationResult, view)
        result = self._result(b, view, cut) if self.full else None
        return MemberResult(built.scenario, compute_metrics(record), record, result)

    def _result(self, b: int, view: _MetricsView, cut: slice) -> SimulationResult:
        from .simulate import _versions

        built = self.builts[b]
        r = self.ref_idx[b]
        qd, qm, dqm, ddqm = (arr[cut, r].copy() for arr in self.refs)
        sc = built.scenario
        config: dict[str, Any] = {
            "robot": self.plants[b].robot.source,
            "nv": self.nv,
            "controller": built.controller.config(),
            "plant": self.plants[b].to_dict(),
            "reference": built.reference.to_dict(),
            "sensor": None,
            "events": [[t_event, label] for t_event, label in self.plants[b].scheduled_events()],
            "horizon": self.horizon,
            "ts": self.ts,
            "substep": self.h,
            "divergence_limit": self.limit,
            "versions": _versions(),
            "scenario": sc.to_dict(),
            "rules": built.rules,
            "case": sc.case,
            "seed": sc.seed,
            "batch": {"size": self.B, "threads": self.threads},
        }
        return SimulationResult(
            t=view.t,
            q=self.q_log[cut, b].copy(),
            v=self.v_log[cut, b].copy(),
            qd=qd,
            qm=qm,
            dqm=dqm,
            ddqm=ddqm,
            e=view.e,
            tau=view.tau,
            tau_cmd=self.cmd_log[cut, b].copy(),
            logs=view.logs,
            events=view.events,
            config=config,
            diverged=view.diverged,
            divergence=view.divergence,
            wall_time_s=view.wall_time_s,
        )
