"""One setting of the real-loop study: its scenario, and every controller run on it."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ...assembly import build
from ...batch.robustness import PERTURBATION, relative_change, rms_after
from ...control_loop import run
from ...exceptions import SmnnPinError
from ...metrics import compute_metrics
from ...plants.interface import interface_fields
from ...scenario import Scenario
from ..zoo import plant_substep, table_row

ROBOTS: tuple[str, ...] = ("ur5", "ur10", "panda", "xarm7", "kinova")
CASES: tuple[int, ...] = (1, 2)
SEEDS: tuple[int, ...] = (0, 1, 2)
#: The true arm's rotor inertia [kg m^2] and its link errors (the package docstring).
PLANT_ERROR: dict[str, Any] = {"armature": 0.1, "mass": 0.2, "inertia": 0.2}
#: What the nominal model is told of the rotor inertia [kg m^2].
NOMINAL_ARMATURE = 0.1
SENSOR: dict[str, Any] = {"counts_per_rev": 2**18, "velocity": "fd", "cutoff_hz": 200.0}
#: Column key -> controller. CT's lam is the practical SMNN's (set per run); the ``-tuned``
#: columns take the gains of :mod:`.tunes` (absent when the study runs without them).
CONTROLLERS: dict[str, str] = {
    "practical": "smnn:practical",
    "ct": "ct",
    "ct-tuned": "ct",
    "slotine-li": "slotine-li",
    "slotine-li-tuned": "slotine-li",
    "smc": "smc",
}
#: The baselines' columns, in table order.
BASELINES = ("ct", "ct-tuned", "slotine-li", "slotine-li-tuned", "smc")
#: The phases of the table [s].
PHASES = ((2.0, 6.0), (6.0, 10.0))


def base_scenario(robot: str, interface: str, case: int, seed: int, horizon: float = 10.0) -> Scenario:
    """The study's scenario of an arm, interface, case and seed (package docstring), ``smnn:practical``'s."""
    fields = interface_fields(interface)
    probe = build(Scenario(robot=robot, case=case, armature=NOMINAL_ARMATURE), check_step=False)
    nominal, friction = probe.robot, probe.plant.friction
    viscous = None if case == 1 or friction is None else friction.viscous
    return Scenario(
        substep=plant_substep(nominal, viscous, fields["ts"]),  # the zoo's step rule (Case 1: h = Ts)
        robot=robot,
        controller="smnn:practical",
        case=case,
        horizon=horizon,
        seed=seed,
        torque_limit="urdf",
        armature=NOMINAL_ARMATURE,
        plant_error=dict(PLANT_ERROR),
        sensor=dict(SENSOR) if nominal.is_euclidean else None,
        **fields,
    )


def phase_key(t0: float, t1: float) -> str:
    """The key of a phase's RMS in a row."""
    return f"rms[{t0:g},{t1:g})"


def _row(result: Any, limit: np.ndarray) -> dict[str, Any]:
    row = table_row(compute_metrics(result), limit.tolist())
    rms = {phase_key(t0, t1): _phase(row, t0, t1) for t0, t1 in PHASES}
    return {
        **rms,
        "chattering": row["chattering_ratio"],
        "peak": row["peak_torque_ratio"],
        "diverged": row["diverged"],
        "t_end": row["t_end"],
    }


def _phase(row: dict[str, Any], t0: float, t1: float) -> float | None:
    for (a, b), value in zip(row["phases"], row["rms_error"]):
        if abs(a - t0) < 1e-9 and abs(b - t1) < 1e-9:
            return value
    return None


def practical_lam(scenario: Scenario) -> float:
    """The lam the practical SMNN's rule gives on a scenario (its first joint's; the rule's lam is scalar)."""
    return float(np.asarray(build(scenario).controller.config()["lam"])[0])


def run_setting(
    setting: tuple[str, str, int, int, float], tuned: Mapping[str, Mapping[str, Any] | None] | None = None
) -> dict[str, Any]:
    """Every controller on one setting (robot, interface, case, seed, horizon); the setting's table row.

    ``tuned``: column key (``ct-tuned``, ``slotine-li-tuned``) -> that baseline's tuned controller
    options on this arm and interface (None: its tune found no feasible trial); a column not given
    is left out.
    """
    robot, interface, case, seed, horizon = setting
    tuned = tuned or {}
    scenario = base_scenario(robot, interface, case, seed, horizon)
    built = build(scenario)
    limit = built.robot.effort_limit
    lam = float(np.asarray(built.controller.config()["lam"])[0])
    out: dict[str, Any] = {
        "robot": robot,
        "interface": interface,
        "case": case,
        "seed": seed,
        "lam": lam,
        "sensor": "encoder" if scenario.sensor else "exact (continuous joints)",
    }
    for key, name in CONTROLLERS.items():
        if key.endswith("-tuned") and key not in tuned:
            continue
        if key.endswith("-tuned") and tuned[key] is None:
            out[key] = {"error": "no trial of its tune met the constraints"}
            continue
        options = {"lam": lam} if key == "ct" else dict(tuned.get(key) or {})
        sc = scenario.with_(controller=name, controller_options=options)
        try:
            result = run(sc)
        except SmnnPinError as err:  # a baseline the loop cannot run: its cell says why
            out[key] = {"error": str(err)}
            continue
        out[key] = _row(result, limit)
        if key == "practical":
            payloads = [e.payload for e in built.plant.payload_events if e.payload is not None]
            mass = payloads[0].mass if payloads else None
            if mass is not None and horizon > 2.0:
                twin = run(sc.with_(payload_mass=mass * (1 + PERTURBATION)))
                out["robustness"] = relative_change(rms_after(result, 2.0), rms_after(twin, 2.0))
    mine = out["practical"]
    for key in BASELINES:
        if key not in out:
            continue
        theirs = out[key]
        out[f"x_{key}"] = [
            None if not mine.get(p) or theirs.get(p) is None else theirs[p] / mine[p]
            for p in (phase_key(a, b) for a, b in PHASES)
        ]
    return out
