"""experiments/tutorial_own_loop.py (the "Your own loop" tutorial's code) in its short form."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def test_tutorial_runs_and_its_loops_agree_with_run(tmp_path, capsys):
    """MuJoCo (RK4, the same URDF) agrees with run() to the issue's 1e-9 rad; Euler within its O(h) bound."""
    spec = importlib.util.spec_from_file_location(
        "tutorial_own_loop", REPO / "experiments" / "tutorial_own_loop.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    figures = module.main(tmp_path, horizon=0.5)
    printed = capsys.readouterr().out
    assert "animation:" in printed and (tmp_path / "mujoco" / "animation.html").stat().st_size > 100_000
    assert all(f["missed"] == 0 for f in figures.values())
    # Two RK4s of the same ODE at h = 0.1 ms (ABA against MuJoCo's CRB + factorisation) differ
    # by rounding only (5e-16 rad measured over 10 s); 1e-9 rad is the fidelity bound.
    assert figures["mujoco"]["from_run"] <= 1e-9
    # Semi-implicit Euler is first order: its global error is at most about h T max|q''| here
    # (the loop is stable, T = 0.5 s, h = 0.1 ms); and it is not the RK4's run.
    saved = np.load(tmp_path / "run" / "trajectory.npz")
    bound = 1e-4 * 0.5 * float(np.abs(saved["ddqm"]).max())
    assert 0 < figures["euler"]["from_run"] <= bound
    for name in ("mujoco", "euler", "run"):
        metrics = json.loads((tmp_path / name / "metrics.json").read_text())
        assert metrics["config"]["horizon"] == 0.5 and metrics["config"]["scenario"]["robot"] == "ur5"
    loop_record = json.loads((tmp_path / "mujoco" / "metrics.json").read_text())["config"]["control_loop"]
    assert loop_record == {"samples_taken": 501, "missed_samples": 0}
