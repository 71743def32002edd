"""PD plus gravity compensation, the simplest model-based baseline."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import as_joint_vector, positive_joint_vector
from ..references import RefSample
from ..robot import Robot
from .base import Controller


class PDGravity(Controller):
    r"""PD control plus the nominal gravity.

    $$
    \tau = K_p e + K_d \dot e + \bar G(q)
    $$

    Default gains are inertia-scaled so the same call suits any robot:
    $K_p = \lambda^2 d$, $K_d = 2 \lambda d$, with $d$ the diagonal of $\bar M$ at the home posture
    and $\lambda = 12$ 1/s (the paper's bandwidth).

    Args:
        robot: Nominal robot.
        kp: Proportional gains (nv,) or scalar in [N m/rad], > 0; default inertia-scaled.
        kd: Derivative gains (nv,) or scalar in [N m s/rad], >= 0; default inertia-scaled.
        lam: Bandwidth used for the default gains in [1/s], scalar or (nv,), > 0.

    Raises:
        ShapeError: A gain of the wrong shape.
        ConfigurationError: kp or lam not > 0, kd negative, or a gain not finite.
    """

    name = "pd"
    member_arrays = ("_kp", "_kd")

    def __init__(self, robot: Robot, kp: Any = None, kd: Any = None, lam: Any = 12.0):
        super().__init__(robot)
        lam = positive_joint_vector(lam, self.nv, "lam")
        diag = np.diag(robot.mass_matrix(robot.q_home)).copy()
        self.kp = positive_joint_vector(lam**2 * diag if kp is None else kp, self.nv, "kp")
        self.kd = as_joint_vector(2 * lam * diag if kd is None else kd, self.nv, "kd")
        self._kp, self._kd = self.kp[None], self.kd[None]

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """PD on the tracking error plus nominal gravity, (B, nv)."""
        e, de = self.tracking_error(q, v, ref)
        return self._kp * e + self._kd * de + self.dynamics.gravity(q)

    def config(self) -> dict[str, Any]:
        """Name and gains."""
        return {"name": self.name, "kp": self.kp.tolist(), "kd": self.kd.tolist()}
