r"""What the practical SMNN's rule reads of a real loop: its delay and torque rate limit (issue 30).

A real torque interface applies a sample's torque one cycle later (UR's RTDE at 500 Hz, Franka's FCI
at 1 kHz) and a Franka slews it at 1000 N m/s. The practical rule (:mod:`smnn_pin.controllers.practical`)
designs its layer gain $g$ for the ideal loop; these are the pieces it adds for a real one.

**The layer gain from the delay** (:func:`delay_gain`). Inside the layer each joint runs, in its
acceleration units, a velocity loop of gain $g$ behind the controller's velocity low-pass
($\omega_f = 2 \pi f_c$, 20 Hz in the preset) and a dead time $T$: half a sample of hold, half a
sample of differencing and the delay, $T = (d + 1) T_s$. Its phase lag at the crossover $g$ is
$\varphi(g, T) = \arctan(g / \omega_f) + g T$. The preset's $g_0 = 200$ 1/s was measured on the ideal
loop ($T_s$ = 1 ms, $d$ = 0): $\varphi(g_0, 1\,\text{ms}) = 1.21$ rad. With a delay the rule takes the
largest $g \le g_0$ whose loop at $k g$ lags no more than the ideal loop at $k g_0$,

$$
\arctan(k g / \omega_f) + k g (d + 1) T_s \le \arctan(k g_0 / \omega_f) + k g_0 \cdot 1\,\text{ms},
$$

with $k$ = :data:`INERTIA_MARGIN` = 1.5: a true inertia up to 1.5 times the nominal (the mass and
inertia errors of a real arm, +-20 %) multiplies $g$ by as much, and the loop must still hold. Measured
(UR5 and UR10, 500 Hz, one sample of delay, the encoder and 200 Hz velocity filter of issue 30):
$g$ = 100: 0.4 % chattering; 120: 0.5 %; 140: 12 %; 200: 17 % (the edge at 1.2-1.4 times the rule's
$g$ = 100). It gives $g$ = 100 1/s at 500 Hz with one sample (so $\lambda = g / 5 = 20$), 143.7 at 1 kHz
with one sample ($\lambda$ = 28.7), 79 at 500 Hz with two. Without a delay the rule is today's ($g_0$,
bit for bit).

**The layer gain from the rate limit** (:func:`rate_gain`). A rate limit $r_j$ takes
$L_j / r_j$ to slew joint $j$'s torque through its whole range; the loop's time constant is
$1 / g$. The rule keeps $g \le$ :data:`RATE_LOOPS` $\min_j r_j / L_j$: the slowest joint slews its
range within 12 time constants. Measured (UR5 on Franka's 1 kHz, one sample of delay, 1000 N m/s,
$L$ = 150 N m, so $r / L = 6.7$ 1/s): $g$ = 80 and 100 track to 7e-4 and 4e-4 rad, 144 (the delay
rule's) loses the arm (2 rad); panda ($r / L = 11.5$ 1/s) holds at 144. UR5 gets $g$ = 80, panda
138.

**Held start** (:func:`held_start_integral`). Before the first command arrives the interface holds the
arm with the nominal gravity torque $G(q_0)$ (:mod:`smnn_pin.loop.actuation`); the SMNN, which has no
gravity model, would command $U = W Q \approx 0$ and the actuators would need tens of milliseconds of
slewing (a Franka, 1000 N m/s) to carry the arm again: Panda on FCI lost the arm (0.92 rad). The rule
starts the integral of $e$ where the law's first torque is $G(q_0)$, the back-calculation the
saturation fallback's bumpless hand-back uses.

**Rate-aware** (:func:`slew`). With a rate limit the controller slews its own command at the limit, so
it knows what the arm gets, and a slewed sample freezes its laws as a scaled one does.
"""

from __future__ import annotations

import math

import numpy as np

#: The inertia over-estimate the delayed loop must tolerate (the rule's margin).
INERTIA_MARGIN = 1.5
#: The period of the ideal loop the preset's layer gain was measured on [s].
IDEAL_TS = 1e-3
#: The velocity low-pass the delay rule assumes when the preset's is switched off [Hz].
RULE_CUTOFF = 20.0
#: A joint's whole torque range must slew within this many loop time constants 1/g (rate rule).
RATE_LOOPS = 12.0


def delay_gain(g0: float, ts: float, delay: int, cutoff_hz: float, margin: float = INERTIA_MARGIN) -> float:
    """The rule's layer gain [1/s] for a loop of period ``ts`` [s] and ``delay`` samples (module docstring).

    Args:
        g0: The ideal loop's gain [1/s].
        ts: The controller period [s].
        delay: Samples between a command and its action.
        cutoff_hz: The controller's velocity low-pass [Hz].
        margin: The inertia over-estimate k the loop must tolerate.
    """
    if delay == 0:
        return float(g0)
    wf = 2.0 * math.pi * cutoff_hz

    def lag(g: float, dead: float) -> float:
        return math.atan(margin * g / wf) + margin * g * dead

    budget = lag(g0, IDEAL_TS)
    dead = (delay + 1) * ts
    lo, hi = 0.0, float(g0)
    if lag(hi, dead) <= budget:
        return hi
    for _ in range(60):  # bisection: the lag grows with g
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lag(mid, dead) <= budget else (lo, mid)
    return lo


def rate_gain(rate: np.ndarray, limit: np.ndarray, loops: float = RATE_LOOPS) -> float:
    """The largest layer gain [1/s] a torque rate limit allows: ``loops`` min_j rate_j / limit_j.

    Args:
        rate: The rate limit per joint (nv,) [N m/s].
        limit: The torque limit per joint (nv,) [N m]; a joint without one (inf) does not bind.
        loops: Loop time constants within which a joint's whole range must slew.
    """
    ratio = np.asarray(rate, dtype=float) / np.asarray(limit, dtype=float)
    finite = ratio[np.isfinite(ratio) & (ratio > 0)]
    return float(loops * finite.min()) if finite.size else math.inf


def back_integral(
    u_target: np.ndarray,
    y: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
    gain: np.ndarray,
    bound: np.ndarray,
    kd: np.ndarray,
    kp: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    r"""The integral of $e$ (B, n) that makes the layer law give ``u_target``, and its $S^*$.

    $S^* = \operatorname{clip}((U^* - W Q) / g, \pm \text{bound} / g)$ within each joint's layer and
    $\int e = (S^* - \dot e - 2 \lambda e) / \lambda^2$.
    """
    s_star = np.clip((u_target - y) / gain, -bound / gain, bound / gain)
    return (s_star - de - kd * e) / kp, s_star


def held_start_integral(
    mbar: np.ndarray, hold: np.ndarray, **law: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r"""The integral of $e$ at the first sample: the law's torque $\bar M U$ is then ``hold`` (B, n).

    Args:
        mbar: $\bar M(q_0)$ (B, n, n).
        hold: The torque that acted before the first command, $G(q_0)$ (B, n).
        **law: The other arguments of :func:`back_integral` (``y``, ``e``, ``de``, ``gain``, ``bound``,
            ``kd``, ``kp``).
    """
    u_target = np.linalg.solve(mbar, hold[..., None])[..., 0]
    return back_integral(u_target, **law)


def slew(tau: np.ndarray, last: np.ndarray | None, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``tau`` (B, n) slewed from ``last`` by at most ``step`` (B, n); which members were slewed (B,)."""
    if last is None:
        return tau, np.zeros(len(tau), dtype=bool)
    change = tau - last
    over = np.abs(change) > step
    if not over.any():
        return tau, np.zeros(len(tau), dtype=bool)
    return last + np.clip(change, -step, step), over.any(axis=1)


def slew_frozen(
    tau: np.ndarray, last: np.ndarray | None, step: np.ndarray, frozen: np.ndarray, anti_windup: np.ndarray
) -> np.ndarray:
    """:func:`slew`'s torque; the slewed members' laws frozen: ``frozen |= anti_windup & slewed`` in place."""
    tau, slewed = slew(tau, last, step)
    np.logical_or(frozen, anti_windup & slewed, out=frozen)
    return tau
