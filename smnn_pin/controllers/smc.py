"""Classical sliding-mode control on the nominal model, with a boundary layer (no network).

With e = q_m - q and the paper's sliding surface (Eq. 2), per controller sample:

    S   = e' + 2 lam e + lam^2 int_0^t e
    tau = Mbar(q) (q_m'' + 2 lam e' + lam^2 e) + Vbar(q, q') q' + Gbar(q) + K sat(S / phi)

the computed-torque law (Eq. 34) plus a robust term: sat(x) = clip(x, -1, 1) per joint
(Slotine's boundary layer), so the switching gain K acts as the linear gain K / phi on S
inside the layer |S_j| < phi_j and as the bounded relay K sgn(S) outside it.

Defaults, the same for any robot:

* lam = 12 1/s (the paper's);
* K = kappa diag(Mbar(q_home)) [N m] with kappa = 20 rad/s^2 (``kappa``, or give ``k``
  in N m directly): the relay can supply 20 rad/s^2 of each joint's home-posture
  inertia; on the paper's arm K = (200, 46) N m, about three times what its 1 kg payload
  (20 N m) and Case 2 friction at the sinusoid's peak speed (38 N m) ask of the shoulder.
  (kappa = 50 halves the error after 2 s there but peaks at 620 N m in the first 0.1 s,
  where kappa = 20 peaks as computed torque does, 225 N m);
* phi = 0.5 rad/s (``phi``): inside the layer the gain on S is K / phi =
  40 diag(Mbar) 1/s, so the S-loop's pole is near -40 1/s, well inside what a
  1 ms sampled loop tolerates (2 / Ts = 2000 1/s), and no chattering.

The integral of e advances by explicit Euler at Ts after the sample's torque, as in
the SMNN. The numerics are written over a leading batch axis (:func:`smc_law`: states
(B, nv), Mbar (B, nv, nv)); the controller wraps them for one run with B = 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..plant import as_joint_vector
from ..references import RefSample
from ..robot import Robot
from .base import Controller

#: Default relay authority kappa [rad/s^2] (K = kappa diag(Mbar(q_home))) and layer width phi [rad/s].
DEFAULT_KAPPA = 20.0
DEFAULT_PHI = 0.5


def smc_law(
    m_bar: np.ndarray,
    nle: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
    int_e: np.ndarray,
    ddqm: np.ndarray,
    lam: np.ndarray,
    k: np.ndarray,
    phi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The law over a batch: (tau (B, nv), S (B, nv)).

    Args:
        m_bar: Nominal inertia Mbar(q) (B, nv, nv).
        nle: Vbar q' + Gbar (B, nv).
        e: Tracking error q_m - q (B, nv).
        de: Its rate (B, nv).
        int_e: Integral of e (B, nv).
        ddqm: Reference acceleration (B, nv).
        lam: Bandwidth (nv,) [1/s].
        k: Switching gain K (nv,) [N m].
        phi: Layer width (nv,) [rad/s].
    """
    s = de + 2.0 * lam * e + lam**2 * int_e
    u = ddqm + 2.0 * lam * de + lam**2 * e
    tau = np.einsum("bij,bj->bi", m_bar, u) + nle + k * np.clip(s / phi, -1.0, 1.0)
    return tau, s


class SlidingMode(Controller):
    """Computed torque plus K sat(S / phi) on the paper's S (see the module docstring).

    Args:
        robot: Nominal robot.
        lam: Bandwidth lam > 0 [1/s], scalar or (nv,) (paper 12).
        k: Switching gain K > 0 [N m], scalar or (nv,); default kappa diag(Mbar(q_home)).
        kappa: Default K's authority > 0 [rad/s^2] (only without ``k``; default 20).
        phi: Boundary-layer width > 0 [rad/s], scalar or (nv,) (default 0.5).

    Raises:
        ConfigurationError: A gain not positive or not finite, both ``k`` and ``kappa`` given.
        ShapeError: A gain of the wrong shape.
    """

    name = "smc"

    def __init__(
        self, robot: Robot, lam: Any = 12.0, k: Any = None, kappa: Any = None, phi: Any = DEFAULT_PHI
    ):
        super().__init__(robot)
        self.lam = as_joint_vector(lam, self.nv, "lam", nonnegative=False)
        if k is not None and kappa is not None:
            raise ConfigurationError(f"give k [N m] or kappa [rad/s^2], not both (k={k}, kappa={kappa})")
        self.kappa = None if k is not None else float(DEFAULT_KAPPA if kappa is None else kappa)
        if k is None:
            k = self.kappa * np.diag(robot.mass_matrix(robot.q_home))
        self.k = as_joint_vector(k, self.nv, "k", nonnegative=False)
        self.phi = as_joint_vector(phi, self.nv, "phi", nonnegative=False)
        for name in ("lam", "k", "phi"):
            val = getattr(self, name)
            if np.any(val <= 0):
                raise ConfigurationError(f"{name} must be > 0, got {val.tolist()}")
        self.reset()

    def reset(self) -> None:
        """Zero integral of e."""
        self.int_e = np.zeros((1, self.nv))  # (B, nv), B = 1
        self._t_prev: float | None = None
        self._pending: np.ndarray | None = None
        self._last_s = np.zeros(self.nv)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """Torque at sample t (a batch of one); first advance the integral of e by Euler."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        if dt > 0 and self._pending is not None:
            self.int_e += dt * self._pending
        e, de = self.tracking_error(q, v, ref)
        m_bar = self.robot.mass_matrix(q)[None]
        nle = self.robot.nle(q, v)[None]
        tau, s = smc_law(
            m_bar, nle, e[None], de[None], self.int_e, ref.ddqm[None], self.lam, self.k, self.phi
        )
        self._pending = e[None]
        self._last_s = s[0]
        return tau[0]

    def log_shapes(self) -> dict[str, tuple[int, ...]]:
        """The sliding surface S."""
        return {"S": (self.nv,)}

    def write_log(self, k: int, logs: dict[str, np.ndarray]) -> None:
        """Write this sample's S."""
        logs["S"][k] = self._last_s

    def config(self) -> dict[str, Any]:
        """Name and gains."""
        return {
            "name": self.name,
            "lam": self.lam.tolist(),
            "k": self.k.tolist(),
            "kappa": self.kappa,
            "phi": self.phi.tolist(),
            "update": "integral of e by explicit Euler at the controller period, after the sample's torque",
        }
