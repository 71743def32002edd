r"""A practical SMNN: the paper's law with the options a real arm needs (each off by default).

:class:`PracticalSMNN` is :class:`~smnn_pin.controllers.smnn.SMNN` plus:

* **Boundary layer** instead of $\operatorname{sgn}(S)$ (``boundary``):

    - ``"sign"``: $U_s = \varepsilon \operatorname{sgn}(S)$, the paper's Eq. 21 (default);
    - ``"fixed"``: $U_s = \varepsilon \operatorname{sat}(S / \phi)$ with a fixed width ``phi`` [rad/s];
    - ``"adaptive"``: $U_s = \operatorname{clip}(g S, -\varepsilon, \varepsilon)$, i.e.
      $\varepsilon \operatorname{sat}(S / \phi)$ with the width $\phi = \varepsilon / g$ tracking
      $\varepsilon$ (``gain`` $g$ [1/s]): a linear gain $g$ on $S$ inside the layer, the paper's
      bounded relay outside.

* **$\varepsilon$ law** (``eps_law``, ``sigma``, ``eps_max``, ``eps0``):

    - ``"paper"``: $\dot \varepsilon = \eta_5 \left\lVert S \right\rVert_1$ (Eq. 22, default);
    - ``"deadzone"``: no growth while $S$ is inside the layer (needs a boundary layer),

        $$
        \dot \varepsilon = \eta_5 \left\lVert S - \phi \operatorname{sat}(S / \phi) \right\rVert_1
        = \eta_5 \sum_i \max\left(\left\lvert S_i \right\rvert - \phi, 0\right);
        $$

    - $\sigma$-leakage, added to either: $\dot \varepsilon = (\text{law}) - \sigma \varepsilon$
      (``sigma`` $\ge 0$, default 0);
    - projection onto $[0, \varepsilon_{max}]$ after each step (``eps_max``, default None = no
      upper bound; $\varepsilon$ never goes below 0), started at ``eps0``. A per-joint
      ``eps_max`` (nv,) also caps each joint: joint $j$'s robust term is bounded by
      $\min(\varepsilon, \varepsilon_{max,j})$, its layer ends at
      $\min(\varepsilon, \varepsilon_{max,j}) / g$, and $\varepsilon$ is projected onto
      $[0, \max_j \varepsilon_{max,j}]$.

* **Torque saturation the controller knows about** (``torque_limit``): when any
  joint of $\tau$ would exceed its limit, the whole vector is scaled by one factor
  $c = \min_j \mathrm{limit}_j / \left\lvert \tau_j \right\rvert < 1$ (so its direction, which the coupled arm
  needs, is kept; per-joint clipping would push the other joints the wrong
  way). With ``anti_windup`` (default on) a sample whose torque was scaled
  does not integrate $e$ into $S$ nor advance the adaptation laws ($W, V, m, s, \varepsilon$)
  over the following period. The factor is logged as ``scale``.

* **Saturation fallback** (``fallback_s`` [rad/s], needs ``torque_limit``): a
  supervisor between the SMNN and the nominal computed-torque law (Eq. 34, same $\lambda$,
  clipped per joint at the limit). The fallback takes over when the SMNN's sliding
  mode is lost under saturation (its torque scaled and $\max_j \left\lvert S_j \right\rvert$ >
  ``fallback_s``; with one threshold per joint, (nv,), $\max_j \left\lvert S_j \right\rvert /
  s_{fb,j} > 1$, and so on), or when the demand exceeds the limit (the fallback's own torque does) while
  $\max_j \left\lvert S_j \right\rvert$ > ``fallback_s`` / 4, once either has held for ``FALLBACK_ENTER`` =
  0.3 s (shorter saturations, such as a triangle's corners, the SMNN rides out as
  before; at 0.1 s the fallback took the corners and cost the triangle runs their
  accuracy). While it drives, the integral of $e$, the network and $\varepsilon$ are frozen. It
  hands back once its torque is within the limit and either $\max_j \left\lvert S_j \right\rvert$ <
  ``fallback_s`` / 4 or its torque has stayed within the limit for ``FALLBACK_HOLD``
  = 0.5 s. Why (measurements in docs/against-the-field.md): under
  a limit the arm cannot meet, the relay switches on $S = \dot e + 2 \lambda e + \lambda^2 \int e$,
  i.e. along $\dot e = -2 \lambda e$, too steep for the deceleration the limit leaves, so it
  brakes too late and each swing overshoots more; freezing (anti-windup) alone does
  not help, nothing then adapts and the torque stays scaled. Computed torque's
  switching line $\dot e = -\lambda e / 2$ is gentler. Logged as ``fallback`` (1 on the samples
  the fallback drove). Default None: no fallback.

* **Velocity low-pass in the controller** (``velocity_cutoff`` [Hz]): the
  measured velocity goes through :class:`~smnn_pin.sensors.LowPass` before $S$
  is formed (default None: no filter).

With every option at its default the controller computes exactly the literal
law (tests check it bit-for-bit). The named preset ``practical``
(:data:`PRESETS`, registry name ``smnn:practical``, CLI ``--preset practical``)
switches on the combination documented in the README's "Practical SMNN", with the
numbers that differ between arms made by one rule (:func:`practical_rule`).

**The preset's rule.** With the torque map $\tau = \bar M(q) U$ and $U = W Q + U_s$, a
joint inside the layer is, in its own acceleration units, the same loop on every arm:
with the exact inertia, $\dot e$ filtered and sampled, $\ddot e = -g S + \dots$, i.e.
$s^3 + g s^2 + 2 \lambda g s + \lambda^2 g = 0$ plus the network. So the numbers that set
the dynamics ($g$, $\lambda$, $\eta$) are the same on every joint of every arm; what
differs is what a joint's torque limit allows, in those units. The rule works from the
nominal inertia at home $\bar M = \bar M(q_{home})$ and the limits $L$ the controller
knows (``torque_limit``; a joint without one counts as $L_k = 0$ in the sum of 4):

1. $g = 200$ 1/s (``gain``, :data:`RULE_GAIN`): the $S$ loop's bandwidth, $g T_s = 0.2$ at
   $T_s$ = 1 ms, under the 20 Hz velocity filter ($\omega_f$ = 126 1/s). Measured on the
   zoo: $g = 300$ made UR10 Case 1 chaotic (robustness 56 %), $g = 150$ was 2-3 times
   less accurate.
2. $\lambda = \min(g / 5, 0.06 / T_s)$ on every joint (:data:`RULE_LAM_PER_GAIN`,
   :data:`RULE_LAM_TS`): 40 1/s at 1 ms, where the double zero of $S$ at $-\lambda$ stays a
   fifth of the bandwidth ($\lambda$ = 25 was 3-5 times less accurate on UR10 and xarm7,
   Case 2, where friction dominates the light wrists); 12 1/s at 5 ms, where 40 let the
   encoder's steps and the velocity noise through ($\lambda e$ and $\lambda^2 \int e$): 4 times
   CT's error on the paper's arm. Not per joint: the joints differ in what their limits
   allow, which 4 and 5 take. $T_s$ is the scenario's (option ``ts``).
3. $\eta = (45, 0, 0, 0, 48)$ (:data:`RULE_ETA`): the output layer $W$ learns at the
   paper's rate (Eq. 17), the hidden layer ($V$, $m$, $s$; Eqs. 18-20) keeps its random
   initialisation. Their laws are driven by $W^T S$: on an arm whose joints need
   $10^3$-$10^5$ rad/s$^2$ (a light wrist against friction or its payload) $W$ is large,
   and with $\eta_2, \eta_3, \eta_4$ even at $10^{-4}$ of the paper's the RMS error after
   2 s moved by 8 % (UR10 Case 2) when the payload mass moved by $10^{-9}$; frozen, by
   $2 \cdot 10^{-11}$, at the same accuracy (0.026 rad there, 0.034 with them). With fixed
   centres the network is linear in $W$, the classical RBF adaptive law.
4. Each joint's robust bound (``eps_max`` per joint, :func:`robust_bounds`):
   $\varepsilon_{max,j} = \sum_k \lvert (\bar M^{-1})_{jk} \rvert L_k$, the largest
   acceleration of joint $j$ that torques within the limits give at home. Beyond it the
   torque limit binds anyway (whole-vector scaling), so within the limits the relay never
   acts and $U_s$ is the linear $g S$. This is what removes the chaos: the old preset's
   bound, 300 rad/s$^2$ on every arm, was $10^{-3}$-$10^{-1}$ of what a light wrist
   needs; $\varepsilon$ sat at it and the wrist ran on a sampled relay, where a
   $10^{-12}$ change of the payload moved the error after 2 s by up to 430 % (so101
   Case 2). $\varepsilon(0) = \max_j \varepsilon_{max,j} / 2$ and $\sigma = 0$: a leak
   pulls $\varepsilon$ back to where $S$ sits on the layer's edge, the relay again.
5. The fallback (``fallback_s`` per joint): $s_{fb,j} = 4 L_j / (g \bar M_{jj})$
   (:data:`RULE_FALLBACK_SHARE`): it takes over when computed torque's demand exceeds the
   limit while some $\lvert S_j \rvert$ is past $L_j / (g \bar M_{jj})$, where joint $j$'s own
   layer term $g S_j \bar M_{jj}$ reaches its limit, or when the torque is scaled and
   $\lvert S_j \rvert$ is four times that. (At once past $L_j / (g \bar M_{jj})$, it took a
   triangle's corners: 0.026 rad instead of 0.015.) Its computed torque runs at
   ``fallback_lam`` = 12 1/s (:data:`RULE_FALLBACK_LAM`, ``ct``'s own): with the SMNN's
   $\lambda = 40$ its switching line $\dot e = -\lambda e / 2$ is too steep for what the
   limit leaves (paper's arm at 250 N m, 4 kg: 1.38 rad on joint 2 against CT's 1.11).
   While it drives, the integral of $e$ tracks its torque (``bumpless``): handed back
   an integral frozen when the sliding mode was lost, $\lambda^2 \int e$ with
   $\lambda^2 = 1600$ commanded the limit again, and the two took turns for 4 s.

The torque limit itself is the nominal model's effort limits unless the scenario gives
one (:func:`smnn_pin.scenario.build`). Measured on the zoo at the URDF's limits,
docs/against-the-field.md.
"""

from __future__ import annotations

from typing import Any, Collection

import numpy as np

from ..checks import effort_limits, known_limit, positive_joint_vector
from ..dynamics import matvec
from ..exceptions import ConfigurationError
from ..references import RefSample
from ..robot import Robot
from ..sensors import LowPass
from .computed_torque import computed_torque
from .gains import Gain
from .smnn import SMNN

BOUNDARIES = ("sign", "fixed", "adaptive")
#: Once the fallback's torque has stayed within the limit this long [s], the SMNN gets the arm back.
FALLBACK_HOLD = 0.5
#: The fallback takes over only once its condition has held this long [s] (a triangle's corner is shorter).
FALLBACK_ENTER = 0.3
EPS_LAWS = ("paper", "deadzone")

#: The rule's layer gain g [1/s] (module docstring, "The preset's rule", 1).
RULE_GAIN = 200.0
#: lam = min(RULE_LAM_PER_GAIN g, RULE_LAM_TS / Ts) on every joint (2).
RULE_LAM_PER_GAIN = 0.2
#: lam Ts at most this (2): 40 1/s at Ts = 1 ms is g / 5, 12 1/s at 5 ms.
RULE_LAM_TS = 0.06
#: The fallback's threshold is this many times the S at which a joint's layer term reaches its limit (5).
RULE_FALLBACK_SHARE = 4.0
#: The controller period the rule designs for when none is given [s] (a scenario gives its own).
RULE_TS = 1e-3
#: eta1..eta5: the output layer at the paper's rate, the hidden layer frozen (3).
RULE_ETA = (45.0, 0.0, 0.0, 0.0, 48.0)
#: eps(0) as a share of the largest joint bound (4).
RULE_EPS0_SHARE = 0.5
#: The fallback's computed-torque bandwidth [1/s] (5): computed torque's default.
RULE_FALLBACK_LAM = 12.0
#: What ``rule_factors`` may scale (``smnn:practical``'s search space): factors on the rule's
#: lam, eta1, eta5, eps_max (every joint), the layer gain g and fallback_s (every joint), and
#: eps(0) as a share of the largest eps_max (default RULE_EPS0_SHARE).
RULE_FACTOR_KEYS = ("lam", "eta1", "eta5", "eps_max", "eps0_ratio", "gain", "fallback_s")

#: Named option sets. ``practical``: boundary layer of width eps / g with g = 200 1/s,
#: dead-zone eps law, whole-vector torque scaling at the nominal model's effort limits with
#: anti-windup, velocity through a 20 Hz low-pass; :func:`practical_rule` adds lam, eta, the
#: joints' bounds (eps_max, eps0) and the computed-torque fallback (fallback_s, fallback_lam).
PRESETS: dict[str, dict[str, Any]] = {
    "practical": {
        "boundary": "adaptive",
        "gain": RULE_GAIN,
        "eps_law": "deadzone",
        "torque_limit": "urdf",
        "anti_windup": True,
        "velocity_cutoff": 20.0,
    },
}


def robust_bounds(inertia: np.ndarray, limit: np.ndarray) -> np.ndarray:
    r"""Each joint's robust bound (nv,): $\sum_k \lvert (\bar M^{-1})_{jk} \rvert L_k$ [rad/s^2] (rule, 4).

    Args:
        inertia: $\bar M(q_{home})$ (nv, nv).
        limit: $L$ (nv,) [N m]; inf (a joint without a limit) counts as 0.
    """
    finite = np.where(np.isfinite(limit), limit, 0.0)
    bound = np.abs(np.linalg.inv(inertia)) @ finite
    return np.where(bound > 0, bound, bound.max())


def practical_rule(
    robot: Robot, torque_limit: Any = "urdf", gain: float = RULE_GAIN, ts: float = RULE_TS
) -> dict[str, Any]:
    r"""The ``practical`` preset's arm-dependent options, from the nominal model (module docstring, the rule).

    Args:
        robot: The nominal robot (its inertia at ``q_home`` and its effort limits).
        torque_limit: The limit the controller knows (as its option); None: the rule's
            bounds use the URDF's effort limits and there is no fallback.
        gain: The layer gain $g$ [1/s].
        ts: The controller period $T_s$ [s] it will run at.

    Returns:
        ``lam``, ``eta``, ``eps_max`` (per joint), ``eps0`` and, with a limit,
        ``fallback_s`` (per joint) and ``fallback_lam``.

    Raises:
        ConfigurationError: A bad limit, or no usable effort limits in the URDF.
    """
    g = _positive(gain, "gain", "1/s")
    period = _positive(ts, "ts", "s")
    limit = known_limit(robot, torque_limit)
    budget = effort_limits(robot.effort_limit, robot.name) if limit is None else limit
    inertia = robot.mass_matrix(robot.q_home)
    bounds = robust_bounds(inertia, budget)
    rule: dict[str, Any] = {
        "lam": min(RULE_LAM_PER_GAIN * g, RULE_LAM_TS / period),
        "eta": list(RULE_ETA),
        "eps_max": bounds.tolist(),
        "eps0": RULE_EPS0_SHARE * float(bounds.max()),
    }
    if limit is not None:
        threshold = RULE_FALLBACK_SHARE * limit / (g * np.diag(inertia))
        finite = np.isfinite(threshold)
        rule["fallback_s"] = np.where(finite, threshold, threshold[finite].max()).tolist()
        rule["fallback_lam"] = RULE_FALLBACK_LAM
        rule["bumpless"] = True
    return rule


def _per_joint(value: Any, nv: int, name: str, unit: str) -> float | np.ndarray:
    """A number > 0, or one per joint ((nv,), each > 0)."""
    if np.ndim(value) == 0:
        return _positive(value, name, unit)
    return positive_joint_vector(value, nv, f"{name} [{unit}]")


def _plain(value: float | np.ndarray | None) -> float | list[float] | None:
    """An option that is None, one number or one per joint, as plain data."""
    return value if value is None or isinstance(value, float) else np.asarray(value).tolist()


def _member_row(value: float | np.ndarray) -> np.ndarray:
    """A member array of a per-member number (1,) or per-joint numbers (1, nv)."""
    return np.array([value], dtype=float)


def _positive(value: Any, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigurationError(f"{name} must be a number > 0 [{unit}], got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ConfigurationError(f"{name} must be finite and > 0 [{unit}], got {value}")
    return float(value)


class PracticalSMNN(SMNN):
    r"""The SMNN law with boundary layer, eps-law options, known torque limit and velocity filter.

    Args:
        robot: Nominal robot.
        boundary: ``"sign"`` (paper), ``"fixed"`` (width ``phi``) or ``"adaptive"``
            ($\phi = \varepsilon / g$, $g$ = ``gain``).
        phi: Fixed boundary-layer width > 0 in [rad/s] (``boundary="fixed"`` only).
        gain: $g > 0$ in [1/s] of the adaptive layer (``boundary="adaptive"`` only).
        eps_law: ``"paper"`` (Eq. 22) or ``"deadzone"`` (needs a boundary layer).
        sigma: Leakage $\sigma \ge 0$ in [1/s] ($\dot \varepsilon$ gains $-\sigma \varepsilon$).
        eps_max: Upper projection bound $\varepsilon_{max}$ > ``eps0`` [rad/s^2], or one per joint
            (nv,) (each joint's cap), or None.
        torque_limit: None, ``"urdf"`` (the nominal model's effort limits; a joint without
            one is not limited) or a scalar / (nv,) limit > 0 in [N m] for whole-vector scaling.
            A scenario passes its own ``torque_limit`` (the plant's) unless the controller's
            options set one (:func:`smnn_pin.scenario.build`).
        anti_windup: Freeze the integral of e and the adaptation laws after a scaled sample.
        velocity_cutoff: Cutoff > 0 [Hz] of a low-pass on the measured velocity, or None.
        fallback_s: $\max_j \left\lvert S_j \right\rvert$ > 0 [rad/s] above which a scaled sample hands
            over to the computed-torque fallback (needs ``torque_limit``), or one per joint (nv,),
            or None.
        fallback_lam: The fallback's bandwidth $\lambda$ > 0 [1/s], scalar or (nv,) (needs
            ``fallback_s``); default: the SMNN's ``lam``.
        **smnn_options: The options of :class:`~smnn_pin.controllers.smnn.SMNN`
            (``lam``, ``eta``, ``hidden``, ``seed``, ``torque_map``, ``eps0``, ``s_min``).

    Raises:
        ConfigurationError: Unknown option value (lists the valid ones), a bad sign
            or range, an option that does not apply to the chosen boundary.
        ShapeError: A torque limit of the wrong shape.
    """

    name = "smnn:custom"
    eta_may_be_zero = True  # eta2 = eta3 = eta4 = 0 keeps the hidden layer as initialised
    member_arrays = (
        *SMNN.member_arrays,
        "_phi",
        "_gain",
        "_sigma",
        "_eps_max",
        "_eps_cap",
        "_limit",
        "_aw",
        "_bumpless",
        "_lp_omega",
        "_fb_s",
        "_fb_kd",
        "_fb_kp",
    )
    state_arrays = (
        *SMNN.state_arrays,
        "_scale",
        "_frozen",
        "frozen_samples",
        "_lp_y",
        "_in_fb",
        "_since",
        "_held",
    )
    #: What the anti-windup freezes: the integral and every adapted estimate.
    frozen_state = ("W", "V", "m", "s", "int_e", "eps", "s_clamped_total", "_n_clamped")

    def __init__(
        self,
        robot: Robot,
        *,
        boundary: str = "sign",
        phi: float | None = None,
        gain: float | None = None,
        eps_law: str = "paper",
        sigma: float = 0.0,
        eps_max: Any = None,
        torque_limit: Any = None,
        anti_windup: bool = True,
        bumpless: bool = False,
        velocity_cutoff: float | None = None,
        fallback_s: Any = None,
        fallback_lam: Any = None,
        **smnn_options: Any,
    ):
        if boundary not in BOUNDARIES:
            raise ConfigurationError(f'Unknown boundary "{boundary}"; valid boundaries: {list(BOUNDARIES)}')
        if boundary == "fixed":
            if phi is None or gain is not None:
                raise ConfigurationError(
                    f'boundary "fixed" needs phi and no gain, got phi={phi}, gain={gain}'
                )
            phi = _positive(phi, "phi", "rad/s")
        elif boundary == "adaptive":
            if gain is None or phi is not None:
                raise ConfigurationError(
                    f'boundary "adaptive" needs gain and no phi, got phi={phi}, gain={gain}'
                )
            gain = _positive(gain, "gain", "1/s")
        elif phi is not None or gain is not None:
            raise ConfigurationError(
                f'boundary "sign" takes neither phi nor gain, got phi={phi}, gain={gain}'
            )
        if eps_law not in EPS_LAWS:
            raise ConfigurationError(f'Unknown eps law "{eps_law}"; valid eps laws: {list(EPS_LAWS)}')
        if eps_law == "deadzone" and boundary == "sign":
            raise ConfigurationError(
                'eps law "deadzone" needs a boundary layer (boundary "fixed" or "adaptive"), got "sign"'
            )
        if isinstance(sigma, bool) or not (np.isfinite(sigma) and sigma >= 0):
            raise ConfigurationError(f"sigma must be finite and >= 0 [1/s], got {sigma!r}")
        if not isinstance(anti_windup, bool):
            raise ConfigurationError(f"anti_windup must be True or False, got {anti_windup!r}")
        self.boundary = boundary
        self.phi = phi
        self.gain = gain
        self.eps_law = eps_law
        self.sigma = float(sigma)
        self.eps_max = None if eps_max is None else _per_joint(eps_max, robot.nv, "eps_max", "rad/s^2")
        self.anti_windup = anti_windup
        if not isinstance(bumpless, bool):
            raise ConfigurationError(f"bumpless must be True or False, got {bumpless!r}")
        if bumpless and (boundary != "adaptive" or fallback_s is None):
            raise ConfigurationError('bumpless needs boundary "adaptive" and a fallback (fallback_s)')
        self.bumpless = bumpless
        self.velocity_cutoff = (
            None if velocity_cutoff is None else _positive(velocity_cutoff, "velocity_cutoff", "Hz")
        )
        self._lp_omega = None if self.velocity_cutoff is None else LowPass(self.velocity_cutoff).omega
        limit = known_limit(robot, torque_limit)
        self._limit: np.ndarray | None = None if limit is None else limit[None]
        self._sigma = np.array([self.sigma])  # before SMNN's __init__, whose reset() reads it
        super().__init__(robot, **smnn_options)
        self.fallback_s = (
            None if fallback_s is None else _per_joint(fallback_s, robot.nv, "fallback_s", "rad/s")
        )
        if self.fallback_s is not None and self._limit is None:
            raise ConfigurationError("fallback_s needs a torque_limit (the fallback is for saturation)")
        # NaN: off; (1,) for one threshold, (1, nv) for one per joint
        self._fb_s = _member_row(np.nan if self.fallback_s is None else self.fallback_s)
        if fallback_lam is not None and self.fallback_s is None:
            raise ConfigurationError("fallback_lam needs fallback_s (it is the fallback's bandwidth)")
        self.fallback_lam = self.lam
        if fallback_lam is not None:
            self.fallback_lam = positive_joint_vector(fallback_lam, robot.nv, "fallback_lam")
        self._fb_kd = 2.0 * self.fallback_lam[None]  # the fallback's computed torque (Eq. 34)
        self._fb_kp = self.fallback_lam[None] ** 2
        top = None if self.eps_max is None else float(np.max(self.eps_max))
        if top is not None and self.eps0 >= top:
            raise ConfigurationError(f"eps0 = {self.eps0} must be < eps_max = {self.eps_max}")
        # per-member numbers (an absent option is a neutral value: sigma 0, eps_max inf)
        self._phi = np.array([np.nan if phi is None else phi])
        self._gain = np.array([np.nan if gain is None else gain])
        self._eps_max = np.array([np.inf if top is None else top])  # eps's projection bound
        # joint j's robust term is bounded by min(eps, eps_max_j) (only when eps_max is per joint)
        self._eps_cap = self.eps_max[None] if isinstance(self.eps_max, np.ndarray) else None
        self._aw = np.array([anti_windup])
        self._bumpless = np.array([bumpless])

    def stack_key(self) -> tuple[Any, ...]:
        """SMNN's key plus which options are on (their values may differ between members)."""
        return (
            *super().stack_key(),
            self.boundary,
            self.eps_law,
            self._limit is None,
            self.velocity_cutoff is None,
            self.fallback_s is None,
            self._eps_cap is None,
            self._fb_s.ndim,
        )

    def reset(self) -> None:
        """As :meth:`SMNN.reset`, plus: not saturated, filter at rest."""
        super().reset()
        self._scale = np.ones(self.size)
        self._frozen = np.zeros(self.size, dtype=bool)
        self.frozen_samples = np.zeros(self.size, dtype=int)
        self._lp_y: np.ndarray | None = None
        self._in_fb = np.zeros(self.size, dtype=bool)  # the fallback drives
        self._since = np.zeros(self.size)  # last sample the fallback's torque exceeded the limit [s]
        self._held = np.zeros(self.size)  # last sample the SMNN held its sliding mode [s]
        self._leaky = bool(np.any(self._sigma > 0))  # some member's eps law leaks

    # ------------------------------------------------------------------ law
    def layer_width(self) -> np.ndarray:
        r"""Boundary-layer width $\phi$ [rad/s] now, (B,) (0 for the sign law; before any joint's cap)."""
        if self.boundary == "fixed":
            return self._phi
        if self.boundary == "adaptive":
            return self.eps / self._gain
        return np.zeros(self.size)

    def joint_bound(self) -> np.ndarray:
        r"""Each joint's robust bound now: $\varepsilon$ (B, 1).

        With a per-joint ``eps_max``: $\min(\varepsilon, \varepsilon_{max,j})$ (B, n).
        """
        eps = self.eps[:, None]
        return eps if self._eps_cap is None else np.minimum(eps, self._eps_cap)

    def robust_term(self, s_vec: np.ndarray) -> np.ndarray:
        r"""$U_s$ (B, n) of the boundary law (see the module docstring).

        $\varepsilon \operatorname{sgn}(S)$, $\varepsilon \operatorname{sat}(S / \phi)$ or
        $\operatorname{clip}(g S, -\varepsilon, \varepsilon)$.
        """
        if self.boundary == "sign":
            if self._eps_cap is None:
                return super().robust_term(s_vec)
            return self.joint_bound() * np.sign(s_vec)
        eps = self.joint_bound()
        if self.boundary == "fixed":
            return eps * np.clip(s_vec / self._phi[:, None], -1.0, 1.0)
        return np.minimum(np.maximum(self._gain[:, None] * s_vec, -eps), eps)  # np.clip's values, faster

    def eps_rate(self, s_vec: np.ndarray) -> np.ndarray:
        r"""The bound's rate $\dot \varepsilon$ (B,) of the $\varepsilon$ law (see the module docstring).

        $\eta_5 \left\lVert S \right\rVert_1$ or
        $\eta_5 \left\lVert S - \phi \operatorname{sat}(S / \phi) \right\rVert_1$, minus $\sigma \varepsilon$.
        """
        if self.eps_law == "paper":
            rate = super().eps_rate(s_vec)
        else:
            width = self.layer_width()[:, None]
            if self._eps_cap is not None and self.boundary == "adaptive":
                width = self.joint_bound() / self._gain[:, None]  # each joint's layer ends at its cap
            rate = self._eta[:, 4] * np.maximum(np.abs(s_vec) - width, 0.0).sum(axis=1)
        if self._leaky:
            rate = np.where(self._sigma > 0, rate - self._sigma * self.eps, rate)
        return rate

    def scale_torque(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Whole-vector scaling to the known limit: $(c \tau, c)$, (B,).

        $$
        c = \min\left(1, \min_j \mathrm{limit}_j / \left\lvert \tau_j \right\rvert\right)
        $$
        """
        scale = np.ones(len(tau))
        if self._limit is None:
            return tau, scale
        ratio = (np.abs(tau) / self._limit).max(axis=1)
        over = ratio > 1.0
        if not over.any():
            return tau, scale
        tau = tau.copy()
        tau[over] = tau[over] / ratio[over, None]
        scale[over] = 1.0 / ratio[over]
        return tau, scale

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """Torques at sample t (filter, law, scaling); first advance the integrals and laws unless frozen."""
        dt = self._step_time(t)
        if self._lp_omega is not None:
            self._lp_y = LowPass.step(self._lp_y, v, self._lp_omega, dt)
            v = self._lp_y.copy()
        e, de = self.tracking_error(q, v, ref)
        if dt > 0:
            frozen = self._frozen
            if not frozen.any():
                self._advance(dt)
            elif not frozen.all():  # advance the others, keep the frozen members' state as it was
                kept = {name: getattr(self, name)[frozen].copy() for name in self.frozen_state}
                self._advance(dt)
                for name, rows in kept.items():
                    getattr(self, name)[frozen] = rows
            self.frozen_samples = self.frozen_samples + frozen
        tau, self._scale = self.scale_torque(self.torque(q, self._law(e, de)))
        self._frozen = self._aw & (self._scale < 1.0)
        if self.fallback_s is not None:
            tau = self.saturation_fallback(t, q, v, ref, e, de, tau)
        return tau

    def saturation_fallback(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        ref: RefSample,
        e: np.ndarray,
        de: np.ndarray,
        tau: np.ndarray,
    ) -> np.ndarray:
        """The torques (B, nv) after the fallback's switch (module docstring); freezes the laws it drives."""
        assert self._limit is not None
        tau_ct = computed_torque(self.dynamics, q, v, e, de, ref.ddqm, self._fb_kd, self._fb_kp)
        limit = self._limit  # a member array: (B, nv), the shape of tau
        ct_saturated = (np.abs(tau_ct) > limit).any(axis=1)
        if not (ct_saturated.any() or self._in_fb.any() or (self._scale < 1.0).any()):
            # nothing can trigger and nobody is in the fallback: every member holds its sliding
            # mode (what the general rules below give in this case, in fewer operations)
            self._held = np.full(len(tau), t)
            return tau
        fb_s = self._fb_s
        if fb_s.ndim == 2:  # per joint: max_j |S_j| / fallback_s_j against 1
            s_max = (np.abs(self._last_s) / fb_s).max(axis=1)
            fb_s = np.ones(len(s_max))
        else:
            s_max = np.abs(self._last_s).max(axis=1)
        self._since = np.where(ct_saturated, t, self._since)
        off = ~self._in_fb
        trigger = ((self._scale < 1.0) & (s_max > fb_s)) | (ct_saturated & (s_max > 0.25 * fb_s))
        self._held = np.where(off & ~trigger, t, self._held)  # the SMNN holds its sliding mode
        enter = off & trigger & (t - self._held >= FALLBACK_ENTER)  # shorter: the SMNN rides it out
        leave = ~ct_saturated & ((s_max < 0.25 * fb_s) | (t - self._since >= FALLBACK_HOLD))
        self._in_fb = enter | (self._in_fb & ~leave)
        if not self._in_fb.any():
            return tau
        drive = self._in_fb
        self._frozen = self._frozen | drive
        tau = tau.copy()
        tau[drive] = np.clip(tau_ct[drive], -limit[drive], limit[drive])
        track = drive & self._bumpless
        if track.any():
            self._track_fallback(track, tau, e, de)
        return tau

    def torque(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        r"""SMNN's torque map; keeps this sample's $\bar M(q)$ when a member tracks the fallback."""
        if self.torque_map != "nominal" or not self._bumpless.any():
            return super().torque(q, u)
        self._mbar = self.dynamics.mass_matrix(q)
        return matvec(self._mbar, u)

    def _track_fallback(self, rows: np.ndarray, tau: np.ndarray, e: np.ndarray, de: np.ndarray) -> None:
        r"""Back-calculate members' ``rows`` integral of $e$: their law then gives the fallback's torque.

        $S^* = \operatorname{clip}((\bar M^{-1} \tau_{fb} - W Q) / g)$ within each joint's layer, and
        $\int e = (S^* - \dot e - 2 \lambda e) / \lambda^2$: when the SMNN gets the arm back its torque
        starts where the fallback's was (``bumpless``), instead of from an integral frozen at the
        moment it lost the sliding mode (which, with $\lambda^2$ = 1600, commanded the limit again).
        """
        if self.torque_map == "nominal":
            u_fb = np.linalg.solve(self._mbar[rows], tau[rows][..., None])[..., 0]
        else:
            u_fb = tau[rows]
        gain = self._gain[rows, None]
        bound = np.broadcast_to(self.joint_bound(), tau.shape)[rows] / gain
        s_star = np.clip((u_fb - self._last_y[rows]) / gain, -bound, bound)
        self.int_e[rows] = (s_star - de[rows] - self._kd[rows] * e[rows]) / self._kp[rows]
        self._last_s = self._last_s.copy()
        self._last_s[rows] = s_star

    def _advance(self, dt: float) -> None:
        r"""As :meth:`SMNN._advance`, then $\varepsilon$ projected onto $[0, \varepsilon_{max}]$."""
        super()._advance(dt)
        self.eps = np.minimum(np.maximum(self.eps, 0.0), self._eps_max)

    # -------------------------------------------------------------- logging
    def log_shapes(self) -> dict[str, tuple[int, ...]]:
        """SMNN's signals plus the torque scale factor and the layer width."""
        return {**super().log_shapes(), "scale": (), "phi": (), "fallback": ()}

    def log_values(self, names: Collection[str]) -> dict[str, np.ndarray]:
        """This sample's signals (B, ...)."""
        out = {**super().log_values(names), "scale": self._scale}
        if "phi" in names:
            out["phi"] = self.layer_width()
        if "fallback" in names:
            out["fallback"] = self._in_fb.astype(float)
        return out

    def config(self) -> dict[str, Any]:
        """SMNN's configuration plus every practical option."""
        cfg = super().config()
        cfg.update(
            boundary=self.boundary,
            phi=self.phi,
            gain=self.gain,
            eps_law=self.eps_law,
            sigma=self.sigma,
            eps_max=_plain(self.eps_max),
            torque_limit=None if self._limit is None else self._limit[0].tolist(),
            torque_scaling="whole vector" if self._limit is not None else None,
            anti_windup=self.anti_windup,
            bumpless=self.bumpless,
            velocity_cutoff=self.velocity_cutoff,
            fallback_s=_plain(self.fallback_s),
            fallback_lam=None if self.fallback_s is None else self.fallback_lam.tolist(),
        )
        return cfg


def _factor(name: str, key: str, low: float, high: float, what: str) -> Gain:
    """A gain of ``smnn:practical``'s space: a factor on what the rule makes (default 1)."""
    return Gain(name, low, high, option="rule_factors", key=key, default=1.0, doc=f"factor on {what}")


class PracticalPreset(PracticalSMNN):
    """:class:`PracticalSMNN` with the ``practical`` preset's options (any can be overridden)."""

    name = "smnn:practical"
    preset = "practical"
    #: Relative to the rule: every gain but ``hidden`` is a factor on the value the rule (and
    #: the preset) make for this arm (``rule_factors``), so 1 everywhere is the defaults (a
    #: tune's first trial) and one gains.toml means the same on every arm. The hidden layer
    #: stays frozen (the rule's eta2..eta4 = 0: learning it is what made the loop chaotic).
    search_space = (
        _factor("lam_factor", "lam", 0.25, 2.0, "the rule's bandwidth lam = min(g / 5, 0.06 / Ts)"),
        _factor("eta1_factor", "eta1", 0.1, 10.0, "the output weights' learning rate eta1 (rule: 45)"),
        _factor("eta5_factor", "eta5", 0.1, 10.0, "the robust bound's learning rate eta5 (rule: 48)"),
        _factor(
            "eps_max_factor", "eps_max", 0.25, 4.0, "each joint's bound eps_max_j = sum_k |Mbar^-1_jk| L_k"
        ),
        Gain(
            "eps0_ratio",
            0.01,
            0.99,
            log=False,
            option="rule_factors",
            key="eps0_ratio",
            default=RULE_EPS0_SHARE,
            valid=(0.0, 0.999),
            doc="eps(0) as a fraction of the largest eps_max_j (rule: 0.5)",
        ),
        _factor(
            "gain_factor", "gain", 0.25, 4.0, "the boundary layer's gain g (preset: 200 1/s; phi = eps / g)"
        ),
        _factor(
            "fallback_factor",
            "fallback_s",
            0.25,
            4.0,
            "each joint's threshold fallback_s_j = 4 L_j / (g Mbar_jj)",
        ),
        Gain("hidden", 3, 30, log=False, integer=True, valid=(1, 1000), default=20, doc="hidden neurons"),
    )

    def __init__(self, robot: Robot, ts: float = RULE_TS, **options: Any):
        preset = PRESETS[self.preset]
        factors = self._factors(options.pop("rule_factors", None))
        limit = options.get("torque_limit", preset["torque_limit"])
        rule = practical_rule(robot, limit, options.get("gain", preset["gain"]), ts)
        self.ts = float(ts)
        if options.get("fallback_s", rule.get("fallback_s")) is None:
            rule.pop("fallback_lam", None)  # no fallback: no fallback bandwidth, nothing to track
            rule.pop("bumpless", None)
        self.rule = rule
        self.rule_factors = factors
        super().__init__(robot, **self._scaled({**preset, **rule, **options}, factors, "eps0" in options))

    @staticmethod
    def _factors(given: Any) -> dict[str, float]:
        """``rule_factors`` checked: known keys, factors > 0, ``eps0_ratio`` in (0, 1)."""
        if given is None:
            return {}
        if not isinstance(given, dict):
            raise ConfigurationError(f"rule_factors must be a table of factors, got {given!r}")
        unknown = sorted(set(given) - set(RULE_FACTOR_KEYS))
        if unknown:
            raise ConfigurationError(f"Unknown rule_factors {unknown}; valid keys: {list(RULE_FACTOR_KEYS)}")
        out = {k: _positive(v, f"rule_factors {k}", "1") for k, v in given.items()}
        if out.get("eps0_ratio", 0.5) >= 1.0:
            raise ConfigurationError(f"rule_factors eps0_ratio must be < 1, got {out['eps0_ratio']}")
        return out

    @staticmethod
    def _scaled(options: dict[str, Any], factors: dict[str, float], eps0_given: bool) -> dict[str, Any]:
        """The options with the factors applied to the values they would otherwise have.

        eps(0) follows a scaled eps_max at the rule's share of its largest bound, unless
        ``eps0`` was given (and no ``eps0_ratio``).
        """
        if not factors:
            return options
        out = dict(options)
        f = {k: factors.get(k, 1.0) for k in RULE_FACTOR_KEYS}
        f["eps0_ratio"] = factors.get("eps0_ratio", RULE_EPS0_SHARE)
        out["lam"] = (np.asarray(out["lam"], dtype=float) * f["lam"]).tolist()
        eta = np.array(out["eta"], dtype=float)
        eta[0] *= f["eta1"]
        eta[4] *= f["eta5"]
        out["eta"] = eta.tolist()
        out["gain"] = float(out["gain"]) * f["gain"]
        if out.get("eps_max") is not None:
            out["eps_max"] = (np.asarray(out["eps_max"], dtype=float) * f["eps_max"]).tolist()
            if "eps0_ratio" in factors or ("eps_max" in factors and not eps0_given):
                out["eps0"] = f["eps0_ratio"] * float(np.max(out["eps_max"]))
        elif "eps_max" in factors or "eps0_ratio" in factors:
            raise ConfigurationError("rule_factors eps_max and eps0_ratio need an eps_max (given: None)")
        if "fallback_s" in factors:
            if out.get("fallback_s") is None:
                raise ConfigurationError(
                    "rule_factors fallback_s: there is no fallback (no torque limit known to the controller)"
                )
            out["fallback_s"] = (np.asarray(out["fallback_s"], dtype=float) * f["fallback_s"]).tolist()
        return out

    def config(self) -> dict[str, Any]:
        """The configuration, with the preset's name and what its rule made (:func:`practical_rule`)."""
        return {
            **super().config(),
            "preset": self.preset,
            "ts": self.ts,
            "rule_factors": dict(self.rule_factors),
            "rule": {
                "made": sorted(self.rule),
                "from": "Mbar(q_home) and the known torque limit L (smnn_pin.controllers.practical)",
                "lam": "min(g / 5, 0.06 / Ts)",
                "eta": "(45, 0, 0, 0, 48): hidden layer frozen",
                "eps_max": "sum_k |Mbar^-1_jk| L_k (per joint); eps0 = max_j eps_max_j / 2",
                "fallback_s": "4 L_j / (g Mbar_jj); fallback_lam = 12; bumpless",
            },
        }
