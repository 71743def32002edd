"""The sim-to-sim study and the zoo's plant axis (short runs; the study's numbers: docs/studies/mujoco.md)."""

from __future__ import annotations

import json

from tolerances import assert_within_rounding

from smnn_pin.cli import main
from smnn_pin.studies.sim_to_sim import main as sim_main
from smnn_pin.studies.sim_to_sim import rms_after


def test_rms_after_the_payload_weights_the_phases_by_their_length():
    row = {"phases": [[0.0, 2.0], [2.0, 6.0], [6.0, 10.0]], "rms_error": [9.0, 3.0, 4.0]}
    assert_within_rounding(
        rms_after(row), 12.5**0.5, n=4, scale=12.5**0.5
    )  # a weighted mean of squares, a sqrt
    assert rms_after({"phases": [[0.0, 2.0], [2.0, 3.0]], "rms_error": [1.0, None]}) is None


def test_the_study_pairs_each_run_with_its_mujoco_twin(tmp_path, capsys):
    out = tmp_path / "s2s"
    args = ["--robots", "two_link_wai2003", "--controllers", "ct,smc", "--cases", "2", "--horizon", "2.5"]
    assert sim_main([*args, "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "sim2sim.json").read_text())
    assert summary["settings"]["mujoco"]["options"]["integrator"] == "implicitfast"
    pairs = {p["controller"]: p for p in summary["pairs"]}
    assert sorted(pairs) == ["ct", "smc"]
    for pair in pairs.values():
        a, b = pair["pinocchio"]["rms_after"], pair["mujoco"]["rms_after"]
        assert pair["ratio"] == b / a and 0.2 < pair["ratio"] < 5  # the same arm, another simulator
        assert pair["pinocchio"]["substep"] == 1e-3 and pair["mujoco"]["substep"] == 1e-3
    rows = {(r["controller"], r["plant"]): r for r in summary["rows"]}
    assert (out / rows[("ct", "mujoco")]["run"] / "metrics.json").is_file()
    cfg = json.loads((out / rows[("ct", "mujoco")]["run"] / "metrics.json").read_text())["config"]
    assert cfg["scenario"]["plant"] == "mujoco" and cfg["scenario"]["torque_limit"] == "urdf"
    assert "| ct |" in (out / "sim2sim.md").read_text() and "| smc |" in capsys.readouterr().out


def test_the_zoo_takes_plants_and_refuses_unknown_ones(tmp_path, capsys):
    out = tmp_path / "zoo"
    args = ["zoo", "--robots", "two_link_wai2003", "--controllers", "ct,smc", "--cases", "1"]
    args += ["--horizon", "2.5", "--no-check", "--no-figures", "--quiet", "--jobs", "1"]
    assert main([*args, "--plants", "pinocchio,mujoco", "--out", str(out)]) == 0
    zoo = json.loads((out / "zoo.json").read_text())
    rows = {(r["controller"], r["plant"]): r for r in zoo["rows"]}
    assert rows[("ct", "mujoco")]["run"] == "runs/two_link_wai2003/case1/ct@mujoco"
    assert rows[("ct", "mujoco")]["status"] == "baseline"  # compared with CT on its own plant
    ratio = rows[("ct", "mujoco")]["rms_error"][1] / rows[("smc", "mujoco")]["rms_error"][1]
    assert_within_rounding(rows[("smc", "mujoco")]["vs_ct"][0], ratio, n=2, scale=ratio)  # one quotient
    assert "two_link_wai2003 (mujoco)" in (out / "zoo.md").read_text()
    assert zoo["settings"]["plants"] == ["pinocchio", "mujoco"]
    assert main([*args, "--plants", "bullet", "--out", str(tmp_path / "bad")]) == 2
    assert "plants must be among pinocchio, mujoco" in capsys.readouterr().err
