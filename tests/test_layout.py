"""The package's layout rules, checked from its source (issue 29).

import-linter (``make lint``) checks which way the imports go; these tests check what it cannot:
each module's size, private names, and imports hidden inside functions.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "smnn_pin"
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "robots" not in p.relative_to(PACKAGE).parts)

#: Lines of code a module may hold, docstrings, comments and blank lines aside.
MAX_LINES = 400

#: Imports a function may make, each for a reason: optional dependencies (extras), and the libraries
#: whose import costs `smnn-pin --help` or `import smnn_pin` most (measured: see docs/development.md).
LAZY_IMPORTS = {
    "mujoco": "optional: the [mujoco] extra",
    "optuna": "optional: the [tune] extra",
    "dask": "optional: the [dask] extra",
    "distributed": "optional: the [dask] extra",
    "pylibfranka": "optional: the [franka] extra",
    "franka_sim": "optional: franka-sim's own venv (make franka-sim) runs interfaces/franka_sim_lockstep.py",
    "playwright": "optional: the [test] extra drives the browser",
    "yourdfpy": "costs 0.7 s of import (trimesh); only URDF validation needs it",
    "matplotlib": "costs 0.3 s of import; only figures need it",
    "meshcat": "opens no socket at import, but costs 0.2 s; only the viewer needs it",
    "pyarrow": "costs 0.2 s of import; only the tables of sweeps and tunes need it",
    "scipy": "costs 0.2 s of import; only trajectory splines need it",
    "toppra": "costs 0.3 s of import; only torque-limited re-timing needs it",
    "ruckig": "only waypoint motions need it",
    "tqdm": "only progress bars need it",
    "example_robot_data": "loads its model list at import; only its robots need it",
    "pinocchio.visualize": "only the viewer needs it",
    "coal": "optional: Pinocchio's collision library, only to compact mesh visuals when present",
    "psutil": "only the interrupt tests' process checks need it",
}


def code_lines(tree: ast.Module, source: str) -> int:
    """Lines holding code: not blank, not a comment, not inside a docstring."""
    doc: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            doc.update(range(body[0].lineno, body[0].end_lineno + 1))
    return sum(
        1
        for i, line in enumerate(source.splitlines(), 1)
        if line.strip() and not line.strip().startswith("#") and i not in doc
    )


def parsed(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_is_over_the_size_limit(path: Path) -> None:
    n = code_lines(parsed(path), path.read_text())
    assert n <= MAX_LINES, f"{path.relative_to(PACKAGE)} holds {n} lines of code (limit {MAX_LINES})"


def imported_names(tree: ast.Module) -> list[tuple[int, str, str]]:
    """(line, module, name) of every `from X import name`."""
    return [
        (node.lineno, node.module or "", alias.name)
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    ]


def test_no_private_name_is_imported_across_modules() -> None:
    crossings = [
        f"{path.relative_to(PACKAGE)}:{line}: {name} from {module or '.'}"
        for path in MODULES
        for line, module, name in imported_names(parsed(path))
        if name.startswith("_") and not name.startswith("__") and name != "_kernels"
    ]
    assert not crossings, "private names imported across modules:\n" + "\n".join(crossings)


def function_imports(tree: ast.Module) -> list[tuple[int, str]]:
    """(line, top module) of every import made inside a function body."""
    found = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Import):
                found += [(node.lineno, alias.name) for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                found.append((node.lineno, ("." * node.level) + node.module))
            elif isinstance(node, ast.ImportFrom):  # from . import name: the module is the name
                found += [(node.lineno, ("." * node.level) + alias.name) for alias in node.names]
    return found


def allowed(module: str) -> bool:
    """Whether a function may import a module: the standard library, the compiled kernels (optional: the
    numpy path runs without them), and LAZY_IMPORTS."""
    top = module.split(".")[0]
    return (
        top in sys.stdlib_module_names
        or module.lstrip(".") == "_kernels"
        or any(module == lazy or module.startswith(lazy + ".") for lazy in LAZY_IMPORTS)
    )


def test_imports_inside_functions_are_only_for_optional_or_costly_libraries() -> None:
    hidden = sorted(
        {
            f"{path.relative_to(PACKAGE)}:{line}: {module}"
            for path in MODULES
            for line, module in function_imports(parsed(path))
            if not allowed(module)
        }
    )
    assert not hidden, (
        "imports inside functions that are neither optional nor costly (they hide the layers):\n"
        + "\n".join(hidden)
    )


def test_the_rules_of_this_file_can_fail() -> None:
    source = '"""Doc."""\n' + "x = 1\n" * (MAX_LINES + 1) + "def f():\n    from .plants import _x\n"
    tree = ast.parse(source)
    assert code_lines(tree, source) == MAX_LINES + 3
    assert imported_names(tree) == [(MAX_LINES + 4, "plants", "_x")]
    assert function_imports(tree) == [(MAX_LINES + 4, ".plants")]
    assert not allowed(".plants") and not allowed("pinocchio")
    assert allowed("mujoco") and allowed("optuna.samplers") and allowed("signal")
