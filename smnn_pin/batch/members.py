"""Batch members: which scenarios may share a batch, the robot cache that builds them, what each gets back.

Scenarios with equal :func:`batch_key` may share a batch if :func:`unbatchable_reason`
finds nothing against them; :class:`RobotCache` loads each robot once for all of
them; :class:`MemberResult` is what :func:`~smnn_pin.batch.simulate_batch` gives
back per member.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..assembly import Built, build, scenario_locked_joints
from ..controllers import REGISTRY
from ..controllers.base import Controller
from ..loop import SimulationResult
from ..robot import Robot, load_robot
from ..scenario import Scenario


def robot_key(scenario: Scenario) -> tuple[Any, ...]:
    """What identifies the robot a scenario loads."""
    locked = scenario_locked_joints(scenario)
    return (
        scenario.robot,
        locked,
        tuple(scenario.package_dirs),
        scenario.tip,
        scenario.base,
        bool(scenario.balance_inertia),
    )


def batch_key(scenario: Scenario) -> tuple[Any, ...]:
    """Scenarios with equal keys may share a batch: same robot, horizon, Ts and h."""
    return (*robot_key(scenario), float(scenario.horizon), float(scenario.ts), float(scenario.substep))


def chunks_by_key(scenarios: Sequence[Scenario], parts: int) -> list[list[int]]:
    """Indices of ``scenarios`` cut into batches: same :func:`batch_key` each, ``parts`` per key at most.

    Each key's scenarios (in their order) are split into at most ``parts`` contiguous
    chunks of near-equal size, so ``parts`` processes each get a share of every key.
    """
    by_key: dict[tuple[Any, ...], list[int]] = {}
    for i, sc in enumerate(scenarios):
        by_key.setdefault(batch_key(sc), []).append(i)
    out: list[list[int]] = []
    for idx in by_key.values():
        n = max(1, min(parts, len(idx)))
        size = -(-len(idx) // n)
        out.extend(idx[k : k + size] for k in range(0, len(idx), size))
    return out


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
            self._robots[key] = load_robot(
                scenario.robot,
                locked_joints=key[1],
                package_dirs=key[2],
                tip=key[3],
                base=key[4],
                balance_inertia=key[5],
            )
        return self._robots[key]

    def build(self, scenario: Scenario) -> Built:
        """:func:`~smnn_pin.assembly.build` with the cached robot."""
        return build(scenario, robot=self.robot(scenario))


def unbatchable_reason(scenario: Scenario, built: Built | None = None) -> str | None:
    """Why a scenario cannot be a batch member, or None if it can.

    Every registered controller is written batch-first (:class:`~smnn_pin.controllers.Controller`),
    every sensor option and continuous joints run batched: only a controller
    that is not a :class:`~smnn_pin.controllers.Controller` or that opts out
    (``batchable = False``) runs alone.

    Args:
        scenario: The scenario.
        built: The scenario built (to check the controller object); optional.
    """
    if scenario.plant != "pinocchio":
        return f"the {scenario.plant} plant runs member by member"
    factory = REGISTRY.get(scenario.controller)
    ctrl: Any = factory if built is None else built.controller
    cls = ctrl if isinstance(ctrl, type) else type(ctrl)
    if factory is None or not (isinstance(cls, type) and issubclass(cls, Controller)):
        return f'controller "{scenario.controller}" is not a batch-first Controller'
    if not getattr(cls, "batchable", True):
        return f'controller "{scenario.controller}" opts out of batches (batchable = False)'
    return None


@dataclass
class MemberResult:
    """What a batch gives back for one member.

    Attributes:
        scenario: The member's scenario (None when built outside a scenario).
        metrics: :func:`~smnn_pin.metrics.compute_metrics` of the member's run;
            ``wall_time_s`` is the batch's loop time divided by its size.
        record: What the metrics are computed from (t, e, tau, logs, events,
            config), usable as a :class:`~smnn_pin.loop.SimulationResult`
            by the functions of :mod:`smnn_pin.metrics`.
        result: The whole run when recorded with ``record="full"``, else None.
        robustness: With ``simulate_batch(..., robustness=True)``: the relative change of the
            RMS error after the payload in the member's twin run
            (:mod:`~smnn_pin.batch.robustness`); else None.
    """

    scenario: Scenario | None
    metrics: dict[str, Any]
    record: SimulationResult
    result: SimulationResult | None = None
    robustness: float | None = None

    @property
    def diverged(self) -> bool:
        """True if the member was stopped early."""
        return bool(self.metrics["diverged"])


@dataclass
class MetricsView:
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
        """Degrees of freedom (columns of ``e``)."""
        return int(self.e.shape[1])
