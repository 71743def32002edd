"""Vectorised controllers: one group of batch members per controller, numpy over the batch axis.

Each group repeats its controller's single-run operations in the same order
(``ct``: :class:`~smnn_pin.controllers.ComputedTorque`, ``pd``:
:class:`~smnn_pin.controllers.PDGravity`, ``smnn`` and ``nn``:
:class:`~smnn_pin.controllers.SMNN`), so that a member's torques are its
single run's bit for bit; :func:`_controller_groups` sorts the members into groups.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence, cast

import numpy as np
import pinocchio as pin

from ..controllers.computed_torque import ComputedTorque
from ..controllers.pd_gravity import PDGravity
from ..controllers.smnn import SMNN
from ..robot import Robot
from ..scenario import Built


def _matvec(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Stacked M @ x: (G, a, b) @ (G, b) -> (G, a), one gemv per member (same bits as M[i] @ x[i])."""
    return np.matmul(m, x[..., None])[..., 0]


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
