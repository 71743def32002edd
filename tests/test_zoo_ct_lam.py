"""The zoo's CT column at the practical SMNN's lam (issue 30, "fair comparisons everywhere").

Its lam is what the practical rule gives for the arm; the practical SMNN's row carries its ratio
to that column, and the field table names that CT's lam. The runs: the paper's arm, Case 1,
2.5 s, one process.
"""

from __future__ import annotations

import json

import pytest

from smnn_pin.controllers import practical_rule
from smnn_pin.studies.zoo import (
    CONTROLLERS,
    ZOO_TS,
    ZooJob,
    format_markdown,
    job_scenario,
    nominal_robot,
    run_zoo,
    zoo_controller,
    zoo_robot,
)

ARM = "two_link_wai2003"


@pytest.mark.parametrize(("robot", "limit"), [("ur5", "urdf"), ("xarm7", "urdf"), ("ur10", None)])
def test_ct_lam_column_runs_ct_at_the_practical_rules_lam(robot, limit):
    entry = zoo_robot(robot)
    job = ZooJob(entry, zoo_controller("ct-lam"), 1, 4.0, torque_limit=limit)
    sc = job_scenario(job, ZOO_TS)
    rule = practical_rule(nominal_robot(entry), "urdf" if limit is None else limit, ts=ZOO_TS)
    assert sc.controller == "ct"
    assert sc.controller_options == {"lam": rule["lam"]}  # the same min(g / 5, 0.06 / Ts), bit for bit
    assert rule["lam"] != 12.0  # not the paper's lam of the other CT column
    assert "ct-lam" in [c.key for c in CONTROLLERS]


def test_zoo_practical_row_has_its_ratio_to_ct_at_its_lam(tmp_path):
    out = tmp_path / "zoo"
    columns = [zoo_controller(k) for k in ("ct", "ct-lam", "practical")]
    quick = {"cases": (1,), "horizon": 2.5, "workers": 1, "figures": False, "check": False, "progress": False}
    summary = run_zoo(out, robots=[zoo_robot(ARM)], controllers=columns, torque_limit="urdf", **quick)
    rows = {r["controller"]: r for r in json.loads((out / "zoo.json").read_text())["rows"]}
    fair, mine = rows["ct-lam"], rows["practical"]
    rule = practical_rule(nominal_robot(zoo_robot(ARM)), "urdf", ts=ZOO_TS)
    assert fair["lam"] == rule["lam"]
    assert fair["gains"] == f"lam = {rule['lam']:.3g} (the practical SMNN's)"
    assert fair["rms_error"] != rows["ct"]["rms_error"]  # another lam, another run
    (ratio,) = mine["vs_ct_lam"]  # one phase after the payload: [2, 2.5]
    assert ratio == fair["rms_error"][1] / mine["rms_error"][1]
    assert "vs_ct_lam" not in fair
    md = format_markdown(summary)
    assert f"CT (lam {rule['lam']:.3g}, the practical SMNN's)" in md
    assert "vs CT at the practical SMNN's lam" in md and "status (vs CT at lam 12)" in md
