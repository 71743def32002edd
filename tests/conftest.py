"""Shared fixtures: robots loaded once per module, tiny URDFs, figure clean-up, headless Chromium."""

from __future__ import annotations

import math
import os
import shutil
import signal
import sys
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from smnn_pin.robot import Robot, load_robot

# A suite started in the background of a non-interactive shell (`nohup`, `cmd &`) inherits SIGINT
# ignored, and so does every command it starts: Python keeps an ignored SIGINT ignored, so Ctrl-C
# would not reach them. The tests that press Ctrl-C start their commands as a terminal does, with
# SIGINT at its default: a handler set here is reset to the default in each child at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: Inertial block of a unit-ish link, reused by the tiny URDFs below.
_INERTIAL = (
    "<inertial><origin xyz='{x} 0 0'/><mass value='{m}'/>"
    "<inertia ixx='0.01' ixy='0' ixz='0' iyy='0.01' iyz='0' izz='0.01'/></inertial>"
)


def _link(name: str, mass: float = 1.0, x: float = 0.5) -> str:
    """URDF text of a link with a small inertia and its centre of mass at (x, 0, 0)."""
    return f"<link name='{name}'>{_INERTIAL.format(x=x, m=mass)}</link>"


def _joint(name: str, kind: str, parent: str, child: str, extra: str = "") -> str:
    """URDF text of a joint about y, at the parent's origin."""
    return (
        f"<joint name='{name}' type='{kind}'><parent link='{parent}'/><child link='{child}'/>"
        f"<axis xyz='0 1 0'/>{extra}</joint>"
    )


def _robot_xml(name: str, *parts: str) -> str:
    """A whole URDF document."""
    return f"<?xml version='1.0'?><robot name='{name}'><link name='base'/>{''.join(parts)}</robot>"


@pytest.fixture
def write_urdf(tmp_path: Path) -> Callable[[str, str], Path]:
    """Write URDF text into ``tmp_path/<name>.urdf`` and return the path."""

    def write(name: str, text: str) -> Path:
        path = tmp_path / f"{name}.urdf"
        path.write_text(text)
        return path

    return write


@pytest.fixture
def continuous_urdf(write_urdf: Callable[[str, str], Path]) -> Path:
    """A one-link pendulum on a continuous joint (Pinocchio: nq = 2, nv = 1)."""
    text = _robot_xml(
        "pendulum_continuous",
        _link("bob", 1.0, 0.5),
        _joint("spin", "continuous", "base", "bob", "<limit effort='10' velocity='10'/>"),
    )
    return write_urdf("pendulum_continuous", text)


@pytest.fixture(scope="module")
def two_link() -> Robot:
    """The paper's arm, loaded once per test module (tests must not mutate it)."""
    return load_robot("two_link_wai2003")


@pytest.fixture(scope="module")
def ur5() -> Robot:
    """UR5 from example-robot-data (offline), loaded once per test module."""
    return load_robot("ur5")


@pytest.fixture(scope="session")
def paper_ct_result():
    """Computed torque on the paper's Case 1 (sinusoid, 10 s), run once per test process."""
    from smnn_pin import Scenario, run

    return run(Scenario())


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, fresh per test."""
    return np.random.default_rng(20030425)


@pytest.fixture(autouse=True)
def close_figures():
    """Close every matplotlib figure a test opened (only if pyplot was imported)."""
    yield
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


def assert_same_rows(a, b):
    """Two sweep tables are equal row for row (wall time aside; NaN equals NaN). Tests import it.

    Bit for bit: both tables come from this machine, the same code and the same libraries in this
    test run (some rows from worker processes spawned with this environment), so equal bits are
    the project's determinism on one machine; a stored table or another machine's never is.
    """
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        ra = {k: v for k, v in ra.items() if k != "wall_time_s"}
        rb = {k: v for k, v in rb.items() if k != "wall_time_s"}
        assert ra.keys() == rb.keys()
        for key in ra:
            x, y = ra[key], rb[key]
            if isinstance(x, float) and math.isnan(x):
                assert isinstance(y, float) and math.isnan(y), (ra.get("run"), key)
            else:
                assert x == y, (ra.get("run"), key, x, y)


# Headless Chromium for the browser tests: Debian's `chromium` driven by playwright (never
# `playwright install`).
CHROMIUM = os.environ.get("CHROMIUM", shutil.which("chromium") or "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--no-first-run",
]


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium per test module."""
    if not Path(CHROMIUM).is_file():
        pytest.fail(f"headless Chromium not found at {CHROMIUM}: apt-get install -y chromium (see .ci/run)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()
