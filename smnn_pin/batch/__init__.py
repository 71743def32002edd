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
:mod:`smnn_pin.studies.sweep` runs those alone.

Modules, one idea each: :mod:`~smnn_pin.batch.members` (batch keys,
:func:`unbatchable_reason`, :class:`RobotCache`, :class:`MemberResult`),
:mod:`~smnn_pin.batch.controllers` (the vectorised controller groups),
:mod:`~smnn_pin.batch.pools` (:func:`model_key`, one ``pin.ModelPool`` per true
model) and :mod:`~smnn_pin.batch.engine` (:func:`simulate_batch` and its lockstep
loop). Everything public is importable from here; the engine reads its own
``smnn_pin.batch.engine.MIN_COLUMNS``.
"""

from __future__ import annotations

from .engine import MIN_COLUMNS, RECORD_MODES, default_threads, simulate_batch
from .members import BATCH_CONTROLLERS, MemberResult, RobotCache, batch_key, robot_key, unbatchable_reason
from .pools import _Pools as _Pools  # private, but tests spy on it here
from .pools import model_key

__all__ = [
    "BATCH_CONTROLLERS",
    "MIN_COLUMNS",
    "RECORD_MODES",
    "MemberResult",
    "RobotCache",
    "batch_key",
    "default_threads",
    "model_key",
    "robot_key",
    "simulate_batch",
    "unbatchable_reason",
]
