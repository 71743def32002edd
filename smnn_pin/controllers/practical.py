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
(:data:`~smnn_pin.controllers.practical_rule.PRESETS`, registry name ``smnn:practical``,
:class:`~smnn_pin.controllers.practical_preset.PracticalPreset`, CLI ``--preset practical``)
switches on the combination documented in the README's "Practical SMNN", with the
numbers that differ between arms made by one rule
(:func:`~smnn_pin.controllers.practical_rule.practical_rule`).

The torque limit itself is the nominal model's effort limits unless the scenario gives
one (:func:`smnn_pin.assembly.build`).
"""

from __future__ import annotations

from typing import Any, Collection

import numpy as np

from ..checks import check_rate_limit, known_limit, positive_joint_vector
from ..dynamics import matvec
from ..exceptions import ConfigurationError
from ..references import RefSample
from ..robot import Robot
from ..sensors import LowPass
from .computed_torque import computed_torque
from .loop_timing import back_integral, held_start_integral, slew_frozen
from .options import per_joint, positive
from .practical_rule import PRESETS, practical_rule, robust_bounds  # noqa: F401  (their old import path)
from .smnn import SMNN

BOUNDARIES = ("sign", "fixed", "adaptive")
#: Once the fallback's torque has stayed within the limit this long [s], the SMNN gets the arm back.
FALLBACK_HOLD = 0.5
#: The fallback takes over only once its condition has held this long [s] (a triangle's corner is shorter).
FALLBACK_ENTER = 0.3
EPS_LAWS = ("paper", "deadzone")


def _plain(value: float | np.ndarray | None) -> float | list[float] | None:
    """An option that is None, one number or one per joint, as plain data."""
    return value if value is None or isinstance(value, float) else np.asarray(value).tolist()


def _member_row(value: float | np.ndarray) -> np.ndarray:
    """A member array of a per-member number (1,) or per-joint numbers (1, nv)."""
    return np.array([value], dtype=float)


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
            options set one (:func:`smnn_pin.assembly.build`).
        anti_windup: Freeze the integral of e and the adaptation laws after a scaled sample.
        velocity_cutoff: Cutoff > 0 [Hz] of a low-pass on the measured velocity, or None.
        fallback_s: $\max_j \left\lvert S_j \right\rvert$ > 0 [rad/s] above which a scaled sample hands
            over to the computed-torque fallback (needs ``torque_limit``), or one per joint (nv,),
            or None.
        fallback_lam: The fallback's bandwidth $\lambda$ > 0 [1/s], scalar or (nv,) (needs
            ``fallback_s``); default: the SMNN's ``lam``.
        torque_rate_limit: The actuators' torque rate limit [N m/s] (a number or per joint), or None:
            the controller slews its own torque at it, and a slewed sample freezes the laws.
        held_start: Start the integral of $e$ so that the first torque is $G(q_0)$ (what held the arm
            before the first command on a real interface; :mod:`smnn_pin.controllers.loop_timing`).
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
        "_rate",
        "_hold",
    )
    state_arrays = (
        *SMNN.state_arrays,
        "_tau_last",
        "_scale",
        "_frozen",
        "frozen_samples",
        "_lp_y",
        "_in_fb",
        "_since",
        "_held",
    )
    law_methods = (
        *SMNN.law_methods, "layer_width", "joint_bound", "scale_torque", "saturation_fallback",
        "_low_pass", "_track_fallback",
    )  # fmt: skip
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
        torque_rate_limit: Any = None,
        held_start: bool = False,
        **smnn_options: Any,
    ):
        if boundary not in BOUNDARIES:
            raise ConfigurationError(f'Unknown boundary "{boundary}"; valid boundaries: {list(BOUNDARIES)}')
        if boundary == "fixed":
            if phi is None or gain is not None:
                raise ConfigurationError(
                    f'boundary "fixed" needs phi and no gain, got phi={phi}, gain={gain}'
                )
            phi = positive(phi, "phi", "rad/s")
        elif boundary == "adaptive":
            if gain is None or phi is not None:
                raise ConfigurationError(
                    f'boundary "adaptive" needs gain and no phi, got phi={phi}, gain={gain}'
                )
            gain = positive(gain, "gain", "1/s")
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
        self.eps_max = None if eps_max is None else per_joint(eps_max, robot.nv, "eps_max", "rad/s^2")
        self.anti_windup = anti_windup
        if not isinstance(bumpless, bool):
            raise ConfigurationError(f"bumpless must be True or False, got {bumpless!r}")
        if bumpless and (boundary != "adaptive" or fallback_s is None):
            raise ConfigurationError('bumpless needs boundary "adaptive" and a fallback (fallback_s)')
        self.bumpless = bumpless
        self.velocity_cutoff = (
            None if velocity_cutoff is None else positive(velocity_cutoff, "velocity_cutoff", "Hz")
        )
        self._lp_omega = None if self.velocity_cutoff is None else LowPass(self.velocity_cutoff).omega
        limit = known_limit(robot, torque_limit)
        self._limit: np.ndarray | None = None if limit is None else limit[None]
        self.torque_rate_limit = check_rate_limit(torque_rate_limit, robot.nv)
        self._rate = None if self.torque_rate_limit is None else self.torque_rate_limit[None]
        if not isinstance(held_start, bool):
            raise ConfigurationError(f"held_start must be True or False, got {held_start!r}")
        self.held_start = held_start
        self._hold = np.array([held_start])
        self._sigma = np.array([self.sigma])  # before SMNN's __init__, whose reset() reads it
        super().__init__(robot, **smnn_options)
        self.fallback_s = (
            None if fallback_s is None else per_joint(fallback_s, robot.nv, "fallback_s", "rad/s")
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
            *super().stack_key(), self.boundary, self.eps_law, self._limit is None,
            self.velocity_cutoff is None, self.fallback_s is None, self._eps_cap is None, self._fb_s.ndim,
            self._rate is None,
        )  # fmt: skip

    def reset(self) -> None:
        """As :meth:`SMNN.reset`, plus: not saturated, filter at rest."""
        super().reset()
        self._scale = np.ones(self.size)
        self._unit = self._scale  # the scale of a sample nobody's torque was scaled in (read only)
        self._frozen = np.zeros(self.size, dtype=bool)
        self.frozen_samples = np.zeros(self.size, dtype=int)
        self._lp_y: np.ndarray | None = None
        self._lp_dt = 0.0  # the dt of the filter's gain below
        self._lp_gain = np.zeros((0, 1))
        self._in_fb = np.zeros(self.size, dtype=bool)  # the fallback drives
        self._since = np.zeros(self.size)  # last sample the fallback's torque exceeded the limit [s]
        self._held = np.zeros(self.size)  # last sample the SMNN held its sliding mode [s]
        self._tau_last: np.ndarray | None = None  # the last torque sent (a rate limit slews from it)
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
            if self._eps_cap is not None and self.boundary == "adaptive":
                width = self.joint_bound() / self._gain[:, None]  # each joint's layer ends at its cap
            else:
                width = self.layer_width()[:, None]
            rate = self._eta[:, 4] * np.add.reduce(np.maximum(np.abs(s_vec) - width, 0.0), axis=1)
        if self._leaky:
            rate = np.where(self._sigma > 0, rate - self._sigma * self.eps, rate)
        return rate

    def scale_torque(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""Whole-vector scaling to the known limit: $(c \tau, c)$, (B,).

        $$
        c = \min\left(1, \min_j \mathrm{limit}_j / \left\lvert \tau_j \right\rvert\right)
        $$
        """
        if len(self._unit) != len(tau):
            self._unit = np.ones(len(tau))
        if self._limit is None:
            return tau, self._unit
        ratio = np.maximum.reduce(np.abs(tau) / self._limit, axis=1)  # .max's bits, without its wrapper
        over = ratio > 1.0
        if not np.count_nonzero(over):
            return tau, self._unit  # (one array of ones for every unscaled sample: nobody writes to it)
        scale = np.ones(len(tau))
        tau = tau.copy()
        tau[over] = tau[over] / ratio[over, None]
        scale[over] = 1.0 / ratio[over]
        return tau, scale

    def compute(self, t: float, q: np.ndarray, v: np.ndarray, ref: RefSample) -> np.ndarray:
        """As :meth:`SMNN.compute`; with a rate limit, the torque is then slewed from the last one sent.

        The slew comes last on either path, the compiled law's or the numpy law's (after the
        fallback): its anti-windup (the slewed members' laws frozen for the next sample) is
        written into ``_frozen`` in place, which on the compiled path is the compiled law's state.
        """
        t_prev = self._t_prev
        tau = super().compute(t, q, v, ref)
        if self._rate is not None:  # a rate limit it knows: it sends what the arm will get
            step = self._rate * (0.0 if t_prev is None else t - t_prev)
            tau = self._tau_last = slew_frozen(tau, self._tau_last, step, self._frozen, self._aw)
        return tau

    def _compute(
        self, t: float, dt: float, q: np.ndarray, v: np.ndarray, ref: RefSample, first: bool
    ) -> np.ndarray:
        """Torques at sample t (filter, law, scaling; compute slews); advance the laws first unless frozen."""
        if self._lp_omega is not None:
            self._lp_y = self._low_pass(v, dt)
            v = self._lp_y.copy()
        e, de = self.tracking_error(q, v, ref)
        if dt > 0:
            frozen = self._frozen
            n_frozen = np.count_nonzero(frozen)
            if not n_frozen:
                self._advance(dt)
            elif n_frozen < len(frozen):  # advance the others, keep the frozen members' state as it was
                kept = {name: getattr(self, name)[frozen].copy() for name in self.frozen_state}
                self._advance(dt)
                for name, rows in kept.items():
                    getattr(self, name)[frozen] = rows
            if n_frozen:
                self.frozen_samples = self.frozen_samples + frozen
        u = self._law(e, de)
        if first and self._hold.any():
            u = self._start_held(q, e, de)
        tau, self._scale = self.scale_torque(self.torque(q, u))
        scaled = self._scale is not self._unit  # some member's torque was scaled (else all ones)
        self._frozen = self._aw & (self._scale < 1.0) if scaled else np.zeros(len(tau), dtype=bool)
        if self.fallback_s is not None:
            tau = self.saturation_fallback(t, q, v, ref, e, de, tau)
        return tau

    def _start_held(self, q: np.ndarray, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        r"""The first sample's law, its $\int e$ such that the torque is $G(q_0)$ (``held_start``).

        On a real interface $G(q_0)$ is what held the arm before the first command
        (:mod:`smnn_pin.loop.actuation`); the back-calculation is the bumpless hand-back's.
        """
        rows = self._hold
        int_e, _ = held_start_integral(
            self.dynamics.mass_matrix(q)[rows],
            self.dynamics.gravity(q)[rows],
            y=self._last_y[rows],
            e=e[rows],
            de=de[rows],
            gain=self._gain[rows, None],
            bound=np.broadcast_to(self.joint_bound(), e.shape)[rows],
            kd=np.broadcast_to(self._kd, e.shape)[rows],
            kp=np.broadcast_to(self._kp, e.shape)[rows],
        )
        self.int_e[rows] = int_e
        return self._law(e, de)

    def compiled_law(self) -> tuple[list[str], dict[str, Any]] | None:
        """SMNN's flags and numbers plus every practical option's (:mod:`~.compiled_law`).

        A torque rate limit's slew is not in the compiled law: :meth:`compute` applies it after.
        """
        base = super().compiled_law()
        if base is None:
            return None
        flags, law = base
        on = dict(
            fixed=self.boundary == "fixed", adaptive=self.boundary == "adaptive", project=True,
            deadzone=self.eps_law == "deadzone", cap=self._eps_cap is not None, limit=self._limit is not None,
            filter=self._lp_omega is not None, fallback=self.fallback_s is not None,
            fb_per_joint=self._fb_s.ndim == 2,
        )  # fmt: skip
        flags += [name for name, value in on.items() if value]
        law.update(
            fb_kd=self._fb_kd, fb_kp=self._fb_kp, fb_s=self._fb_s, phi=self._phi, gain=self._gain,
            sigma=self._sigma, eps_max=self._eps_max, limit=self._limit, eps_cap=self._eps_cap,
            lp_omega=self._lp_omega, enter=FALLBACK_ENTER, hold=FALLBACK_HOLD, anti_windup=self._aw,
            bumpless=self._bumpless,
        )  # fmt: skip
        return flags, law

    def _low_pass(self, v: np.ndarray, dt: float) -> np.ndarray:
        r"""The velocity filter's step (:meth:`~smnn_pin.sensors.LowPass.step`), its gain kept for equal dt.

        The gain $1 - e^{-\omega\,dt}$ is computed by ``LowPass.step``'s own operations when dt
        changes, and the step is then ``LowPass.step``'s update: the same bits, two array
        operations fewer per sample.
        """
        if self._lp_y is None or dt <= 0:
            return LowPass.step(self._lp_y, v, self._lp_omega, dt)  # type: ignore[arg-type]
        if dt != self._lp_dt or len(self._lp_gain) != len(v):
            self._lp_dt = dt
            self._lp_gain = LowPass.gain(self._lp_omega, dt)  # type: ignore[arg-type]
        y = self._lp_y
        return y + self._lp_gain * (v - y)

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
        ct_saturated = np.logical_or.reduce(np.abs(tau_ct) > limit, axis=1)  # .any's bits, faster
        count = np.count_nonzero
        if not (count(ct_saturated) or count(self._in_fb) or self._scale is not self._unit):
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
        if not count(self._in_fb):
            return tau
        drive = self._in_fb
        self._frozen = self._frozen | drive
        tau = tau.copy()
        tau[drive] = np.clip(tau_ct[drive], -limit[drive], limit[drive])
        track = drive & self._bumpless
        if count(track):
            self._track_fallback(track, tau, e, de)
        return tau

    def torque(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        r"""SMNN's torque map; keeps this sample's $\bar M(q)$ (the fallback's tracking needs it)."""
        if self.torque_map != "nominal":
            return u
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
        self.int_e[rows], s_star = back_integral(
            u_fb,
            self._last_y[rows],
            e[rows],
            de[rows],
            self._gain[rows, None],
            np.broadcast_to(self.joint_bound(), tau.shape)[rows],
            self._kd[rows],
            self._kp[rows],
        )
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
        out = super().log_values(names)
        if self._fast is not None and not self._fast.stale:
            return out  # the compiled law's, with these
        out["scale"] = self._scale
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
        if self.torque_rate_limit is not None:  # (only when set: today's records keep their keys)
            cfg["torque_rate_limit"] = self.torque_rate_limit.tolist()
        if self.held_start:
            cfg["held_start"] = True
        return cfg
