"""The sliding-mode neural-network (SMNN) controller of Wai (2003), for n joints.

Per controller sample t_k (period Ts), with e = q_m - q:

    S   = e' + 2 lam e + lam^2 int_0^t e                    (Eq. 2)
    U   = W Q(V e) + Us,   Us = eps sgn(S)                   (Eq. 10, 21)
    tau = Mbar(q) U  (torque map "nominal")  or  U  ("identity")   [assumed, SPEC]

and the adaptation laws, advanced by explicit Euler at Ts after the torque is
computed (so the sample's torque uses the estimates of that sample):

    W'   = eta1 S Q^T                                        (Eq. 17)
    V'   = eta2 Q_V^T W^T S e^T                              (Eq. 18)
    m'   = eta3 Q_m^T W^T S                                  (Eq. 19)
    s'   = eta4 Q_S^T W^T S                                  (Eq. 20)
    eps' = eta5 ||S||_1                                      (Eq. 22)

Widths guard: Q divides by s_j^2, so a width driven to zero would make the
network undefined. After each update, any |s_j| < ``s_min`` (default 1e-3) is set
to ``s_min`` with its sign kept; the number of widths clamped at each sample is
logged as ``s_clamped`` (0 in all the paper's runs we made). The literal law
has no other guard: its torque is what the paper's equations give.

The NN-only ablation (Figs. 8-9) is the same network and laws with Us = 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import ConfigurationError, ShapeError
from ..plant import as_joint_vector
from ..references import RefSample
from ..robot import Robot
from .base import Controller
from .rbf import RBFEval, RBFNetwork

#: The paper's gains (Eq. 31): lam, eta1..eta5.
PAPER_LAM = 12.0
PAPER_ETA = (45.0, 45.0, 5.0, 5.0, 48.0)
TORQUE_MAPS = ("nominal", "identity")


def check_eta(eta: Any) -> np.ndarray:
    """Five positive finite learning rates (eta1..eta5).

    Raises:
        ShapeError: Not five numbers.
        ConfigurationError: Not finite or not positive.
    """
    arr = np.atleast_1d(np.asarray(eta, dtype=float))
    if arr.shape != (5,):
        raise ShapeError("eta (eta1..eta5)", (5,), arr.shape)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"eta1..eta5 must be finite and > 0, got {arr.tolist()}")
    return arr


def adaptation_rates(
    s_vec: np.ndarray, e: np.ndarray, net: RBFNetwork, ev: RBFEval, eta: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time derivatives of W, V, m, s (Eqs. 17-20) at the current estimates.

    Args:
        s_vec: Sliding surface S (n,).
        e: Network input e (n,).
        net: Current estimates.
        ev: The network evaluated at ``e`` with those estimates.
        eta: (eta1, ..., eta5).

    Returns:
        (W', V', m', s') with the shapes of W, V, m, s.
    """
    wts = net.W.T @ s_vec  # W^T S (k,)
    d_w = eta[0] * np.outer(s_vec, ev.q)  # Eq. 17: W' = eta1 S Q^T
    d_v = eta[1] * np.outer(ev.q_v * wts, e)  # Eq. 18: V' = eta2 Q_V^T W^T S e^T
    d_m = eta[2] * (ev.q_m * wts)  # Eq. 19: m' = eta3 Q_m^T W^T S
    d_s = eta[3] * (ev.q_s * wts)  # Eq. 20: s' = eta4 Q_S^T W^T S
    return d_w, d_v, d_m, d_s


class SMNN(Controller):
    """Sliding-mode neural-network controller, exactly as the paper derives it.

    Args:
        robot: Nominal robot (used only by the ``nominal`` torque map).
        lam: Sliding-surface bandwidth lam > 0 [1/s], scalar or (nv,) (paper 12).
        eta: Learning rates eta1..eta5 > 0 (paper 45, 45, 5, 5, 48).
        hidden: Number of hidden neurons k >= 1 (paper 20).
        seed: Seed of the network's random initialisation.
        torque_map: ``nominal`` (tau = Mbar(q) U, default) or ``identity`` (tau = U).
        eps0: Initial bound eps(0) >= 0 (paper 0).
        s_min: Smallest allowed |s_j| (width guard) > 0.

    Raises:
        ConfigurationError: Gains not positive/finite, unknown torque map.
        ShapeError: Gains of the wrong shape.
    """

    name = "smnn"
    uses_seed = True
    #: Whether the robust term Us = eps sgn(S) is used (False for the NN-only ablation).
    robust = True

    def __init__(
        self,
        robot: Robot,
        lam: Any = PAPER_LAM,
        eta: Any = PAPER_ETA,
        hidden: int = 20,
        seed: int = 0,
        torque_map: str = "nominal",
        eps0: float = 0.0,
        s_min: float = 1e-3,
    ):
        super().__init__(robot)
        self.lam = as_joint_vector(lam, self.nv, "lam", nonnegative=False)
        if np.any(self.lam <= 0):
            raise ConfigurationError(f"lam must be > 0, got {self.lam.tolist()}")
        self.eta = check_eta(eta)
        if isinstance(hidden, bool) or not isinstance(hidden, (int, np.integer)) or hidden < 1:
            raise ConfigurationError(f"hidden must be an integer >= 1, got {hidden!r}")
        self.hidden = int(hidden)
        if torque_map not in TORQUE_MAPS:
            raise ConfigurationError(
                f'Unknown torque map "{torque_map}"; valid torque maps: {list(TORQUE_MAPS)}'
            )
        self.torque_map = torque_map
        if not (np.isfinite(eps0) and eps0 >= 0):
            raise ConfigurationError(f"eps0 must be finite and >= 0, got {eps0}")
        self.eps0 = float(eps0)
        if not (np.isfinite(s_min) and s_min > 0):
            raise ConfigurationError(f"s_min must be finite and > 0, got {s_min}")
        self.s_min = float(s_min)
        self.seed = int(seed)
        self._kd = 2.0 * self.lam
        self._kp = self.lam**2
        self.reset()

    def reset(self) -> None:
        """Fresh random network (from the seed), zero integral, eps = eps0."""
        rng = np.random.default_rng(self.seed)
        self.net = RBFNetwork.random(self.nv, self.hidden, self.nv, rng)
        self.int_e = np.zeros(self.nv)
        self.eps = self.eps0
        self._ts: float | None = None
        self._t_prev: float | None = None
        self._pending: tuple[np.ndarray, np.ndarray, RBFEval] | None = None
        self._last_y = np.zeros(self.nv)
        self._last_s = np.zeros(self.nv)
        self._n_clamped = 0
        self.s_clamped_total = 0

    # ------------------------------------------------------------------ law
    def sliding_surface(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        """S = e' + 2 lam e + lam^2 int e (Eq. 2)."""
        return de + self._kd * e + self._kp * self.int_e

    def robust_term(self, s_vec: np.ndarray) -> np.ndarray:
        """Us = eps sgn(S) (Eq. 21); zero for the NN-only ablation."""
        if not self.robust:
            return np.zeros(self.nv)
        return self.eps * np.sign(s_vec)

    def eps_rate(self, s_vec: np.ndarray) -> float:
        """Eps' = eta5 S^T sgn(S) = eta5 ||S||_1 (Eq. 22); zero for the NN-only ablation."""
        if not self.robust:
            return 0.0
        return float(self.eta[4] * np.abs(s_vec).sum())

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """Torque at sample t; then advance integral and estimates by one period."""
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        e, de = self.tracking_error(q, v, ref)
        if dt > 0:  # the integral and the laws advance by explicit Euler at Ts
            self._advance(dt)
        s_vec = self.sliding_surface(e, de)
        ev = self.net.evaluate(e)
        us = self.robust_term(s_vec)
        u = ev.y + us  # Eq. 10: U = W Q(V e) + Us
        tau = self.robot.mass_matrix(q) @ u if self.torque_map == "nominal" else u
        self._pending = (e, s_vec, ev)
        self._last_y, self._last_s = ev.y, s_vec
        return tau

    def _advance(self, dt: float) -> None:
        """Explicit Euler step of int e, W, V, m, s, eps with the previous sample's values."""
        assert self._pending is not None
        e, s_vec, ev = self._pending
        d_w, d_v, d_m, d_s = adaptation_rates(s_vec, e, self.net, ev, self.eta)
        net = self.net
        net.W += dt * d_w
        net.V += dt * d_v
        net.m += dt * d_m
        net.s += dt * d_s
        small = np.abs(net.s) < self.s_min  # width guard (see module docstring)
        self._n_clamped = int(small.sum())
        if self._n_clamped:
            net.s[small] = np.where(net.s[small] < 0, -self.s_min, self.s_min)
            self.s_clamped_total += self._n_clamped
        self.eps += dt * self.eps_rate(s_vec)  # Eq. 22
        self.int_e += dt * e

    # -------------------------------------------------------------- logging
    def log_shapes(self) -> dict[str, tuple[int, ...]]:
        """S, eps, NN output, parameter norms, widths clamped."""
        n = self.nv
        return {
            "S": (n,),
            "eps": (),
            "nn": (n,),
            "norm_W": (),
            "norm_V": (),
            "norm_m": (),
            "norm_s": (),
            "s_clamped": (),
        }

    def write_log(self, k: int, logs: dict[str, np.ndarray]) -> None:
        """Write this sample's signals."""
        logs["S"][k] = self._last_s
        logs["eps"][k] = self.eps
        logs["nn"][k] = self._last_y
        net = self.net
        logs["norm_W"][k] = np.linalg.norm(net.W)
        logs["norm_V"][k] = np.linalg.norm(net.V)
        logs["norm_m"][k] = np.linalg.norm(net.m)
        logs["norm_s"][k] = np.linalg.norm(net.s)
        logs["s_clamped"][k] = self._n_clamped

    def config(self) -> dict[str, Any]:
        """Name, gains, seed, torque map, initialisation."""
        return {
            "name": self.name,
            "lam": self.lam.tolist(),
            "eta": self.eta.tolist(),
            "hidden": self.hidden,
            "seed": self.seed,
            "torque_map": self.torque_map,
            "eps0": self.eps0,
            "s_min": self.s_min,
            "init": "rng=numpy.default_rng(seed); W,V,m ~ U(-1,1); s ~ U(0.5,1.5)",
            "update": "explicit Euler at the controller period, after the sample's torque",
        }


class NNOnly(SMNN):
    """The NN controller alone (paper Figs. 8-9): the SMNN law with Us = 0 (eps unused)."""

    name = "nn"
    robust = False
