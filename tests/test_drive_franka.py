"""``smnn-pin drive franka`` against franka-sim on loopback (a simulated FCI, no robot).

Every test here owns its franka-sim server (its own process group, ended by its pid) or, for
"nothing listens", checks that none runs. libfranka's command port is fixed (1337), so the
tests of this module must not run in two workers at once: they live in this one module,
which ``pytest -n 2 --dist loadscope`` sends to one worker, one test after the other.

The franka-sim venv (``make franka-sim``, from ``requirements-franka-sim.lock``) is
part of the test setup; without it these tests fail, they do not skip. The server runs with its
physics in step with its states (:mod:`smnn_pin.interfaces.franka_sim_lockstep`), one 1 ms step per
state as on a real FCI; on a busy machine it then runs slower than the wall clock (recorded as
``cycles_per_wall_s``), and the tests judge the drive on the sim's own clock.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from smnn_pin.interfaces import FrankaSim, fr3_mjcf
from smnn_pin.interfaces.franka_sim import FR3_URDF, port_open
from smnn_pin.results import load_trajectory

#: The drive's common flags: franka-sim on this machine (no real-time kernel).
DRIVE = ["drive", "franka", "--host", "127.0.0.1", "--realtime", "ignore"]


def smnn_pin(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    """``smnn-pin ARGS`` in a fresh interpreter (its own signals, exit code and output)."""
    return subprocess.run(
        [sys.executable, "-u", "-m", "smnn_pin.cli", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def mjcf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FR3's MJCF, compiled offline from robots/fr3.urdf by the sim venv's MuJoCo."""
    return fr3_mjcf(tmp_path_factory.mktemp("fr3") / "fr3.xml")


@pytest.fixture
def sim(mjcf: Path, tmp_path: Path):
    """A franka-sim server with both enforcements, ended by its pid after the test."""
    server = FrankaSim(
        mjcf, ("--enforce-comm-constraints", "--enforce-motion-limits"), log=tmp_path / "sim.log"
    )
    server.start()
    pid = server.process.pid if server.process else None
    yield server
    server.stop()
    assert pid is not None
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)  # the whole group is gone
    assert not port_open("127.0.0.1"), "the franka-sim port is still open"


def sim_log(server: FrankaSim) -> str:
    return server.log.read_text(errors="replace")


#: The tracking error each controller must stay within on franka-sim, (max |e|, rms per phase) [rad].
#: The sinusoid's amplitude around franka-sim's start posture is 0.456 rad. On the nominal model,
#: in-process, both track to about 1e-4 rad rms (tests/test_interfaces.py). franka-sim's arm (its MJCF
#: compiled from the same URDF) adds the URDF's 0.2 N m of joint friction, which the nominal model has
#: not: the practical SMNN adapts to it (measured 1.0-1.8e-4 rms, 6.7e-4 max; bound 1 % of the
#: amplitude and 10x its rms), computed torque has no integral action and the wrist, driven with about
#: 1 N m, lags (measured 6.1e-3 rms, 7.5e-3 max; bounds 2.7x and 1.6x that). A controller that loses
#: the motion fails here or by the guard's stop (the practical SMNN sampled at a clock that was not
#: its plant's passed 0.05 rad within 0.25 s before the velocity guard stopped it).
BOUNDS = {"smnn:practical": (0.01, 2e-3), "ct": (0.02, 0.01)}


@pytest.mark.parametrize("controller", ["ct", "smnn:practical"])
def test_tracks_the_sinusoid_with_both_enforcements(sim: FrankaSim, tmp_path: Path, controller: str) -> None:
    out = tmp_path / "out"
    run = smnn_pin(*DRIVE, "--controller", controller, "--horizon", "5", "--out", str(out))
    assert run.returncode == 0, run.stdout + run.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    drive, interface = metrics["config"]["drive"], metrics["config"]["interface"]
    assert drive["stop"] is None and drive["signal"] is None
    assert interface["errors"] == ""  # no abort by the (simulated) FCI
    assert "aborted" not in sim_log(sim).lower()
    assert not metrics["diverged"] and "interrupted" not in metrics
    # all 5 s ran (a late cycle's skipped samples are absent; the last one is taken)
    result = load_trajectory(out)
    assert result.t[-1] == pytest.approx(5.0)
    assert interface["cycles"] >= 0.9 * 5001
    max_error, rms_error = BOUNDS[controller]
    for phase in metrics["phases"]:
        assert np.all(np.isfinite(phase["rms_error"])) and np.all(np.isfinite(phase["max_abs_error"]))
        assert max(phase["max_abs_error"]) < max_error, phase
        assert max(phase["rms_error"]) < rms_error, phase
    assert interface["control_command_success_rate"] is not None
    assert 0.0 < interface["control_command_success_rate"] <= 1.0
    # the sim's pace, recorded: its cycles per wall second (at most its 1 kHz, less on a busy machine)
    assert 0.0 < interface["cycles_per_wall_s"] < 1100.0
    assert (out / "reference.npz").is_file()
    figures = ["tracking.png", "torque.png"] + (["diagnostics.png"] if controller.startswith("smnn") else [])
    for name in figures:  # drawn as run draws them, after the motion
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert not list(out.glob("trajectory.parts"))  # the streamed record was closed into trajectory.npz


def test_a_users_csv_runs_after_a_move_from_where_the_arm_stands(sim: FrankaSim, tmp_path: Path) -> None:
    """A user's joint trajectory file (``--reference`` CSV, two of the seven joints named): the drive
    moves the arm from where franka-sim's arm stands to the file's first row, then tracks the file."""
    # joint1 and joint4 of FR3 from 0.1 / -2.0 rad, slow sinusoids well inside their limits (the
    # start posture franka-sim reports is elsewhere, so an approach move must come first)
    t = np.linspace(0.0, 3.2, 129)
    rows = np.column_stack([t, 0.1 + 0.2 * np.sin(np.pi * t / 2.0), -2.0 + 0.15 * (1.0 - np.cos(np.pi * t))])
    csv = tmp_path / "motion.csv"
    np.savetxt(csv, rows, delimiter=",", header="t,joint1,joint4", comments="", fmt="%.9f")
    out = tmp_path / "out"
    run = smnn_pin(*DRIVE, "--controller", "ct", "--reference", str(csv), "--horizon", "3", "--out", str(out))
    assert run.returncode == 0, run.stdout + run.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    drive, interface = metrics["config"]["drive"], metrics["config"]["interface"]
    assert drive["stop"] is None and interface["errors"] == ""
    assert "aborted" not in sim_log(sim).lower()
    assert drive["approach_s"] > 0.0  # the file does not start where the arm stands
    result = load_trajectory(out)
    names = list(metrics["config"]["model"]["joint_names"])
    j1, j4 = names.index("joint1"), names.index("joint4")
    # after the approach, the desired motion is the file's (a spline through its rows: at a row's
    # time it is the row, to rounding); the joints the file does not name hold where the arm stood
    k = int(np.searchsorted(result.t, drive["approach_s"] + 1.0 - 1e-9))
    assert result.t[k] == pytest.approx(drive["approach_s"] + 1.0)
    assert result.qm[k, j1] == pytest.approx(rows[40, 1], abs=1e-9)
    assert result.qm[k, j4] == pytest.approx(rows[40, 2], abs=1e-9)
    held = [j for j in range(7) if j not in (j1, j4)]
    assert np.allclose(result.qm[-1, held], np.asarray(drive["start_posture"])[held], atol=1e-12)
    max_error, _ = BOUNDS["ct"]
    for phase in metrics["phases"]:
        assert max(phase["max_abs_error"]) < max_error, phase


def test_ctrl_c_finishes_the_motion_and_saves(sim: FrankaSim, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-u",
            "-m",
            "smnn_pin.cli",
            *DRIVE,
            "--controller",
            "ct",
            "--horizon",
            "20",
            "--out",
            str(out),
            "--no-plots",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        lines = [proc.stdout.readline() for _ in range(3)]  # the plan: printed just before the motion
        assert "approach" in lines[2], lines
        deadline = time.monotonic() + 60
        while "Motion started" not in sim_log(sim) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # mid-motion
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stdout + stderr
    assert stderr.strip().count("\n") == 0 and "SIGINT" in stderr, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"]["drive"]["signal"] == signal.SIGINT
    assert "SIGINT" in metrics["config"]["drive"]["stop"]
    assert metrics["interrupted"]["signal"] == "SIGINT"  # the streamed record, closed over what ran
    result = load_trajectory(out)
    assert 0.05 < result.t[-1] < 19.0  # what ran, not the whole motion
    assert metrics["interrupted"]["t"] == pytest.approx(result.t[-1])
    assert not any((out / name).exists() for name in ("tracking.png", "torque.png", "diagnostics.png"))
    log = sim_log(sim)
    assert "Motion finished" in log  # motion_finished on the next cycle, then the arm holds
    assert "aborted" not in log.lower()


def test_dry_run_refuses_a_urdf_with_the_wrong_joint_count(sim: FrankaSim, tmp_path: Path) -> None:
    tree = ET.parse(FR3_URDF)
    for joint in tree.getroot().iter("joint"):
        if joint.get("name") == "joint7":
            joint.set("type", "fixed")
    six = tmp_path / "fr3_six.urdf"
    tree.write(six)
    out = tmp_path / "out"
    run = smnn_pin(*DRIVE, "--robot", str(six), "--dry-run", "--out", str(out))
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stderr.count("\n") == 1 and "has 6 joints" in run.stderr and "reports 7" in run.stderr
    assert not out.exists()  # a dry run writes nothing
    assert "Motion started" not in sim_log(sim)  # and sends nothing


def test_dry_run_prints_the_plan_and_sends_nothing(sim: FrankaSim, tmp_path: Path) -> None:
    out = tmp_path / "out"
    run = smnn_pin(*DRIVE, "--dry-run", "--horizon", "3", "--out", str(out))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "robot fr3 (7 joints)" in run.stdout and "found at q = " in run.stdout
    assert "3001 samples" in run.stdout and "nothing was sent" in run.stdout
    assert not out.exists()
    assert "Motion started" not in sim_log(sim)


def test_nothing_listening_exits_2_with_one_line(tmp_path: Path) -> None:
    assert not port_open("127.0.0.1"), "something listens on 127.0.0.1:1337: this test needs it closed"
    began = time.monotonic()
    run = smnn_pin(*DRIVE, "--connect-timeout", "2", "--out", str(tmp_path / "out"), timeout=60)
    elapsed = time.monotonic() - began
    assert run.returncode == 2, run.stdout + run.stderr
    assert run.stderr.count("\n") == 1 and "Cannot connect to a Franka FCI at 127.0.0.1:1337" in run.stderr
    assert "Traceback" not in run.stderr
    assert elapsed < 2.0 + 20.0  # the connect timeout, plus the interpreter's start on a loaded machine
