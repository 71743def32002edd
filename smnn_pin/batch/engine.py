"""The lockstep engine: :func:`simulate_batch` and its loop, which mirrors ``simulate`` step for step.

The state of the active members is a pair of (B, nq), (B, nv) arrays; each
sample the controller groups (:mod:`~smnn_pin.batch.controllers`) give the
torques, and the plant's RK4 substeps call ``pin.abaInParallel`` once per stage
for each group of members with equal true models (:mod:`~smnn_pin.batch.pools`).
Members that diverge are stopped and flagged; the others go on.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any, Sequence, cast

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError
from ..metrics import compute_metrics
from ..scenario import Built, Scenario
from ..simulate import SimulationResult, check_times
from .controllers import _controller_groups
from .members import MemberResult, RobotCache, _MetricsView, unbatchable_reason
from .pools import _Pools, model_key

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
        from ..simulate import _versions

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
