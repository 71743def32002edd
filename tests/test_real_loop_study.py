"""The real-loop study's tuned baselines (issue 30): tunes on that loop, recorded, read back, used.

Short horizons (2.5 s: the payload at 2 s is inside) and 2 trials keep each tune to a few runs.
"""

from __future__ import annotations

import json

import pytest

from smnn_pin import run
from smnn_pin.assembly import build
from smnn_pin.controllers.gains import read_gains
from smnn_pin.exceptions import ConfigurationError
from smnn_pin.metrics import compute_metrics
from smnn_pin.studies import real_loop
from smnn_pin.studies.real_loop import tunes as tunes_module
from smnn_pin.studies.zoo import table_row

HORIZON = 2.5


def test_a_tune_runs_on_the_study_loop_records_its_configuration_and_is_read_back(tmp_path, monkeypatch):
    job = ("ur5", "ur-rtde", "ct", HORIZON, 2, str(tmp_path))
    record = real_loop.run_tune(job)
    folder = real_loop.tune_folder(tmp_path, "ur5", "ur-rtde", "ct")
    saved = json.loads((folder / "tune.json").read_text())
    assert saved == json.loads(json.dumps(record))
    config = saved["config"]
    assert (config["trials"], config["cases"], config["seeds"]) == (2, [2], [0])
    base = config["base"]  # the study's own loop, for CT with its defaults under the tuned gains
    study = real_loop.base_scenario("ur5", "ur-rtde", 2, 0, HORIZON)
    assert base["controller"] == "ct" and base["controller_options"] == {}
    for key in (
        "delay",
        "ts",
        "torque_rate_limit",
        "plant_error",
        "armature",
        "sensor",
        "torque_limit",
        "substep",
    ):
        assert base[key] == json.loads(json.dumps(study.to_dict(), default=str))[key], key
    assert record["finished"] == 2
    controller, gains = read_gains(folder / "gains.toml")
    assert controller == "ct" and record["gains"] == gains
    assert record["options"] == ({} if record["defaults_won"] else {"lam": gains["lam"]})

    def no_tune(*args, **kwargs):
        raise AssertionError("a saved tune must be read, not run again")

    monkeypatch.setattr(tunes_module, "tune", no_tune)
    assert real_loop.run_tune(job) == saved
    with pytest.raises(ConfigurationError, match="other settings"):
        real_loop.run_tune(("ur5", "ur-rtde", "ct", HORIZON, 3, str(tmp_path)))


def test_the_tuned_columns_run_their_gains_and_a_failed_tune_says_so():
    setting = ("ur5", "ur-rtde", 2, 1, HORIZON)
    row = real_loop.run_setting(setting, {"ct-tuned": {"lam": 25.0}, "slotine-li-tuned": None})
    scenario = real_loop.base_scenario(*setting).with_(controller="ct", controller_options={"lam": 25.0})
    direct = run(scenario)
    assert row["ct-tuned"]["t_end"] == pytest.approx(HORIZON)
    assert row["ct-tuned"]["chattering"] != row["ct"]["chattering"]  # CT at lam 20 is another run
    again = table_row(compute_metrics(direct), build(scenario).robot.effort_limit.tolist())
    assert row["ct-tuned"]["chattering"] == again["chattering_ratio"]  # the same run, bit for bit
    assert row["slotine-li-tuned"] == {"error": "no trial of its tune met the constraints"}
    assert "x_ct-tuned" in row and row["x_slotine-li-tuned"] == [None, None]
    untuned = real_loop.run_setting(setting)
    assert "ct-tuned" not in untuned and "x_ct-tuned" not in untuned


def test_the_goal_counts_the_judged_seeds_only():
    rows = [
        {"interface": "ur-rtde", "case": 2, "robot": "ur5", "seed": 0, "x_ct-tuned": [0.5, 0.5]},
        {"interface": "ur-rtde", "case": 2, "robot": "ur5", "seed": 1, "x_ct-tuned": [3.0, 0.9]},
        {"interface": "ur-rtde", "case": 2, "robot": "ur5", "seed": 2, "x_ct-tuned": [3.0, 2.0]},
    ]
    goal = real_loop.goal_rows(rows)
    assert (goal["judged"], goal["met"]) == (2, 1)
    assert [r["seed"] for r in goal["missed"]] == [1]
