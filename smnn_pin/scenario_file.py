"""``smnn-pin run --scenario FILE.toml``: the run flags from a TOML file.

Keys are the flag names (``torque-limit`` or ``torque_limit``), values of the
flag's type: ``robot = "ur5"``, ``horizon = 3.0``, ``lock = ["j1"]``,
``lam = [12, 12]`` or ``lam = 12``, ``no-payload = true``. The file's values become
the parser's defaults, so flags given on the command line override them. Relative
file paths in the file (``waypoints``, ``cartesian``, a ``reference`` file, a ``robot``
URDF, ``package-dir``) are relative to the TOML file's folder.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path
from typing import Any

from .exceptions import ConfigurationError

#: Keys whose relative paths are taken from the TOML file's folder (robot: only ``*.urdf``,
#: reference: only ``*.csv``/``*.npz``).
_PATH_KEYS = {"waypoints", "cartesian", "package_dir", "robot", "reference"}

#: Flags a scenario file cannot set (they name the file itself, or are not run settings).
_NOT_IN_FILE = {"help", "scenario", "func", "run_parser"}


def read_scenario_file(parser: argparse.ArgumentParser, path: str | Path) -> dict[str, Any]:
    """The file's values by flag destination, checked and converted to what the flags give.

    Raises:
        ConfigurationError: Missing file, TOML syntax, an unknown key (lists the valid
            ones), a value of the wrong type or not among the flag's choices.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigurationError(f"{p}: scenario file does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigurationError(f"{p}: not a TOML file ({err})") from None
    actions = {a.dest: a for a in parser._actions if a.dest not in _NOT_IN_FILE}
    out: dict[str, Any] = {}
    for key, value in data.items():
        dest = key.replace("-", "_")
        if dest not in actions:
            valid = ", ".join(sorted(d.replace("_", "-") for d in actions))
            raise ConfigurationError(f"{p}: unknown key {key!r}; valid keys: {valid}")
        out[dest] = _relative_to(p.parent, dest, _convert(p, key, actions[dest], value))
    return out


def _relative_to(folder: Path, dest: str, value: Any) -> Any:
    """A relative path-valued setting, as a path from the TOML file's folder."""
    if dest not in _PATH_KEYS:
        return value
    if isinstance(value, list):
        return [_relative_to(folder, dest, v) for v in value]
    if not isinstance(value, str):
        return value
    if dest == "robot" and not value.endswith(".urdf"):
        return value
    if dest == "reference" and not value.lower().endswith((".csv", ".npz")):
        return value
    path = Path(value).expanduser()
    return value if path.is_absolute() else str(folder / path)


def _convert(path: Path, key: str, action: argparse.Action, value: Any) -> Any:
    def bad(expected: str) -> ConfigurationError:
        return ConfigurationError(f"{path}: {key} = {value!r}: expected {expected}")

    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(action, argparse._AppendAction):
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad("a list of names")
        return list(value)
    kind = action.type
    converted: Any
    if isinstance(value, str):
        converted = value
        if callable(kind):
            try:
                converted = kind(value)
            except (argparse.ArgumentTypeError, ValueError) as err:
                raise bad(str(err) or getattr(kind, "__name__", "a value")) from None
    elif isinstance(value, bool):
        raise bad("a value of the flag's type")
    elif isinstance(value, (int, float)):
        if kind is int:
            if not isinstance(value, int):
                raise bad("an integer")
            converted = value
        elif getattr(kind, "__name__", "") == "parse_floats":
            converted = [float(value)]
        else:
            converted = float(value)
    elif isinstance(value, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        converted = [float(v) for v in value]
    else:
        raise bad("a number, a string or a list of numbers")
    if action.choices is not None and converted not in action.choices:
        raise bad(f"one of {list(action.choices)}")
    return converted


def apply_scenario_file(parser: argparse.ArgumentParser, path: str | Path) -> None:
    """Make the file's values the parser's defaults (command-line flags then override)."""
    parser.set_defaults(**read_scenario_file(parser, path))
