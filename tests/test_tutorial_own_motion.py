"""experiments/tutorial_own_motion.py (the own-motion tutorial's code) in its short form."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_tutorial_runs_and_its_numbers_hold(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location(
        "tutorial_own_motion", REPO / "experiments" / "tutorial_own_motion.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    figure = tmp_path / "circle.png"
    out = module.main(tmp_path, quick=True, figure=figure)
    printed = capsys.readouterr().out
    assert max(out["joint"]["phases"][0]["max_abs_error"]) < 2e-3  # the tutorial's claim (CT's ZOH error)
    assert "waypoints: ruckig" in printed and "toppra" in printed
    retimed = out["waypoints"]["config"]["reference"]
    assert retimed["retiming"]["by"] == "toppra" and not out["waypoints"]["diverged"]
    assert out["cartesian"]["phases"][0]["ee_rms_error"] <= 2e-3
    assert out["rerun_exit"] == 0
    assert out["rerun"]["phases"] == out["cartesian"]["phases"]
    toml_run = json.loads((tmp_path / "toml" / "metrics.json").read_text())
    assert toml_run["config"]["horizon"] == 0.5  # the command line overrides the file's 1.0
    assert toml_run["config"]["reference"]["kind"] == "waypoints"
    assert toml_run["config"]["reference"]["max_acc"] == [3.0]
    assert figure.stat().st_size > 10_000
