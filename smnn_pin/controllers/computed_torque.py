"""Computed-torque baseline (paper Eq. 34) with the nominal model."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import kernels
from ..checks import positive_joint_vector
from ..dynamics import BatchModel
from ..references import RefSample
from ..robot import Robot
from .base import Controller
from .gain import Gain


def computed_torque(
    dynamics: BatchModel,
    q: np.ndarray,
    v: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
    ddqm: np.ndarray,
    kd: np.ndarray,
    kp: np.ndarray,
) -> np.ndarray:
    r"""Eq. 34 over the member axis, (B, nv).

    $$
    \tau = \bar M(q) \left(\ddot q_m + k_d \dot e + k_p e\right) + \bar V_m(q, \dot q)\, \dot q + \bar G(q)
    $$

    The one implementation of the law: :class:`ComputedTorque`, SMC and the practical SMNN's
    saturation fallback call it ($k_d = 2 \lambda$, $k_p = \lambda^2$). Eq. 34 is inverse dynamics
    at the acceleration $a = \ddot q_m + k_d \dot e + k_p e$, so it is one RNEA pass of the nominal
    model ($\bar M a + \bar V_m \dot q + \bar G$ without forming $\bar M$: the same torque to
    rounding, and one Pinocchio call instead of CRBA, a matrix product and a second RNEA).
    """
    return dynamics.rnea(q, v, ddqm + kd * de + kp * e)


class ComputedTorque(Controller):
    r"""Computed torque on the nominal model (the paper's baseline, Eq. 34).

    $$
    \tau = \bar M(q) \left(\ddot q_m + 2 \lambda \dot e + \lambda^2 e\right)
    + \bar V_m(q, \dot q)\, \dot q + \bar G(q) \tag{34}
    $$

    The overbars are the *nominal* model the controller was built with; with the exact model
    and no disturbance the error obeys $\ddot e + 2 \lambda \dot e + \lambda^2 e = 0$.

    Args:
        robot: Nominal robot.
        lam: Bandwidth $\lambda > 0$ in [1/s], scalar or (nv,) (paper: 12).

    Raises:
        ConfigurationError: lam not positive or not finite; ShapeError: wrong shape.
    """

    name = "ct"
    search_space = (Gain("lam", 1.0, 100.0, default=12.0, doc="bandwidth lam [1/s] (all joints)"),)
    member_arrays = ("_kd", "_kp")

    def __init__(self, robot: Robot, lam: Any = 12.0):
        super().__init__(robot)
        self.lam = positive_joint_vector(lam, self.nv, "lam")
        self._kd = 2.0 * self.lam[None]
        self._kp = self.lam[None] ** 2
        self.reset()

    def reset(self) -> None:
        """Choose the law's implementation for the run (:mod:`smnn_pin.kernels`).

        A single member of a Euclidean robot (nq = nv) takes the compiled law when it is built
        (``_kernels.ct_step``: the operations of :func:`computed_torque` in its order, and the
        same RNEA, in one call); a batch keeps the numpy law, whose RNEA runs on the batch's
        threads (``pin.rneaInParallel``).
        """
        module = kernels.compiled()
        self._compiled = (
            self.size == 1 and self.robot.nq == self.nv and module is not None and hasattr(module, "ct_step")
        )

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """Torques of Eq. 34, (B, nv)."""
        if self._compiled and len(q) == 1:
            dyn = self.dynamics
            _, qm, dqm, ddqm = ref
            return kernels.module().ct_step(  # type: ignore[union-attr, no-any-return]
                dyn.model, dyn.data, q, v, qm, dqm, ddqm, self._kd, self._kp
            )
        e, de = self.tracking_error(q, v, ref)
        return computed_torque(self.dynamics, q, v, e, de, ref.ddqm, self._kd, self._kp)

    def config(self) -> dict[str, Any]:
        """Name and gains."""
        return {"name": self.name, "lam": self.lam.tolist()}
