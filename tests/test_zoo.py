"""Robot zoo (issue 6): the rule's SMNN beats CT after the payload; table = trajectories; own URDFs."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest
from tolerances import assert_within_rounding

from smnn_pin import Scenario, cli, run
from smnn_pin.assembly import build
from smnn_pin.controllers import REGISTRY, make_controller
from smnn_pin.controllers.rbf import RBFEval
from smnn_pin.controllers.smnn import PAPER_ETA, adaptation_rates
from smnn_pin.controllers.weighted import WeightedNN, WeightedSMNN, inertia_weights
from smnn_pin.exceptions import ConfigurationError, URDFError
from smnn_pin.metrics import compute_metrics
from smnn_pin.references import RefSample
from smnn_pin.results import load_trajectory
from smnn_pin.robot import load_robot
from smnn_pin.studies.zoo import (
    STIFFNESS_MARGIN,
    ZOO_TS,
    format_table,
    plant_substep,
    rule_options,
    run_zoo,
    table_row,
    zoo_controller,
    zoo_robot,
)

#: Three arms where the paper's single eps is stretched most (last wrist 1e-3 to 1e-4 kg m^2 at home).
ROBOTS = ("ur10", "xarm7", "kinova")
HORIZON = 4.0  # covers [0, 2) nominal and [2, 4] with the payload


def _run_test_zoo(out: Path) -> dict:
    return run_zoo(
        out,
        robots=[zoo_robot(n) for n in ROBOTS],
        controllers=[zoo_controller(k) for k in ("ct", "smnn", "smnn-rule")],
        cases=(1, 2),
        horizon=HORIZON,
        workers=2,
        figures=True,
        check=False,
        progress=False,
    )


@pytest.fixture(scope="module")
def zoo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """Cases 1 and 2, 4 s, CT / paper SMNN / rule SMNN on the three arms, two workers.

    Computed once: ``make test`` runs pytest-xdist with ``--dist loadscope``, which keeps
    a module's tests on one worker.
    """
    out = tmp_path_factory.mktemp("zoo")
    return out, _run_test_zoo(out)


def _row(summary: dict, robot: str, case: int, controller: str) -> dict:
    (row,) = [
        r for r in summary["rows"] if (r["robot"], r["case"], r["controller"]) == (robot, case, controller)
    ]
    return row


def _ratio_after_payload(summary: dict, robot: str, case: int, controller: str) -> float:
    ct, mine = _row(summary, robot, case, "ct"), _row(summary, robot, case, controller)
    assert mine["phases"][1] == [2.0, HORIZON]
    return ct["rms_error"][1] / mine["rms_error"][1]


# --------------------------------------------------------------------- the rule
@pytest.mark.parametrize("robot", ROBOTS)
def test_rule_smnn_beats_ct_after_payload_case1(zoo, robot):
    """Seen (seed 0): CT RMS / rule-SMNN RMS on [2, 4] s = 15 (ur10), 15 (xarm7), 6.1 (kinova)."""
    _, summary = zoo
    rule = _row(summary, robot, 1, "smnn-rule")
    assert not rule["diverged"], rule["status"]
    ratio = _ratio_after_payload(summary, robot, 1, "smnn-rule")
    assert ratio > 5.0, f"{robot} Case 1: CT RMS / rule SMNN RMS on [2, 4] s = {ratio:.3g} (expected > 5)"
    assert rule["status"] == "beats CT"


@pytest.mark.parametrize("robot", ROBOTS)
def test_rule_smnn_beats_ct_after_payload_case2(zoo, robot):
    """With friction too. Seen: 1.36 (ur10), 1.06 (xarm7: its 1.4e-4 kg m^2 wrist), 36 (kinova)."""
    _, summary = zoo
    rule = _row(summary, robot, 2, "smnn-rule")
    assert not rule["diverged"], rule["status"]
    ratio = _ratio_after_payload(summary, robot, 2, "smnn-rule")
    assert ratio > 1.0, f"{robot} Case 2: CT RMS / rule SMNN RMS on [2, 4] s = {ratio:.3g} (expected > 1)"


@pytest.mark.parametrize("robot", ["ur10", "xarm7"])
def test_paper_gains_lose_to_ct_in_case2(zoo, robot):
    """Why the rule exists: a light wrist drives the paper's single eps up for every joint.

    Seen: CT RMS / paper-SMNN RMS on [2, 4] s = 0.97 (ur10), 0.59 (xarm7); eps(4 s) is 250 and 88
    times the rule's.
    """
    _, summary = zoo
    paper, rule = _row(summary, robot, 2, "smnn"), _row(summary, robot, 2, "smnn-rule")
    ratio = _ratio_after_payload(summary, robot, 2, "smnn")
    assert ratio < 1.0, f"{robot}: paper-gain SMNN now beats CT in Case 2 (ratio {ratio:.3g})"
    assert paper["status"] == "loses to CT"
    assert paper["eps_final"] > 50 * rule["eps_final"]


def test_zoo_rows_equal_metrics_recomputed_from_trajectories(zoo):
    out, summary = zoo
    limits = {r["name"]: r["effort_limit"] for r in summary["robots"]}
    assert len(summary["rows"]) == 18
    text = (out / "zoo.md").read_text()
    for row in summary["rows"]:
        result = load_trajectory(out / row["run"])
        again = table_row(compute_metrics(result), limits[row["robot"]])
        for key, value in again.items():
            assert row[key] == value, f"{row['robot']} {row['controller']}: {key} {row[key]} != {value}"
        # The markdown line shows the same numbers (its formatting of the recomputed row).
        line = format_table([{**row, **again}]).splitlines()[-1]
        assert line in text


def test_zoo_writes_one_tracking_figure_per_robot(zoo):
    out, summary = zoo
    for robot in ROBOTS:
        png = out / "figures" / f"{robot}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 20_000
    assert {r["figure"] for r in summary["rows"] if "figure" in r} == {f"figures/{r}.png" for r in ROBOTS}


# ------------------------------------------------------------- weighted law
def test_weighted_smnn_with_unit_weights_is_the_literal_law():
    sc = Scenario(robot="two_link_wai2003", controller="smnn", horizon=0.5, substep=1e-3, case=2)
    literal = run(sc)
    weighted = run(sc.with_(controller="smnn:weighted", controller_options={"weights": 1.0}))
    # same process, and unit weights only multiply by 1.0 (exact): bit for bit
    for name in ("q", "v", "tau"):
        np.testing.assert_array_equal(getattr(weighted, name), getattr(literal, name))
    for name in literal.logs:
        np.testing.assert_array_equal(weighted.logs[name], literal.logs[name])


def test_weighted_laws_make_the_lyapunov_cross_terms_cancel(ur5, rng):
    """La = 1/2 S^T D S + ...: the W law cancels (D S)^T W~ Q; relay and eps law pair as eps ||D^1/2 S||_1."""
    d = rng.uniform(0.01, 1.0, ur5.nv)
    ctrl = make_controller("smnn:weighted", ur5, weights=d)
    ctrl.eps[:] = 3.0
    s_vec, e = rng.normal(size=ur5.nv), rng.normal(size=ur5.nv)
    sw = ctrl.sliding_surface(e[None], (s_vec - 2 * 12.0 * e)[None])[0]  # int e = 0: S = e' + 2 lam e = s_vec
    # S = e' + 2 lam e from e' and e, then weighted: a few roundings of |e'| + 24 |e|
    s_scale = np.abs(s_vec - 24.0 * e).max() + 24.0 * np.abs(e).max()
    assert_within_rounding(sw, d * s_vec, n=4, scale=s_scale)
    ev = ctrl.net.evaluate(e)
    evb = RBFEval(*(a[None] for a in ev))
    d_w = adaptation_rates(sw[None], e[None], ctrl.W, evb, ctrl.eta[None])[0][0]
    w_tilde = rng.normal(size=d_w.shape)
    # sums of nv x k products both ways, on their absolute size
    k = ev.q.size
    abs_size = np.abs(d * s_vec) @ (np.abs(w_tilde) @ np.abs(ev.q))
    lhs = np.trace(w_tilde.T @ d_w) / ctrl.eta[0]
    assert_within_rounding(lhs, (d * s_vec) @ (w_tilde @ ev.q), n=2 * ur5.nv * k, scale=abs_size)
    l1 = np.abs(np.sqrt(d) * s_vec).sum()
    us = ctrl.robust_term(sw[None])[0]
    # sums of nv terms (a sqrt each): S^T D Us = eps ||D^1/2 S||_1, eps' / eta5 = ||D^1/2 S||_1
    assert_within_rounding(s_vec @ (d * us), 3.0 * l1, n=4 * ur5.nv, scale=3.0 * l1)
    assert_within_rounding(ctrl.eps_rate(sw[None])[0] / ctrl.eta[4], l1, n=4 * ur5.nv, scale=l1)


def test_weighted_smnn_logs_the_unweighted_s(ur5):
    ctrl = make_controller("smnn:weighted", ur5)
    q = ur5.q_home
    ref = RefSample(q, q + 0.01, np.full(6, 0.1), np.zeros(6))
    ctrl.compute(0.0, q[None], np.zeros((1, 6)), RefSample(*(a[None] for a in ref)))
    logs = ctrl.log_values(ctrl.log_shapes())
    # e' + 2 lam e, int e = 0 (e = 0.01 from q + 0.01 - q: rounding on |q|)
    scale = np.abs(q).max() * 24.0 + 0.34
    assert_within_rounding(logs["S"][0], 0.1 + 2 * 12.0 * 0.01, n=4, scale=scale)


def test_inertia_weights_and_rule_options(ur5):
    d = inertia_weights(ur5)
    m = np.diag(ur5.mass_matrix(ur5.q_home))
    assert_within_rounding(d, m / m.max(), n=2, scale=1.0)  # a quotient of the same CRBA's diagonal
    assert d.max() == 1.0 and d.min() > 0  # x / x is exactly 1
    assert rule_options(ur5) == {"weights": d.tolist()}
    assert isinstance(make_controller("nn:weighted", ur5), WeightedNN)
    assert REGISTRY["smnn:weighted"] is WeightedSMNN
    cfg = make_controller("smnn:weighted", ur5).config()
    assert cfg["weights"] == d.tolist() and cfg["eta"] == list(PAPER_ETA) and cfg["lam"] == [12.0] * 6


def test_weighted_smnn_refuses_bad_weights(ur5):
    with pytest.raises(ConfigurationError, match=r"weights must be > 0, got \[0.0, 1.0"):
        make_controller("smnn:weighted", ur5, weights=[0.0, 1, 1, 1, 1, 1])
    with pytest.raises(ConfigurationError, match=r"Expected weights to have shape"):
        make_controller("smnn:weighted", ur5, weights=[1.0, 1.0])


# --------------------------------------------------------------- plant step
def test_plant_step_rule_bounds_friction_stiffness_and_divides_ts():
    built = build(Scenario(robot="ur10", case=2))
    b = built.plant.friction.viscous
    h = plant_substep(built.robot, b)
    m = built.robot.mass_matrix(built.robot.q_home)
    lam = np.max(np.linalg.eigvals(np.linalg.solve(m, np.diag(b))).real)
    n = round(ZOO_TS / h)
    assert_within_rounding(n * h, ZOO_TS, n=2, scale=ZOO_TS)  # h = Ts / n, times n
    assert n > 1
    assert h * lam <= STIFFNESS_MARGIN < ZOO_TS / (n - 1) * lam
    assert plant_substep(built.robot, None) == ZOO_TS


def test_ur10_case2_needs_the_finer_plant_step():
    """At h = 1 ms RK4 is unstable on UR10's friction-loaded wrist (h lam = 5.5): refused before it runs."""
    from smnn_pin.exceptions import ConfigurationError

    sc = Scenario(robot="ur10", controller="ct", case=2, horizon=1.0, substep=1e-3)
    with pytest.raises(ConfigurationError, match=r"too stiff for the RK4 step h = 0.001 s on joint\(s\) wr"):
        build(sc)
    built = build(sc, check_step=False)
    h = plant_substep(built.robot, built.plant.friction.viscous)
    assert not run(sc.with_(substep=h)).diverged


# ----------------------------------------------------------------- own URDF
#: The tutorial's 3-joint arm (yaw, pitch and a prismatic slide, with cylinder, box and mesh
#: visuals) and its mesh, from their one home: ``experiments/tutorial_own_urdf.py``.
_TUTORIAL = runpy.run_path(str(Path(__file__).resolve().parents[1] / "experiments" / "tutorial_own_urdf.py"))
_STL = _TUTORIAL["TIP_STL"]


def _arm_urdf(mesh: str) -> str:
    return _TUTORIAL["ARM_URDF"].replace("../meshes/tip.stl", mesh)


@pytest.fixture
def own_arm(tmp_path: Path) -> Path:
    """``tmp_path/my_arm/urdf/my_arm.urdf`` with a mesh at ``my_arm/meshes/tip.stl`` (relative URI)."""
    return _TUTORIAL["write_arm"](tmp_path)


def test_own_urdf_loads_simulates_and_animates(own_arm, tmp_path):
    robot = load_robot(own_arm)
    assert robot.nv == 3 and robot.joint_types[2] == "JointModelPX" and robot.end_effector == "tool"
    assert len(robot.visual_model().geometryObjects) == 3
    result = run(Scenario(robot=str(own_arm), controller="ct", horizon=2.5, substep=1e-3))
    assert not result.diverged
    metrics = compute_metrics(result)
    assert max(metrics["phases"][0]["rms_error"]) < 1e-3  # exact model before the payload
    from smnn_pin.viz import export_html

    page = export_html(result, tmp_path / "my_arm.html", robot)
    text = page.read_text()
    assert page.stat().st_size > 50_000 and "<html" in text.lower() and "meshcat" in text.lower()


def test_cli_run_on_own_urdf_with_animation(own_arm, tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(
        ["run", "--robot", str(own_arm), "--controller", "smnn:weighted", "--horizon", "2.5",
         "--substep", "1e-3", "--animate", "html", "--out", str(out)]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    assert (out / "metrics.json").is_file() and (out / "animation.html").stat().st_size > 50_000
    assert load_trajectory(out).config["controller"]["name"] == "smnn:weighted"


def test_own_urdf_package_uris_resolve_via_package_dir(tmp_path):
    pkg = tmp_path / "ws" / "my_arm"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "tip.stl").write_text(_STL)
    away = tmp_path / "elsewhere" / "my_arm.urdf"  # the URDF is not inside its package
    away.parent.mkdir()
    away.write_text(_arm_urdf("package://my_arm/meshes/tip.stl"))
    with pytest.raises(URDFError, match=r"package://my_arm/meshes/tip.stl could not be found.*--package-dir"):
        load_robot(away).visual_model()
    robot = load_robot(away, package_dirs=[tmp_path / "ws"])
    assert str(pkg / "meshes" / "tip.stl") in [g.meshPath for g in robot.visual_model().geometryObjects]
    inside = pkg / "urdf" / "my_arm.urdf"  # the usual layout needs no --package-dir
    inside.parent.mkdir()
    inside.write_text(away.read_text())
    assert len(load_robot(inside).visual_model().geometryObjects) == 3


# ---------------------------------------------------------------------- CLI
def test_cli_zoo_writes_table_and_json(tmp_path, capsys):
    out = tmp_path / "zoo"
    flags = "--controllers ct,smnn-rule --cases 1 --horizon 2.5 --jobs 1 --no-check --no-figures --quiet"
    argv = ["zoo", "--robots", "two_link_wai2003", *flags.split(), "--out", str(out)]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "| two_link_wai2003 | 1 |" in printed and "beats CT" in printed
    assert (out / "zoo.md").is_file() and (out / "zoo.json").is_file()


def test_cli_zoo_unknown_robot_lists_the_valid_names(tmp_path, capsys):
    assert cli.main(["zoo", "--robots", "ur55", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert 'Robot "ur55" is neither' in err and "ur5" in err and "two_link_wai2003" in err
