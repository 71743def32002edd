"""The robot option balance_inertia: the smallest change that makes a link satisfy I1 + I2 >= I3."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from example_robot_data import robots_loader
from tolerances import assert_at_least, assert_within_rounding

from smnn_pin import Scenario, run
from smnn_pin.cli import main
from smnn_pin.exceptions import ConfigurationError, UnsupportedModelError
from smnn_pin.robot import (
    INERTIA_ROUNDING,
    InertiaBalancedWarning,
    example_robot_data_model,
    load_robot,
    rebuild_robot,
    robot_record,
)

HANDS = ("allegro_right_hand", "allegro_left_hand")
REPO = Path(__file__).resolve().parent.parent


def urdf_inertias(path: Path) -> dict[str, tuple[float, np.ndarray]]:
    """Each link's (mass, 3x3 inertia) read here from the URDF text, independently of the package."""
    import xml.etree.ElementTree as ET

    out = {}
    for link in ET.parse(path).getroot().iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        e = {
            k: float(inertial.find("inertia").get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        }
        J = np.array(
            [[e["ixx"], e["ixy"], e["ixz"]], [e["ixy"], e["iyy"], e["iyz"]], [e["ixz"], e["iyz"], e["izz"]]]
        )
        out[link.get("name")] = (float(inertial.find("mass").get("value")), J)
    return out


def violating(path: Path) -> list[str]:
    """Links whose principal moments break the triangle inequality beyond the rounding allowance."""
    out = []
    for name, (_, J) in urdf_inertias(path).items():
        a, b, c = np.linalg.eigvalsh(J)
        if a + b < c - INERTIA_ROUNDING * c:
            out.append(name)
    return out


@pytest.fixture(scope="module")
def hands():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InertiaBalancedWarning)
        return {name: load_robot(name, balance_inertia=True) for name in HANDS}


def test_without_the_option_a_hand_is_refused_naming_it():
    with pytest.raises(UnsupportedModelError) as err:
        load_robot("allegro_right_hand")
    text = str(err.value)
    assert "triangle inequality" in text and "--balance-inertia" in text and "\n" not in text


@pytest.mark.parametrize("name", HANDS)
def test_every_violating_link_is_balanced_listed_and_valid(hands, name):
    robot = hands[name]
    path = robot.urdf_path
    bad = violating(path)
    assert len(bad) == 4  # the three fingers' and the thumb's distal links, 19 to 20 % off
    assert [b.link for b in robot.balanced_inertia] == [n for n in urdf_inertias(path) if n in bad]
    given = urdf_inertias(path)
    for b in robot.balanced_inertia:
        J = given[b.link][1]
        a, c = np.linalg.eigvalsh(J), np.linalg.eigvalsh(b.inertia)
        scale = a.max()
        d = (a[2] - a[0] - a[1]) / 3
        # the triangle inequality holds: exactly on its boundary, to eigvalsh's rounding of a 3x3
        assert_at_least(c[0] + c[1] - c[2], 0.0, n=30, scale=scale)
        assert_within_rounding(c[0] + c[1], c[2], n=30, scale=scale)
        # each moment moved by d = (I3 - I1 - I2) / 3: the two smaller up, the largest down
        assert_within_rounding(c - a, [d, d, -d], n=30, scale=scale)
        assert_within_rounding(b.change, d, n=10, scale=scale)
        assert b.change > 0.06 * a[2]  # 20 % off: a third of it on each moment
        # the same principal axes and trace: J' = J + d (E - 2 u u^T), u the major axis
        u = np.linalg.eigh(J)[1][:, 2]
        assert_within_rounding(b.inertia, J + d * (np.eye(3) - 2 * np.outer(u, u)), n=30, scale=scale)
        record = b.to_dict()
        assert record["link"] == b.link and record["change_kg_m2"] == b.change


def test_the_change_is_the_smallest_valid_one(hands, rng):
    """Nearest in the Frobenius norm: no valid inertia (random ones around it) is closer to the URDF's."""
    robot = hands["allegro_right_hand"]
    given = urdf_inertias(robot.urdf_path)
    for b in robot.balanced_inertia:
        J = given[b.link][1]
        best = np.linalg.norm(b.inertia - J)
        scale = np.abs(J).max()
        mean = np.eye(3) * np.trace(J) / 3  # what MuJoCo's balanceinertia makes of it
        assert np.linalg.norm(mean - J) > 2 * best
        for _ in range(2000):
            moments = np.sort(np.linalg.eigvalsh(b.inertia) * (1 + rng.uniform(-0.3, 0.3, 3)))
            moments[2] = min(moments[2], moments[0] + moments[1])  # valid
            rot = (
                pin.exp3(rng.normal(scale=rng.choice([1e-3, 0.1, 1.0]), size=3))
                @ np.linalg.eigh(b.inertia)[1]
            )
            K = rot @ np.diag(moments) @ rot.T
            assert_at_least(np.linalg.norm(K - J), best, n=30, scale=scale)


def test_pinocchio_model_is_the_balanced_urdfs(write_urdf):
    """The change in the joint frame (rotated inertial frame, a fixed child merged) is the URDF's own."""

    def urdf(inertia: str) -> str:
        return f"""<?xml version="1.0"?>
<robot name="bad_link">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0.02 0" rpy="0.3 -0.2 0.7"/><mass value="2.0"/>
    <inertia {inertia}/></inertial></link>
  <link name="l1_tool"><inertial><origin xyz="0.05 0 0"/><mass value="0.3"/>
    <inertia ixx="3e-4" iyy="1e-4" izz="1.5e-4" ixy="2e-5" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0 0" rpy="0 0.4 0"/><mass value="1.0"/>
    <inertia ixx="0.001" iyy="0.004" izz="0.0065" ixy="0.0002" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/></joint>
  <joint name="fix" type="fixed"><parent link="l1"/><child link="l1_tool"/>
    <origin xyz="0.2 0 0" rpy="0 0 0.5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.25 0 0" rpy="0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="20" velocity="3"/></joint>
</robot>
"""

    bad = 'ixx="0.002" iyy="0.003" izz="0.0065" ixy="0.0003" ixz="-0.0001" iyz="0.0002"'
    path = write_urdf("bad_link", urdf(bad))
    with pytest.raises(UnsupportedModelError, match="--balance-inertia"):
        load_robot(path)
    with pytest.warns(InertiaBalancedWarning, match=r"l1 .*l1_tool .*l2 "):
        robot = load_robot(path, balance_inertia=True)
    # l1_tool sits on l1 by a rotated fixed joint: its change goes to j1's body, rotated
    assert [b.link for b in robot.balanced_inertia] == ["l1", "l1_tool", "l2"]

    def entries(J):
        return " ".join(
            f'{k}="{float(J[i, j])!r}"'
            for k, (i, j) in {
                "ixx": (0, 0),
                "iyy": (1, 1),
                "izz": (2, 2),
                "ixy": (0, 1),
                "ixz": (0, 2),
                "iyz": (1, 2),
            }.items()
        )

    text = urdf(entries(robot.balanced_inertia[0].inertia))
    l2 = 'ixx="0.001" iyy="0.004" izz="0.0065" ixy="0.0002" ixz="0" iyz="0"'
    text = text.replace(l2, entries(robot.balanced_inertia[2].inertia))
    tool = 'ixx="3e-4" iyy="1e-4" izz="1.5e-4" ixy="2e-5" ixz="0" iyz="0"'
    text = text.replace(tool, entries(robot.balanced_inertia[1].inertia))
    reference = load_robot(write_urdf("balanced_link", text))  # valid as written: no option needed
    assert reference.balanced_inertia == ()
    for j in range(1, robot.model.njoints):
        got, want = robot.model.inertias[j], reference.model.inertias[j]
        # the same 10 parameters, to the rounding of a few 3x3 products and the URDF's 17 digits
        assert_within_rounding(got.toDynamicParameters(), want.toDynamicParameters(), n=100, scale=0.1)
    q = np.array([0.3, -0.7])
    assert_within_rounding(robot.mass_matrix(q), reference.mass_matrix(q), n=100, scale=0.1)
    # MuJoCo compiles l2 exactly on the boundary I1 + I2 = I3 (no fixed child to fuse with it): its
    # exact check passes, and its M(q) is the nominal model's
    pytest.importorskip("mujoco")
    from smnn_pin.plants.mujoco import MujocoPlant

    plant = MujocoPlant(
        robot, None, {"integrator": "rk4", "contacts": "off", "limits": "off", "dynamics": "off"}
    )
    M = robot.mass_matrix(q)
    M = np.triu(M) + np.triu(M, 1).T
    assert_within_rounding(mujoco_mass_matrix(plant, q), M, n=100, scale=np.abs(M).max())


def mujoco_mass_matrix(plant, q):
    import mujoco as mj

    plant._set_state(q, np.zeros(plant.nv), plant.scratch)
    mj.mj_forward(plant.model, plant.scratch)
    full = np.zeros((plant.model.nv, plant.model.nv))
    mj.mj_fullM(plant.model, plant.scratch, full)
    out = np.zeros((plant.nv, plant.nv))
    out[np.ix_(plant.v_idx, plant.v_idx)] = full[np.ix_(plant.dofs, plant.dofs)]
    return out


def test_mujoco_plant_sees_the_nominal_models_balanced_inertias(hands, rng):
    pytest.importorskip("mujoco")
    from smnn_pin.plants.mujoco import MujocoPlant

    robot = hands["allegro_right_hand"]
    plant = MujocoPlant(
        robot, None, {"integrator": "rk4", "contacts": "off", "limits": "off", "dynamics": "off"}
    )
    assert plant.info["balanced_inertia"] == [b.link for b in robot.balanced_inertia]
    raw = example_robot_data_model(robots_loader.ROBOTS["allegro_right_hand"])[0]  # as the URDF gives it
    raw_data = raw.createData()
    for _ in range(3):
        q = rng.uniform(-0.4, 0.4, robot.nq)
        M = robot.mass_matrix(q)
        M = np.triu(M) + np.triu(M, 1).T
        scale = np.abs(M).max()
        # one spatial recursion each over 16 joints: 10 nv operations of numbers up to |M|
        assert_within_rounding(mujoco_mass_matrix(plant, q), M, n=160, scale=scale)
        unbalanced = pin.crba(raw, raw_data, q)
        unbalanced = np.triu(unbalanced) + np.triu(unbalanced, 1).T
        assert np.abs(unbalanced - M).max() > 1e6 * 160 * 2.2e-16 * scale  # the change is there


def test_a_urdf_that_needs_no_change_comes_out_bit_identical(ur5):
    balanced = load_robot("ur5", balance_inertia=True)
    assert balanced.balanced_inertia == () and balanced.balance_inertia
    for a, b in zip(balanced.model.inertias, ur5.model.inertias):
        np.testing.assert_array_equal(a.toDynamicParameters(), b.toDynamicParameters())  # untouched
    record = robot_record(balanced)
    assert record["balance_inertia"] is True and record["balanced_inertia"] == []
    assert robot_record(ur5)["balance_inertia"] is False
    sc = Scenario(robot="ur5", horizon=0.05, payload_time=None, disturbance_time=None)
    on, off = run(sc.with_(balance_inertia=True)), run(sc)
    np.testing.assert_array_equal(on.tau, off.tau)  # one process, one path: the same bits
    assert on.config["model"]["balanced_inertia"] == [] and on.config["scenario"]["balance_inertia"] is True


def test_old_records_rebuild_without_it(ur5):
    record = robot_record(ur5)
    for key in ("balance_inertia", "balanced_inertia"):
        record.pop(key)
    assert rebuild_robot(record).balance_inertia is False
    old = Scenario().to_dict()
    old.pop("balance_inertia")
    assert Scenario.from_dict(old).balance_inertia is False


def test_bad_values_are_refused(tmp_path, capsys):
    with pytest.raises(ConfigurationError, match="balance_inertia must be true or false, got 'yes'"):
        Scenario(balance_inertia="yes")
    with pytest.raises(ConfigurationError, match="balance_inertia must be True or False"):
        load_robot("ur5", balance_inertia=1)
    toml = tmp_path / "s.toml"
    toml.write_text('robot = "ur5"\nbalance-inertia = "yes"\n')
    assert main(["run", "--scenario", str(toml), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "balance-inertia" in err[0] and "true or false" in err[0]


def smnn_pin(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    code = "import sys; from smnn_pin.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=600
    )


def test_cli_runs_a_hand_lists_the_links_once_and_rerun_repeats_it(tmp_path):
    refused = smnn_pin(
        "run", "--robot", "allegro_right_hand", "--horizon", "0.02", "--out", str(tmp_path / "r")
    )
    assert refused.returncode == 2
    assert len(refused.stderr.strip().splitlines()) == 1 and "--balance-inertia" in refused.stderr
    toml = tmp_path / "hand.toml"
    toml.write_text('robot = "allegro_right_hand"\nbalance-inertia = true\nhorizon = 0.05\nno-plots = true\n')
    out = tmp_path / "run"
    done = smnn_pin("run", "--scenario", str(toml), "--out", str(out))
    assert done.returncode == 0, done.stderr
    links = ["link_3.0", "link_7.0", "link_11.0", "link_15.0"]
    lines = [line for line in done.stderr.splitlines() if "InertiaBalancedWarning" in line]
    assert len(lines) == 1 and all(f"{link} (" in lines[0] for link in links)  # once, every link
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"]["scenario"]["balance_inertia"] is True
    assert [b["link"] for b in metrics["config"]["model"]["balanced_inertia"]] == links
    assert not metrics["diverged"]
    again = smnn_pin("rerun", str(out), "--out", str(tmp_path / "again"), "--no-plots")
    assert again.returncode == 0, again.stderr
    rerun = json.loads((tmp_path / "again" / "metrics.json").read_text())
    assert rerun["config"]["scenario"]["balance_inertia"] is True
    assert rerun["config"]["model"]["balanced_inertia"] == metrics["config"]["model"]["balanced_inertia"]
    flag = smnn_pin(
        "run",
        "--robot",
        "allegro_left_hand",
        "--balance-inertia",
        "--horizon",
        "0.02",
        "--no-plots",
        "--out",
        str(tmp_path / "left"),
    )
    assert flag.returncode == 0, flag.stderr
    assert "InertiaBalancedWarning" in flag.stderr
