"""How many digits a study's table may claim (docs/development.md, "Floating point across machines").

numpy's OpenBLAS picks its kernels by CPU, so a run's last bits differ from one
machine to another. Where the closed loop is stable that stays in the last bits;
where it is chaotic (the sampled relay eps sgn(S) of the literal SMNN and its
weighted variant, and the NN alone), a 1e-16 difference grows until the numbers
after the first seconds belong to the machine. Measured on the paper's ten
studies, seed 0, under three OpenBLAS kernels (Haswell, SkylakeX, Sandybridge)
on one machine:

* computed torque, SMC, Slotine-Li and the practical SMNN (boundary layer): every
  number agrees to 1e-13 relative;
* the SMNN: error metrics after 2 s differ by up to 14 % (RMS) and 34 % (max |e|
  on [8, 10]), torque metrics by up to 1 %; smnn:weighted up to 20 %;
* the NN alone: up to 53 %, from the first phase on.

Not covered by the controller set: runs that ride a torque limit (the practical
comparison at 250 N m, the zoo's practical SMNN and its saturation fallback) or lose
the arm. When the reference filter's sums were reordered (a 1e-14 change), such rows of
SMC, Slotine-Li and the practical SMNN moved by up to 5 % and Slotine-Li's lost count at
Ts = 5 ms went from 6/12 to 3/12; the note under each table says so.

On the zoo's arms, the practical SMNN was sensitive too. Its seed-0 runs, each against a
twin whose payload mass was changed by 1e-12 relative (at 2 s; the paper's arm, whose
payload its rules set, not measured), moved their RMS errors after 2 s by more than 1e-4
on 7 of 14 robot/case rows. The largest were 61 % on UR10 Case 1, which rides its torque
limit, and 430 % on so101 Case 2, which stays far inside it (no sample scaled, the
fallback never drove): there the wrist roll oscillates by 0.4 rad RMS from the payload on,
eps at its bound of 300, and whether it settles after the disturbance at 6 s (to 0.002
rad, or only to 0.05-0.13 rad) is what a 1e-12 change decides. CT, SMC and
Slotine-Li moved by less than 1e-11, except SMC on kinova (6e-4) and Slotine-Li on UR10
Case 1, where it diverges (2 %). So the zoo's tables show the practical SMNN's column
with :data:`CHAOTIC_DIGITS` (:data:`ZOO_SENSITIVE_CONTROLLERS`, :data:`ZOO_NOTE`). On the
paper's arm its rows did not move when its network's implementation changed (a few
units in the last place per sample), and keep :data:`STABLE_DIGITS` there.

That was the preset's fixed bound eps_max = 300 rad/s^2 on every arm: on light wrists the
robust term sat at it and ran as a sampled relay. Since its numbers come from the URDF
(issue 24, :func:`smnn_pin.controllers.practical.practical_rule`: each joint's bound from
its limit, the hidden layer frozen) the same twins move its RMS error after 2 s by less
than 1e-7 on every zoo row (the zoo's ``robustness`` column), and the zoo shows it with
:data:`STABLE_DIGITS` again (:data:`ZOO_SENSITIVE_CONTROLLERS` is empty).

So a table shows :data:`STABLE_DIGITS` significant digits of a stable run's numbers
and :data:`CHAOTIC_DIGITS` of a chaotic run's, and says so under the table.
"""

from __future__ import annotations

import math

#: Registry names of the controllers whose closed loop is chaotic (sgn(S) relay sampled at Ts,
#: or the NN alone); tests/test_digits.py checks each registered controller against this set.
CHAOTIC_CONTROLLERS = frozenset({"smnn", "nn", "smnn:custom", "smnn:weighted", "nn:weighted"})
#: Significant digits of numbers rounding does not move.
STABLE_DIGITS = 3
#: Significant digits of a chaotic run's numbers: the first is the law's, the second is shown
#: with the warning of :data:`CHAOTIC_NOTE`.
CHAOTIC_DIGITS = 2
#: The sentence under a table that has chaotic rows.
CHAOTIC_NOTE = (
    "Rows of the literal SMNN, its weighted variant and the NN alone (chaotic closed loops: a "
    "1e-16 rounding difference grows) show 2 significant digits: on another CPU their numbers "
    "differ by up to 15-35 % (SMNN) and 50 % (NN alone); the other rows are the same on every "
    "machine to 1e-12 while the torque stays inside its limit; a run that rides a torque limit or "
    "loses the arm amplifies rounding too (a 1e-14 change of the reference moved such rows by up "
    "to 5 % and changed their lost counts)."
)


#: Registry names of the controllers whose zoo runs are not reproducible to STABLE_DIGITS
#: (module docstring): shown with CHAOTIC_DIGITS in the zoo's tables. Empty since the practical
#: SMNN's numbers come from the URDF rule (issue 24): the zoo's robustness column measures it.
ZOO_SENSITIVE_CONTROLLERS: frozenset[str] = frozenset()
#: The sentence under a zoo table, after :data:`CHAOTIC_NOTE`.
ZOO_NOTE = (
    "On these arms the practical SMNN's rows show 2 significant digits as well: against a twin run "
    "whose payload mass differs by 1e-12, its RMS errors after 2 s moved by more than 1e-4 on 7 of "
    "14 rows, by 61 % on UR10 Case 1 (at its torque limit) and by 430 % on so101 Case 2 (far inside "
    "it); CT, SMC and Slotine-Li moved by less than 1e-11, except SMC on "
    "kinova (6e-4) and Slotine-Li on UR10 Case 1 (2 %, where it diverges)."
)


def is_chaotic(controller: str) -> bool:
    """True if ``controller`` (a registry name) has a chaotic closed loop (module docstring)."""
    return controller in CHAOTIC_CONTROLLERS


def digits_for(controller: str) -> int:
    """Significant digits a table may show of ``controller``'s runs."""
    return CHAOTIC_DIGITS if is_chaotic(controller) else STABLE_DIGITS


def sig(x: float, digits: int) -> str:
    """``x`` to ``digits`` significant digits: plain notation on [1e-3, 1e5), else scientific."""
    if not math.isfinite(x):
        return "inf" if math.isinf(x) else "-"
    if x == 0:
        return "0"
    a = abs(x)
    if a < 1e-3 or a >= 1e5:
        return f"{x:.{digits - 1}e}"
    rounded = float(f"{x:.{digits}g}")
    return f"{rounded:.{max(0, digits - 1 - math.floor(math.log10(abs(rounded))))}f}"
