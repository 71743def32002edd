"""The ``smnn-pin run`` command: files written, summary, clear errors with exit code 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smnn_pin.cli import main

NPZ_KEYS = {"t", "q", "v", "qd", "qm", "dqm", "ddqm", "e", "tau", "tau_cmd", "config", "events", "meta"}


def test_run_writes_metrics_and_trajectory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--horizon", "1", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("config", "phases", "rms_torque", "chattering", "diverged", "wall_time_s"):
        assert key in metrics
    assert metrics["diverged"] is False
    # Horizon 1 s: the payload (2 s) and TL (6 s) never happen, one closed phase.
    assert [(p["t0"], p["t1"]) for p in metrics["phases"]] == [(0.0, 1.0)]
    phase = metrics["phases"][0]
    assert len(phase["rms_error"]) == len(phase["max_abs_error"]) == 2
    assert max(phase["max_abs_error"]) < 5e-3  # CT's zero-order-hold error at Ts = 1 ms (a modelling bound)
    cfg = metrics["config"]
    assert (cfg["robot"], cfg["controller"]["name"], cfg["case"], cfg["seed"]) == (
        "two_link_wai2003",
        "ct",
        1,
        0,
    )
    assert (cfg["ts"], cfg["substep"], cfg["horizon"]) == (1e-3, 1e-4, 1.0)
    with np.load(out / "trajectory.npz") as data:
        assert NPZ_KEYS <= set(data.files)
        assert data["q"].shape == (1001, 2)
        # e is this very subtraction, saved and loaded: exact
        np.testing.assert_array_equal(data["e"], data["qm"] - data["q"])
    printed = capsys.readouterr().out
    assert printed.startswith("robot two_link_wai2003  controller ct  Ts 0.001 s  h 0.0001 s")
    assert f"wrote {out / 'metrics.json'} and {out / 'trajectory.npz'}" in printed


def test_run_flags_reach_the_configuration(tmp_path):
    out = tmp_path / "pd"
    args = ["run", "--controller", "pd", "--lam", "10,8", "--case", "2", "--reference", "triangle"]
    args += ["--horizon", "0.5", "--ts", "0.002", "--substep", "0.001", "--torque-limit", "80,40"]
    assert main([*args, "--out", str(out)]) == 0
    cfg = json.loads((out / "metrics.json").read_text())["config"]
    assert cfg["controller"]["name"] == "pd"
    assert cfg["case"] == 2
    assert cfg["plant"]["friction"] == {"viscous": [12.0, 12.0], "coulomb": [0.5, 0.5]}
    assert cfg["plant"]["torque_limit"] == [80.0, 40.0]
    assert cfg["reference"]["command"]["kind"] == "triangle"
    assert (cfg["ts"], cfg["substep"]) == (0.002, 0.001)


def test_unknown_robot_is_a_clear_error(tmp_path, capsys):
    code = main(["run", "--robot", "no_such_robot", "--horizon", "1", "--out", str(tmp_path)])
    assert code == 2
    captured = capsys.readouterr()
    assert captured.err.startswith('smnn-pin: error: Robot "no_such_robot" is neither a URDF file')
    assert "Valid names: " in captured.err and "two_link_wai2003" in captured.err and "ur5" in captured.err
    assert "Traceback" not in captured.err
    assert not (tmp_path / "metrics.json").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--controller", "lqr"], 'Unknown controller "lqr"; valid controllers: ['),
        (["--torque-limit", "-3"], "torque limit must be > 0, got [-3.0, -3.0]"),
        (["--ts", "0.00015"], "ts = 0.00015 s must be an integer multiple of substep = 0.0001 s"),
        (["--lam", "1,2,3"], "Expected lam to have shape () or (2,) but got (3,)"),
        (["--robot", "missing.urdf"], "URDF "),
    ],
)
def test_bad_inputs_exit_2_with_the_message(tmp_path, capsys, args, message):
    assert main(["run", *args, "--horizon", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("smnn-pin: error: " + message)
    assert "Traceback" not in err


def test_malformed_torque_limit_is_an_argparse_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--torque-limit", "lots", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --torque-limit: expected \"urdf\" or comma-separated numbers, got 'lots'" in err
    assert "Traceback" not in err
