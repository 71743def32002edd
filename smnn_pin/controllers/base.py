"""The controller contract: ``reset()`` and ``compute(t, q, v, ref) -> tau``."""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from ..references import RefSample
from ..robot import Robot


class Controller(abc.ABC):
    """A digital joint-space tracking controller.

    A controller is built once with the *nominal* robot (what it may know of
    the plant). The simulation calls :meth:`reset` before a run, then
    :meth:`compute` once per controller period with the measured state.

    Subclasses may log per-sample signals: declare their shapes in
    :meth:`log_shapes` and write them in :meth:`write_log`.

    Args:
        robot: The nominal robot. The controller keeps it; do not share it with a plant.
    """

    #: Registry name, e.g. ``"ct"``.
    name: str = "controller"
    #: True if the controller takes a ``seed`` option (scenarios pass theirs).
    uses_seed: bool = False

    def __init__(self, robot: Robot):
        self.robot = robot
        self.nv = robot.nv

    def reset(self) -> None:
        """Forget all internal state (integrators, adaptive estimates)."""

    @abc.abstractmethod
    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """Torque (nv,) in [N m] for the measured state at time ``t``.

        Args:
            t: Time in [s].
            q: Measured configuration (nq,).
            v: Measured joint velocity (nv,).
            ref: Reference sample (q_d, q_m, q_m', q_m''), each (nv,).

        Returns:
            The commanded torque (nv,).
        """

    def tracking_error(self, q: np.ndarray, v: np.ndarray, ref: RefSample) -> tuple[np.ndarray, np.ndarray]:
        """E = q_m - q and e' = q_m' - q' (nv,), on the configuration manifold."""
        if self.robot.is_euclidean:
            return ref.qm - q, ref.dqm - v
        return self.robot.difference(q, self.robot.coords_to_config(ref.qm)), ref.dqm - v

    def log_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of the per-sample signals this controller logs (name -> shape)."""
        return {}

    def write_log(self, k: int, logs: dict[str, np.ndarray]) -> None:
        """Write the signals of the last :meth:`compute` into ``logs[name][k]``."""

    def config(self) -> dict[str, Any]:
        """Everything needed to rebuild this controller (name and gains), as plain data."""
        return {"name": self.name}
