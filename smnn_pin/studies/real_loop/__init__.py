"""On a real loop (issue 30): the practical SMNN where a real arm's interface runs it, against the field.

Every run is the generic scenario (payload of 10 % of the arm's mass from 2 s, disturbance from
6 s) on the loop a real arm has:

* an interface preset (:mod:`smnn_pin.plants.interface`): ``ur-rtde`` (500 Hz, one sample of delay) or
  ``franka-fci`` (1 kHz, one sample of delay, 1000 N m/s);
* rotor inertia 0.1 kg m^2 on every joint, which the URDF lacks (``plant_error armature``); the
  nominal model is told (``armature``, :data:`NOMINAL_ARMATURE`), as a user who knows it does;
* each link's mass and rotational inertia off by a factor in [0.8, 1.2] (``plant_error``, seeded by
  the run's seed: a Monte Carlo over plants);
* an encoder of 2^18 counts/rev, velocity by differences with a 200 Hz low-pass (:data:`SENSOR`;
  on an arm with continuous joints, where the encoder model needs nq = nv, the exact sensor: the
  table says so);
* the URDF's effort limits clipped (``torque_limit = "urdf"``);
* the Pinocchio plant at the zoo's RK4 step (:func:`~smnn_pin.studies.zoo.plant_substep`: h = Ts in
  Case 1, the step the stiff Case 2 friction needs otherwise).

Controllers (:data:`CONTROLLERS`): ``smnn:practical`` with its rule's defaults (the rule reads the
scenario's Ts, delay and rate limit), CT at the practical SMNN's own lam (the fair baseline: the same
bandwidth), CT and Slotine-Li tuned on that loop (:mod:`~smnn_pin.studies.real_loop.tunes`: 50 trials
each of the tune API, Case 2, seed 0, per arm and interface), Slotine-Li and SMC with their defaults.
Per run: RMS error over joints on [2, 6) and [6, 10],
chattering / limit and peak torque / limit (worst joint), whether it diverged, and, for the practical
SMNN, its robustness (the 1e-9 payload twin, :mod:`smnn_pin.batch.robustness`) and its ratio to each
baseline (baseline RMS / its RMS; > 1: better).

    python -m smnn_pin.studies.real_loop --out out/real_loop --workers 2      # 20 tunes, 60 settings
    python -m smnn_pin.studies.real_loop --out out/real_loop --workers 2 --tunes-only
    python -m smnn_pin.studies.real_loop --out out/q --robots ur10 --seeds 0 --horizon 3 --no-tunes

Runs the tunes first (``--tunes DIR``, default ``OUT/tunes``; a saved tune is read, not run again),
then every setting. Writes ``real_loop.md`` (one table per interface and case, the baselines' gains,
the tuned-CT goal; docs/studies/real-loop.md quotes it) and ``real_loop.json``.

Modules, one idea each: :mod:`~smnn_pin.studies.real_loop.setting` (a setting's scenario and
runs), :mod:`~smnn_pin.studies.real_loop.tunes` (the tuned baselines),
:mod:`~smnn_pin.studies.real_loop.table` (the page) and :mod:`~smnn_pin.studies.real_loop.study`
(the run, the command).
"""

from __future__ import annotations

from .setting import (
    BASELINES,
    CASES,
    CONTROLLERS,
    NOMINAL_ARMATURE,
    PHASES,
    PLANT_ERROR,
    ROBOTS,
    SEEDS,
    SENSOR,
    base_scenario,
    practical_lam,
    run_setting,
)
from .study import main, run_study, run_tunes
from .table import format_markdown, goal_rows
from .tunes import TUNE_CASE, TUNE_SEED, TUNE_TRIALS, TUNED, run_tune, tune_config, tune_folder, tuned_options

__all__ = [
    "BASELINES",
    "CASES",
    "CONTROLLERS",
    "NOMINAL_ARMATURE",
    "PHASES",
    "PLANT_ERROR",
    "ROBOTS",
    "SEEDS",
    "SENSOR",
    "TUNED",
    "TUNE_CASE",
    "TUNE_SEED",
    "TUNE_TRIALS",
    "base_scenario",
    "format_markdown",
    "goal_rows",
    "main",
    "practical_lam",
    "run_setting",
    "run_study",
    "run_tune",
    "run_tunes",
    "tune_config",
    "tune_folder",
    "tuned_options",
]
