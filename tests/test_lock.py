"""The locked install: requirements.lock pins every requirement ``make`` installs; the venv has those pins.

``make`` installs ``-r requirements.lock`` and then the project with ``--no-deps``, so a requirement
added to pyproject.toml without ``make lock`` would be missing from a fresh machine's venv. These
tests fail on that, and on a venv whose versions drifted from the lock.
"""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

from packaging.markers import Marker

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"


def _name(requirement: str) -> str:
    """PEP 503 normalised project name of a requirement string ('dask[distributed]>=2024.1' -> 'dask')."""
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert match, requirement
    return re.sub(r"[-_.]+", "-", match.group(1)).lower()


def _make_extras() -> list[str]:
    """The extras the Makefile installs and locks (its EXTRAS line)."""
    makefile = (ROOT / "Makefile").read_text()
    match = re.search(r"^EXTRAS\s*:=\s*(.+)$", makefile, flags=re.M)
    assert match, "Makefile has no EXTRAS line"
    return match.group(1).split()


def _locked() -> dict[str, list[str]]:
    """Name -> pinned versions in the lock (a name may be pinned once per Python-version marker)."""
    pins: dict[str, list[str]] = {}
    for line in LOCK.read_text().splitlines():
        if not line or line[0] in "# ":
            continue
        match = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;]+)", line)
        assert match, f"lock line is not a pin: {line!r}"
        pins.setdefault(_name(match.group(1)), []).append(match.group(2))
    return pins


def _requirements() -> list[str]:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    project = pyproject["project"]
    # The runtime requirements live in [tool.smnn_pin] (setup.py pins pin to the build's version).
    reqs = [pyproject["tool"]["smnn_pin"]["pin"], *pyproject["tool"]["smnn_pin"]["dependencies"]]
    for extra in _make_extras():
        reqs += project["optional-dependencies"][extra]
    return reqs


def test_every_requirement_is_pinned_in_the_lock():
    pins = _locked()
    missing = sorted({_name(r) for r in _requirements()} - set(pins))
    assert not missing, f"pyproject.toml requirements not in requirements.lock (run `make lock`): {missing}"


def test_the_lock_pins_its_own_tools():
    # pip, the build backend and uv are locked too, so that `make` installs nothing unpinned.
    pins = _locked()
    for tool in ("pip", "setuptools", "wheel", "uv"):
        assert tool in pins


def test_the_venv_has_the_locked_versions():
    # Holds for a venv made by `make` (CI's fresh clone); fails after a hand install of another version.
    wrong = []
    for line in LOCK.read_text().splitlines():
        if not line or line[0] in "# ":
            continue
        pin, _, marker = line.partition(";")
        if marker.strip() and not Marker(marker.strip()).evaluate():
            continue  # another platform's or Python's pin
        name, version = pin.strip().split("==")
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed = "missing"
        if installed != version:
            wrong.append(f"{name}: locked {version}, installed {installed}")
    assert not wrong, wrong
