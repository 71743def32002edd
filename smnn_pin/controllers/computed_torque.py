"""Computed-torque baseline (paper Eq. 34) with the nominal model."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..plant import as_joint_vector
from ..references import RefSample
from ..robot import Robot
from .base import Controller


class ComputedTorque(Controller):
    """tau = Mbar(q) (q_m'' + 2 lam e' + lam^2 e) + Vbar(q, q') q' + Gbar(q)   (Eq. 34).

    The overbars are the *nominal* model the controller was built with; with
    the exact model and no disturbance the error obeys e'' + 2 lam e' + lam^2 e = 0.

    Args:
        robot: Nominal robot.
        lam: Bandwidth lam > 0 in [1/s], scalar or (nv,) (paper: 12).

    Raises:
        ConfigurationError: lam not positive or not finite; ShapeError: wrong shape.
    """

    name = "ct"

    def __init__(self, robot: Robot, lam: Any = 12.0):
        super().__init__(robot)
        self.lam = as_joint_vector(lam, self.nv, "lam", nonnegative=False)
        if np.any(self.lam <= 0):
            raise ConfigurationError(f"lam must be > 0, got {self.lam.tolist()}")
        self._kd = 2.0 * self.lam
        self._kp = self.lam**2

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """Torque of Eq. 34."""
        e, de = self.tracking_error(q, v, ref)
        m = self.robot.mass_matrix(q)
        return m @ (ref.ddqm + self._kd * de + self._kp * e) + self.robot.nle(q, v)

    def config(self) -> dict[str, Any]:
        """Name and gains."""
        return {"name": self.name, "lam": self.lam.tolist()}
