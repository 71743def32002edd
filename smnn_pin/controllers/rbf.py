r"""The RBF network of the SMNN controller (paper Eq. 8).

$$
y = W\, Q(V e), \qquad Q_j = \exp\left(-\frac{(x_j - m_j)^2}{s_j^2}\right), \qquad x = V e \tag{8}
$$

with $V$ (k, n), $W$ (n_out, k), centres $m$ (k,) and widths $s$ (k,). The three
Jacobians of $Q$ at the current estimates are diagonal $k \times k$ matrices; we keep
their diagonals as (k,) vectors:

$$
\begin{align*}
Q_V &= \frac{\partial Q}{\partial x} = \operatorname{diag}\left(-\frac{2 (x_j - m_j)}{s_j^2} Q_j\right) \\
Q_m &= \frac{\partial Q}{\partial m} = \operatorname{diag}\left(\frac{2 (x_j - m_j)}{s_j^2} Q_j\right) \\
Q_S &= \frac{\partial Q}{\partial s} = \operatorname{diag}\left(\frac{2 (x_j - m_j)^2}{s_j^3} Q_j\right)
\end{align*}
$$
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import NamedTuple

import numpy as np

from ..dynamics import matvec
from ..exceptions import ConfigurationError, ShapeError


class RBFEval(NamedTuple):
    r"""One evaluation of B networks at their inputs $e$ (B, n_in): every array has a leading member axis.

    Attributes:
        x: Hidden-layer input $x = V e$ (B, k).
        q: Hidden outputs $Q$ (B, k).
        y: Network output $y = W Q$ (B, n_out).
        q_v: Diagonal of $Q_V = \partial Q / \partial x$ (B, k).
        q_m: Diagonal of $Q_m = \partial Q / \partial m$ (B, k).
        q_s: Diagonal of $Q_S = \partial Q / \partial s$ (B, k).
    """

    x: np.ndarray
    q: np.ndarray
    y: np.ndarray
    q_v: np.ndarray
    q_m: np.ndarray
    q_s: np.ndarray


def evaluate(
    W: np.ndarray,
    V: np.ndarray,
    m: np.ndarray,
    s: np.ndarray,
    e: np.ndarray,
    compiled: ModuleType | None = None,
) -> RBFEval:
    """Output and Jacobian diagonals of B networks at inputs ``e`` (B, n_in) (Eq. 8).

    Args:
        W: Output weights (B, n_out, k).
        V: Input weights (B, k, n_in).
        m: Centres (B, k).
        s: Widths (B, k).
        e: Inputs (B, n_in).
        compiled: :mod:`smnn_pin._kernels` to evaluate there (one call; the same operations,
            equal to rounding, see :mod:`smnn_pin.kernels`), or None for this numpy code.
    """
    if compiled is not None:
        return RBFEval(*compiled.rbf_evaluate(W, V, m, s, e))
    x = matvec(V, e)
    d = x - m
    inv_s2 = 1.0 / (s * s)
    q = np.exp(-d * d * inv_s2)  # Eq. 8: Q_j = exp(-(x_j - m_j)^2 / s_j^2)
    g = 2.0 * d * inv_s2 * q
    return RBFEval(x, q, matvec(W, q), -g, g, g * d / s)


@dataclass
class RBFNetwork:
    """Parameters of the RBF network (mutable: the adaptation laws update them).

    Attributes:
        W: Output weights (n_out, k).
        V: Input weights (k, n_in).
        m: Centres (k,).
        s: Widths (k,), never zero (see :mod:`smnn_pin.controllers.smnn`).
    """

    W: np.ndarray
    V: np.ndarray
    m: np.ndarray
    s: np.ndarray

    def __post_init__(self) -> None:
        k = self.m.shape[0] if self.m.ndim == 1 else -1
        if self.m.ndim != 1 or self.s.shape != (k,):
            raise ShapeError("RBF centres/widths", "(k,), (k,)", (self.m.shape, self.s.shape))
        if self.V.ndim != 2 or self.V.shape[0] != k:
            raise ShapeError("RBF V", f"({k}, n_in)", self.V.shape)
        if self.W.ndim != 2 or self.W.shape[1] != k:
            raise ShapeError("RBF W", f"(n_out, {k})", self.W.shape)
        if np.any(self.s == 0):
            raise ConfigurationError("RBF widths s must be nonzero")

    @classmethod
    def random(cls, n_in: int, n_hidden: int, n_out: int, rng: np.random.Generator) -> RBFNetwork:
        """SPEC's initialisation, drawn in this order: $W, V, m$ uniform in (-1, 1), $s$ in (0.5, 1.5)."""
        w = rng.uniform(-1.0, 1.0, size=(n_out, n_hidden))
        v = rng.uniform(-1.0, 1.0, size=(n_hidden, n_in))
        m = rng.uniform(-1.0, 1.0, size=n_hidden)
        s = rng.uniform(0.5, 1.5, size=n_hidden)
        return cls(w, v, m, s)

    def copy(self) -> RBFNetwork:
        """Deep copy."""
        return RBFNetwork(self.W.copy(), self.V.copy(), self.m.copy(), self.s.copy())

    @property
    def n_hidden(self) -> int:
        """Number of hidden neurons $k$."""
        return int(self.m.shape[0])

    def evaluate(self, e: np.ndarray) -> RBFEval:
        """This one network at input ``e`` (n_in,): :func:`evaluate` as a batch of one, arrays (k,)."""
        ev = evaluate(
            self.W[None], self.V[None], self.m[None], self.s[None], np.asarray(e, dtype=float)[None]
        )
        return RBFEval(*(a[0] for a in ev))

    def output(self, e: np.ndarray) -> np.ndarray:
        r"""The network's output $y = W\, Q(V e)$ (n_out,)."""
        return self.evaluate(e).y
