"""References: commands q_d(t) and the reference model that smooths them.

A *command* maps time to q_d (per joint). A :class:`Reference` maps time to the
reference-model outputs q_m, q_m', q_m'' (and the command q_d). The paper's
reference model (SPEC, Fig. 1, **[assumed]**) is per joint critically damped
second order, ``q_m'' = wn^2 (q_d - q_m) - 2 wn q_m'``, wn = 10 rad/s, started at
rest at q_d(0).

The filtered reference is integrated with the classical RK4 scheme at the
plant substep h, exactly as the plant is; because the filter is linear and time
invariant, one RK4 step is the affine map ``x+ = P x + g0 u(t) + g1 u(t + h/2) +
g2 u(t + h)``, which we compose over a controller period and evaluate for all
samples at once (vectorised over time, no per-substep Python loop).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, NamedTuple, Sequence

import numpy as np

from .checks import check_times
from .exceptions import ConfigurationError, ShapeError


class RefSample(NamedTuple):
    """Reference at one instant, all (nv,) in joint coordinates."""

    qd: np.ndarray
    qm: np.ndarray
    dqm: np.ndarray
    ddqm: np.ndarray


@dataclass(frozen=True)
class RefTrajectory:
    """A reference sampled at times ``t`` (N,); arrays are (N, nv) and read-only."""

    t: np.ndarray
    qd: np.ndarray
    qm: np.ndarray
    dqm: np.ndarray
    ddqm: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "qd", "qm", "dqm", "ddqm"):
            getattr(self, name).setflags(write=False)

    def sample(self, k: int) -> RefSample:
        """The reference at sample index ``k``."""
        return RefSample(self.qd[k], self.qm[k], self.dqm[k], self.ddqm[k])


# ----------------------------------------------------------------- commands
def sinusoid_shape(t: np.ndarray, period: float = 2.0) -> np.ndarray:
    """sin(2 pi t / period): the paper's periodic sinusoid (1 rad, period 2 s)."""
    return np.sin(2.0 * np.pi * np.asarray(t) / period)


def triangle_shape(t: np.ndarray, period: float = 2.0) -> np.ndarray:
    """(2/pi) arcsin(sin(2 pi t / period)): 0 at t = 0, +1 at period/4, -1 at 3 period/4."""
    return (2.0 / np.pi) * np.arcsin(np.sin(2.0 * np.pi * np.asarray(t) / period))


SHAPES: dict[str, Callable[..., np.ndarray]] = {
    "sinusoid": sinusoid_shape,
    "triangle": triangle_shape,
}


@dataclass(frozen=True)
class Command:
    """A per-joint command q_d(t) = offset + amplitude * shape(t).

    Args:
        kind: ``sinusoid``, ``triangle``, ``constant`` or ``callable``.
        amplitude: Per-joint amplitude (nv,) in [rad] or [m].
        offset: Per-joint offset (nv,).
        period: Period in [s] of the periodic shapes.
        func: For ``callable``: f(t: (N,) array) -> (N, nv) array.
    """

    kind: str
    amplitude: np.ndarray
    offset: np.ndarray
    period: float = 2.0
    func: Callable[[np.ndarray], np.ndarray] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        valid = sorted([*SHAPES, "constant", "callable"])
        if self.kind not in valid:
            raise ConfigurationError(f'Unknown reference "{self.kind}"; valid references: {valid}')
        amp = np.atleast_1d(np.asarray(self.amplitude, dtype=float))
        off = np.atleast_1d(np.asarray(self.offset, dtype=float))
        if amp.ndim != 1 or off.ndim != 1 or (amp.size != off.size and 1 not in (amp.size, off.size)):
            raise ShapeError("reference amplitude/offset", "(nv,)", (amp.shape, off.shape))
        n = max(amp.size, off.size)
        object.__setattr__(self, "amplitude", np.broadcast_to(amp, (n,)).copy())
        object.__setattr__(self, "offset", np.broadcast_to(off, (n,)).copy())
        if not (np.all(np.isfinite(self.amplitude)) and np.all(np.isfinite(self.offset))):
            raise ConfigurationError("Reference amplitude and offset must be finite")
        if not (np.isfinite(self.period) and self.period > 0):
            raise ConfigurationError(f"Reference period must be > 0 [s], got {self.period}")
        if self.kind == "callable" and self.func is None:
            raise ConfigurationError("A 'callable' reference needs func")

    @property
    def nv(self) -> int:
        """Number of joints it commands."""
        return int(self.amplitude.size)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """q_d at times ``t`` (N,) -> (N, nv)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.kind == "callable":
            assert self.func is not None
            out = np.asarray(self.func(t), dtype=float)
            if out.shape != (t.size, self.nv):
                raise ShapeError("callable reference output", (t.size, self.nv), out.shape)
            return out
        if self.kind == "constant":
            return np.broadcast_to(self.offset, (t.size, self.nv)).copy()
        shape = SHAPES[self.kind](t, self.period)
        return self.offset + shape[:, None] * self.amplitude

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        return {
            "kind": self.kind,
            "amplitude": self.amplitude.tolist(),
            "offset": self.offset.tolist(),
            "period": self.period,
        }


def sample_grid(horizon: float, ts: float, substep: float) -> tuple[np.ndarray, int]:
    """The sample times t_k = k ts, k = 0..round(horizon/ts), and the RK4 substeps per sample.

    Raises:
        ConfigurationError: Times not positive, or not integer multiples (see
            :func:`~smnn_pin.checks.check_times`).
    """
    n_samples, n_sub = check_times(horizon, ts, substep)
    return np.arange(n_samples + 1) * ts, n_sub


# ---------------------------------------------------------- reference model
def _rk4_affine_step(wn: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """RK4 step of x' = A x + b u(t), x = (q_m, q_m'), as x+ = P x + g0 u0 + g1 u_half + g2 u1."""
    a = np.array([[0.0, 1.0], [-(wn**2), -2.0 * wn]])
    b = np.array([0.0, wn**2])

    def step(x: np.ndarray, u0: float, uh: float, u1: float) -> np.ndarray:
        k1 = a @ x + b * u0
        k2 = a @ (x + 0.5 * h * k1) + b * uh
        k3 = a @ (x + 0.5 * h * k2) + b * uh
        k4 = a @ (x + h * k3) + b * u1
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    zero = np.zeros(2)
    p = np.column_stack([step(np.array([1.0, 0.0]), 0, 0, 0), step(np.array([0.0, 1.0]), 0, 0, 0)])
    return p, step(zero, 1, 0, 0), step(zero, 0, 1, 0), step(zero, 0, 0, 1)


#: Samples per segment when a reference is sampled (:meth:`Reference.segments`).
SEGMENT_ROWS = 4096


def join_segments(segments: Sequence[RefTrajectory]) -> RefTrajectory:
    """One :class:`RefTrajectory` of consecutive segments."""
    if len(segments) == 1:
        return segments[0]
    cat = [np.concatenate([getattr(s, name) for s in segments]) for name in ("t", "qd", "qm", "dqm", "ddqm")]
    return RefTrajectory(*cat)


def _composed_steps(wn: float, substep: float, n_sub: int) -> tuple[np.ndarray, ...]:
    """n_sub RK4 steps composed: x_{k+1} = P^n x_k + sum_j P^(n-1-j) (g0 u_j + g1 u_j+1/2 + g2 u_j+1).

    Returns P^n (2, 2) and the weights of g0, g1, g2 per substep j, each (n_sub, 2).
    """
    p, g0, g1, g2 = _rk4_affine_step(wn, substep)
    powers = [np.eye(2)]
    for _ in range(n_sub):
        powers.append(p @ powers[-1])
    w0 = np.stack([powers[n_sub - 1 - j] @ g0 for j in range(n_sub)])
    w1 = np.stack([powers[n_sub - 1 - j] @ g1 for j in range(n_sub)])
    w2 = np.stack([powers[n_sub - 1 - j] @ g2 for j in range(n_sub)])
    return powers[n_sub], w0, w1, w2


def _prefix_scan(x: np.ndarray, pn: np.ndarray, steps: int) -> None:
    """x_{k+1} = P^n x_k + forcing_k (forcing in x[:, 1:]) for k < steps, in place.

    A parallel prefix (Hillis-Steele) scan over k: after the pass with stride d, x_k sums
    P^(n (k-j)) x_j(start) over the 2d last j. log2(steps) vectorised passes instead of
    ``steps`` small matrix products; the filter is stable (|eig P| < 1), so the other order
    of the sums moves the result only by rounding.
    """
    nv = x.shape[2]
    stride, pd = 1, pn
    d0, d1, tmp = np.empty((3, steps, nv))
    while stride <= steps:
        m = steps + 1 - stride
        x0, x1 = x[0, :m], x[1, :m]
        np.multiply(x0, pd[0, 0], out=d0[:m])
        d0[:m] += np.multiply(x1, pd[0, 1], out=tmp[:m])
        np.multiply(x0, pd[1, 0], out=d1[:m])
        d1[:m] += np.multiply(x1, pd[1, 1], out=tmp[:m])
        x[0, stride:] += d0[:m]
        x[1, stride:] += d1[:m]
        stride, pd = 2 * stride, pd @ pd


@dataclass(frozen=True)
class Reference:
    """A command passed through the paper's second-order reference model.

    Args:
        command: The command q_d(t).
        wn: Natural frequency of the critically damped filter in [rad/s]
            (**[assumed]** 10). ``None`` bypasses the filter: q_m = q_d and its
            derivatives are taken by finite differences of the command.
    """

    command: Command
    wn: float | None = 10.0

    def __post_init__(self) -> None:
        if self.wn is not None and not (np.isfinite(self.wn) and self.wn > 0):
            raise ConfigurationError(f"Reference-model wn must be > 0 [rad/s], got {self.wn}")

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.command.nv

    def trajectory(self, horizon: float, ts: float, substep: float) -> RefTrajectory:
        """Sample the reference at t_k = k ts, k = 0..round(horizon/ts).

        The samples are those of :meth:`segments`, joined: a run that reads the reference a
        segment at a time (a long run in bounded memory) sees the same numbers, bit for bit.

        Args:
            horizon: Final time in [s].
            ts: Controller period in [s].
            substep: RK4 step h in [s]; ts must be an integer multiple of it.

        Returns:
            The sampled reference.

        Raises:
            ConfigurationError: Times not positive, or not integer multiples.
        """
        return join_segments(list(self.segments(horizon, ts, substep)))

    def segments(
        self, horizon: float, ts: float, substep: float, rows: int = SEGMENT_ROWS
    ) -> Iterator[RefTrajectory]:
        """The samples of :meth:`trajectory`, ``rows`` samples at a time (the last one shorter).

        The reference model's state is carried from one segment to the next, so memory is
        bounded by a segment whatever the horizon.

        Raises:
            ConfigurationError: Times not positive, or not integer multiples.
        """
        n_samples, n_sub = check_times(horizon, ts, substep)
        starts = range(0, n_samples + 1, rows)
        if self.wn is None:
            for k0 in starts:
                yield self._unfiltered(k0, min(k0 + rows, n_samples + 1), n_samples, ts)
            return
        maps = _composed_steps(self.wn, substep, n_sub)
        x0 = None
        for k0 in starts:
            k1 = min(k0 + rows, n_samples + 1)
            seg, x0 = self._filtered(k0, k1, n_samples, ts, substep, n_sub, maps, x0)
            yield seg

    def _unfiltered(self, k0: int, k1: int, n_samples: int, ts: float) -> RefTrajectory:
        """Samples k0..k1-1 of q_m = q_d, with central differences (one-sided at the ends)."""
        lo, hi = max(k0 - 2, 0), min(k1 + 2, n_samples + 1)  # the neighbours np.gradient reads
        t = np.arange(lo, hi) * ts
        qd = self.command(t)
        dq = np.gradient(qd, ts, axis=0) if t.size > 1 else np.zeros_like(qd)
        ddq = np.gradient(dq, ts, axis=0) if t.size > 1 else np.zeros_like(qd)
        cut = slice(k0 - lo, k1 - lo)
        return RefTrajectory(t[cut].copy(), qd[cut].copy(), qd[cut].copy(), dq[cut].copy(), ddq[cut].copy())

    def _filtered(
        self,
        k0: int,
        k1: int,
        n_samples: int,
        ts: float,
        substep: float,
        n_sub: int,
        maps: tuple[np.ndarray, ...],
        x0: np.ndarray | None,
    ) -> tuple[RefTrajectory, np.ndarray]:
        """Samples k0..k1-1 of the filtered reference from the state at k0; and the state at k1."""
        pn, w0, w1, w2 = maps
        t = np.arange(k0, k1) * ts
        qd = self.command(t)
        nv = self.nv
        steps = min(k1, n_samples) - k0  # transitions k -> k + 1 computed here (to k1 at most)
        x = np.empty((2, steps + 1, nv))  # (q_m, q_m') at samples k0..k0 + steps
        if x0 is None:
            x[0, 0], x[1, 0] = qd[0], 0.0
        else:
            x[:, 0] = x0
        if steps:
            tk = t[:steps, None] + substep * np.arange(n_sub)[None, :]  # (steps, n_sub)
            u0 = self.command(tk.ravel()).reshape(steps, n_sub, nv)
            uh = self.command((tk + 0.5 * substep).ravel()).reshape(steps, n_sub, nv)
            u1 = self.command((tk + substep).ravel()).reshape(steps, n_sub, nv)
            for i in range(2):  # forcing_k = sum_j P^(n-1-j) (g0 u_j + g1 u_j+1/2 + g2 u_j+1)
                f = x[i, 1:]
                f[...] = 0.0
                for j in range(n_sub):
                    f += w0[j, i] * u0[:, j] + w1[j, i] * uh[:, j] + w2[j, i] * u1[:, j]
            _prefix_scan(x, pn, steps)
        m = k1 - k0
        qm, dqm = x[0, :m], x[1, :m]
        ddqm = self.wn**2 * (qd - qm) - 2.0 * self.wn * dqm  # type: ignore[operator]
        return RefTrajectory(t, qd, qm.copy(), dqm.copy(), ddqm), np.array(x[:, steps])

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form, for result files."""
        return {"command": self.command.to_dict(), "wn": self.wn}


class Sampled:
    """A reference on a run's sample grid t_k = k Ts, k = 0..N, the grid checked once.

    Args:
        reference: The reference.
        horizon: Final time [s].
        ts: Controller period Ts [s].
        substep: RK4 step h [s].
        keep: Sample the whole trajectory here, once, and keep it (an in-memory run and the
            torque-demand check read it); else only its first sample, and :meth:`segments`
            samples it again at each pass (a long run in bounded memory).

    Attributes:
        n: Index N of the last sample (horizon / Ts).
        times: The sample instants (N+1,) [s], read-only.
        trajectory: The whole trajectory when kept, else None.
        qm0: q_m(0) (nv,) in joint coordinates.

    Raises:
        ConfigurationError: Times not positive, or not integer multiples.
    """

    def __init__(self, reference: Reference, horizon: float, ts: float, substep: float, *, keep: bool):
        self.reference, self.horizon, self.ts, self.substep = reference, horizon, ts, substep
        # (the samples of Reference.trajectory: its segments, joined)
        segments = reference.segments(horizon, ts, substep, SEGMENT_ROWS if keep else 1)
        first = next(segments)
        self.qm0 = first.qm[0]
        self.trajectory = join_segments([first, *segments]) if keep else None
        if self.trajectory is not None:
            self.times = self.trajectory.t
        else:
            self.times = np.arange(check_times(horizon, ts, substep)[0] + 1) * ts
            self.times.setflags(write=False)
        self.n = self.times.size - 1

    def segments(self, rows: int = SEGMENT_ROWS) -> Iterator[RefTrajectory]:
        """The reference's samples, ``rows`` at a time (:meth:`Reference.segments`)."""
        return self.reference.segments(self.horizon, self.ts, self.substep, rows)


def paper_reference(kind: str = "sinusoid", nv: int = 2, wn: float = 10.0) -> Reference:
    """The paper's reference: 1 rad on each joint, period 2 s, through the wn filter."""
    return Reference(Command(kind, np.ones(nv), np.zeros(nv), period=2.0), wn=wn)
