"""The tuned baselines of the real-loop study: CT and Slotine-Li tuned on that loop by the tune API.

Each (arm, interface, controller) gets its own tune (:func:`~smnn_pin.studies.tune.tune`, what
``smnn-pin tune`` runs): :data:`TUNE_TRIALS` trials on the study's scenario of that arm and interface,
Case :data:`TUNE_CASE`, seed :data:`TUNE_SEED` (the same real loop: rotor inertia, link errors,
encoder, payload and disturbance, the study's horizon), the tune's default objective (RMS error from
the payload on) and constraints (no divergence, peak torque within the limits, robustness under
5 %, chattering under 1 % of the limit per sample), Optuna's TPE with sampler seed
:data:`SAMPLER_SEED`, :data:`TUNE_BATCH` trials per lockstep batch, run in one process (the study's
pool runs the tunes side by side, so the trials do not depend on the pool's size).

A tune's folder is ``TUNES/<interface>/<arm>/<controller>/``: the tune's own outputs (the Optuna
journal, ``trials.parquet``, ``gains.toml``, ``report.md``, the best and default runs) and
``tune.json``, its full configuration (the base scenario, cases, seeds, trials, batch, sampler seed,
bounds) and what it found (the best gains, their objective, the defaults' objective, the trial
counts). A folder whose ``tune.json`` has the same configuration is read, not run again; an
interrupted tune resumes; a folder with another configuration is an error. The tuned gains are
judged on the study's other seeds (1 and 2): seed 0 is the tune's own.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ...controllers.gains import gains_to_options
from ...exceptions import ConfigurationError
from ...results import write_json
from ..tune import CHATTERING_BOUND, PRUNE_FACTOR, ROBUSTNESS_BOUND, tune
from .setting import base_scenario

#: The baselines tuned (controller -> the study's column).
TUNED: dict[str, str] = {"ct": "ct-tuned", "slotine-li": "slotine-li-tuned"}
TUNE_TRIALS = 50
TUNE_CASE = 2
TUNE_SEED = 0
TUNE_BATCH = 8
SAMPLER_SEED = 0
#: The tune's objective (:data:`smnn_pin.studies.tune.OBJECTIVES`).
OBJECTIVE = "after"
#: The tune's settings besides its runs (``tune``'s keyword arguments): the objective, the
#: tune's default bounds, the batch, one process.
SETTINGS: dict[str, Any] = {
    "objective": OBJECTIVE,
    "robustness_bound": ROBUSTNESS_BOUND,
    "chattering_bound": CHATTERING_BOUND,
    "prune_factor": PRUNE_FACTOR,
    "batch": TUNE_BATCH,
    "workers": 1,
    "threads": 1,
    "storage": "journal",
}


def tune_folder(root: Path, robot: str, interface: str, controller: str) -> Path:
    """Where the tune of a baseline on an arm and interface lives."""
    return Path(root) / interface / robot / controller


def tune_config(robot: str, interface: str, controller: str, horizon: float, trials: int) -> dict[str, Any]:
    """The full configuration of a tune (what ``tune.json`` records and a rerun must match)."""
    base = base_scenario(robot, interface, TUNE_CASE, TUNE_SEED, horizon).with_(
        controller=controller, controller_options={}
    )
    return {
        "controller": controller,
        "robot": robot,
        "interface": interface,
        "trials": int(trials),
        "cases": [TUNE_CASE],
        "seeds": [TUNE_SEED],
        **SETTINGS,
        "sampler_seed": SAMPLER_SEED,
        "base": json.loads(json.dumps(base.to_dict(), default=str)),
    }


def run_tune(job: tuple[str, str, str, float, int, str]) -> dict[str, Any]:
    """One tune (robot, interface, controller, horizon, trials, root folder), or its saved record."""
    robot, interface, controller, horizon, trials, root = job
    folder = tune_folder(Path(root), robot, interface, controller)
    config = tune_config(robot, interface, controller, horizon, trials)
    record_path = folder / "tune.json"
    if record_path.exists():
        record = json.loads(record_path.read_text())
        if record.get("config") == config:
            return dict(record)
        raise ConfigurationError(
            f"The tune in {folder} was run with other settings; give another --tunes folder or remove it"
        )
    base = base_scenario(robot, interface, TUNE_CASE, TUNE_SEED, horizon).with_(
        controller=controller, controller_options={}
    )
    where: dict[str, Any] = {
        "out": folder,
        "cases": (TUNE_CASE,),
        "seeds": (TUNE_SEED,),
        "seed": SAMPLER_SEED,
    }
    result = tune(base, trials=trials, resume=True, progress=False, figures=False, **where, **SETTINGS)
    if result.best is None:
        gains, options = None, None
    else:
        gains = {} if result.defaults_won else dict(result.best["gains"])
        options = gains_to_options(controller, gains, {})
    record = {
        "config": config,
        "gains": gains,
        "options": options,
        "defaults_won": result.defaults_won,
        "best": result.best,
        "default_value": result.default_value,
        "finished": result.finished,
        "counts": result.counts,
        "wall_time_s": result.wall_time_s,
    }
    write_json(record_path, record)
    return record


def tuned_options(records: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """(robot, interface) -> column key -> the tuned options (None: no trial met the constraints)."""
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for rec in records:
        cfg = rec["config"]
        out.setdefault((cfg["robot"], cfg["interface"]), {})[TUNED[cfg["controller"]]] = rec["options"]
    return out
