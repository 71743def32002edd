"""The zoo's markdown: the full table, the compact table (docs site), the plant-step check, ``zoo.md``."""

from __future__ import annotations

from typing import Any, Sequence

from ..digits import CHAOTIC_DIGITS, CHAOTIC_NOTE, ZOO_NOTE, ZOO_SENSITIVE_CONTROLLERS, is_chaotic, sig
from .spec import CONTROLLERS, CT_LAM, FINE_SUBSTEP, GAINS_SUFFIX

#: Column key -> registry name (``smnn-rule`` -> ``smnn:weighted``).
_REGISTRY_NAMES = {c.key: c.controller for c in CONTROLLERS}


def _registry_names(rows: Sequence[dict[str, Any]]) -> dict[str, str]:
    """Column key -> registry name: the zoo's columns and those of the rows (a gains file's column)."""
    return {**_REGISTRY_NAMES, **{r["controller"]: r["registry_name"] for r in rows if "registry_name" in r}}


def _labels(rows: Sequence[dict[str, Any]]) -> dict[str, str]:
    """Column key -> its label in the tables (the key, or ``CONTROLLER (gains: FILE)``)."""
    return {r["controller"]: r.get("label", r["controller"]) for r in rows}


def _chaotic(key: str, names: dict[str, str] = _REGISTRY_NAMES) -> bool:
    """True for a column shown with CHAOTIC_DIGITS (:mod:`~smnn_pin.studies.digits`).

    A chaotic closed loop, or a controller whose zoo runs rounding moves.
    """
    name = names.get(key, key)
    return is_chaotic(name) or name in ZOO_SENSITIVE_CONTROLLERS


def _notes(keys: Sequence[str], registry: dict[str, str] = _REGISTRY_NAMES) -> list[str]:
    """The notes under a zoo table with these columns."""
    names = {registry.get(k, k) for k in keys}
    notes = ["", CHAOTIC_NOTE] if any(is_chaotic(n) for n in names) else []
    if names & ZOO_SENSITIVE_CONTROLLERS:
        notes += ["", ZOO_NOTE]
    return notes


def _num(x: float | None, fmt: str = ".2e", chaotic: bool = False) -> str:
    if x is None:
        return "-"
    return sig(x, CHAOTIC_DIGITS) if chaotic else format(x, fmt)


def _ratios(values: Sequence[float | None], chaotic: bool = False) -> str:
    return ", ".join(
        "-" if v is None else (f"x{sig(v, CHAOTIC_DIGITS)}" if chaotic else f"x{v:.3g}") for v in values
    )


def _robot_label(row: dict[str, Any]) -> str:
    """The robot cell: its name, and the plant when it is not Pinocchio's."""
    plant = row.get("plant", "pinocchio")
    return row["robot"] if plant == "pinocchio" else f"{row['robot']} ({plant})"


def _phase_label(phase: Sequence[float], last: bool) -> str:
    return f"[{phase[0]:g}, {phase[1]:g}{']' if last else ')'}"


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The full zoo table (one row per run) as GitHub markdown."""
    if not rows:
        return "(no runs)\n"
    phases = max((r["phases"] for r in rows), key=len)
    head = (
        ["robot", "case", "controller", "gains", "h [ms]"]
        + [f"RMS e {_phase_label(p, i == len(phases) - 1)}" for i, p in enumerate(phases)]
        + ["max abs e", "RMS tau/limit", "peak tau/limit", "chatter/limit", "eps(T)", "wall [s]", "diverged"]
        + ["CT (lam 12) rms / rms after 2 s", "CT (practical lam) rms / rms after 2 s", "status"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    names = _registry_names(rows)
    for r in rows:
        rms = list(r["rms_error"]) + [None] * (len(phases) - len(r["rms_error"]))
        ch = _chaotic(r["controller"], names)
        label = r.get("label", r["controller"])
        cells = (
            [_robot_label(r), str(r["case"]), label, r["gains"], f"{1e3 * r['substep']:.3g}"]
            + [_num(x, chaotic=ch) for x in rms]
            + [
                _num(r["max_abs_error"], chaotic=ch),
                _num(r["rms_torque_ratio"], ".3g", ch),
                _num(r["peak_torque_ratio"], ".3g", ch),
                _num(r["chattering_ratio"], ".3g", ch),
                _num(r["eps_final"], ".4g", ch),
                f"{r['wall_time_s']:.2f}",
                f"yes ({r['t_end']:.2f} s)" if r["diverged"] else "no",
                "" if r["controller"] == "ct" else _ratios(r.get("vs_ct", []), ch),
                _ratios(r["vs_ct_lam"], ch) if r.get("vs_ct_lam") else "",
                r.get("status", ""),
            ]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: The columns of the compact table (without a gains file).
DEFAULT_SUMMARY_KEYS = ("ct", "smnn", "smnn-rule")


def format_summary_table(rows: Sequence[dict[str, Any]], keys: Sequence[str] = DEFAULT_SUMMARY_KEYS) -> str:
    """The compact table (docs/studies/zoo.md): per robot and case, RMS error after 2 s and torque."""
    by = {(_robot_label(r), r["case"], r["controller"]): r for r in rows}
    pairs = list(dict.fromkeys((_robot_label(r), r["case"]) for r in rows))
    names, labels = _registry_names(rows), _labels(rows)
    head = ["robot", "case"]
    for key in keys:
        label = labels.get(key, key)
        head += [f"{label}: RMS e after 2 s", f"{label}: RMS tau/limit"] + (
            [] if key == "ct" else [f"{label}: vs CT (lam 12)"]
        )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for robot, case in pairs:
        cells = [robot, str(case)]
        for key in keys:
            r = by.get((robot, case, key))
            if r is None:
                cells += ["-", "-"] + ([] if key == "ct" else ["-"])
                continue
            ch = _chaotic(key, names)
            after = [x for (t0, _), x in zip(r["phases"], r["rms_error"]) if t0 >= 2.0 - 1e-9]
            cells += [" / ".join(_num(x, chaotic=ch) for x in after), _num(r["rms_torque_ratio"], ".2g")]
            if key != "ct":
                verdict = r.get("status", "")
                if verdict in ("beats CT", "loses to CT"):
                    verdict += f" ({_ratios(r.get('vs_ct', []), ch)})"
                cells.append(verdict)
        lines.append("| " + " | ".join(cells) + " |")
    lines += _notes(keys, names)
    return "\n".join(lines) + "\n"


#: Row labels of :func:`format_field_table`, in its order (zoo column key -> label).
FIELD_LABELS = {
    "ct": "CT",
    CT_LAM: "CT (practical lam)",
    "smc": "SMC",
    "slotine-li": "Slotine-Li",
    "smnn": "SMNN (paper)",
    "smnn-rule": "weighted SMNN",
    "practical": "practical SMNN",
}


def format_field_table(rows: Sequence[dict[str, Any]]) -> str:
    """The "Against the field" table (docs/against-the-field.md): per robot, case and controller.

    RMS error pooled over joints after 2 s, RMS / peak torque and chatter over the URDF
    limit, the robustness (relative change of the RMS error after 2 s under a 1e-9 change of
    the payload mass, :mod:`smnn_pin.batch.robustness`), the verdict against CT at lam = 12, the
    ratio to CT at the practical SMNN's lam (the CT row's lam in its label) and, on the practical
    SMNN's rows, its ratio to the best of CT (lam = 12), SMC and Slotine-Li per phase ("vs best":
    > 1 beats them all); chaotic columns with 2 significant digits. A gains file's
    column (``smnn-pin zoo --gains``) comes last, with its ratio to the best as well.
    """
    by = {(_robot_label(r), r["case"], r["controller"]): r for r in rows}
    names = _registry_names(rows)
    field_labels = {**FIELD_LABELS, **{k: v for k, v in _labels(rows).items() if k.endswith(GAINS_SUFFIX)}}
    pairs = list(dict.fromkeys((_robot_label(r), r["case"]) for r in rows))
    lines = [
        "| robot | case | controller | RMS e [2,6) / [6,10] (rad) | RMS tau / limit | peak tau / limit | "
        "chatter / limit | robustness | status (vs CT at lam 12) | vs CT at the practical SMNN's lam "
        "| vs best of CT (lam 12), SMC, Slotine-Li |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for robot, case in pairs:
        for key, label in field_labels.items():
            r = by.get((robot, case, key))
            if r is None:
                continue
            ch = _chaotic(key, names)
            after = [x for (t0, _), x in zip(r["phases"], r["rms_error"]) if t0 >= 2.0 - 1e-9]
            status = r.get("status", "")
            if status in ("beats CT", "loses to CT"):
                status += f" ({_ratios(r.get('vs_ct', []), ch)})"
            if key == CT_LAM and r.get("lam") is not None:
                label = f"CT (lam {r['lam']:.3g}, the practical SMNN's)"
            cells = [
                robot,
                str(case),
                label,
                " / ".join(_num(x, chaotic=ch) for x in after),
                _num(r["rms_torque_ratio"], ".2g"),
                _num(r["peak_torque_ratio"], ".2g"),
                _num(r["chattering_ratio"], ".2g"),
                _num(r.get("robustness"), ".1e"),
                status,
                _ratios(r["vs_ct_lam"], ch) if r.get("vs_ct_lam") else "",
                _ratios(r["vs_best"], ch) if r.get("vs_best") else "",
            ]
            lines.append("| " + " | ".join(cells) + " |")
    lines += _notes([r["controller"] for r in rows], names)
    return "\n".join(lines) + "\n"


def summary_keys(rows: Sequence[dict[str, Any]]) -> tuple[str, ...]:
    """The columns of the compact table.

    CT and the SMNN with the paper's gains and the rule's; with a gains file's column
    (``smnn-pin zoo --gains``): CT, the zoo column of the file's controller and the file's.
    """
    tuned = [k for k in dict.fromkeys(r["controller"] for r in rows) if k.endswith(GAINS_SUFFIX)]
    if not tuned:
        return DEFAULT_SUMMARY_KEYS
    run = set(r["controller"] for r in rows)
    bases = [k.removesuffix(GAINS_SUFFIX) for k in tuned]
    return tuple(dict.fromkeys(k for k in ("ct", *bases, *tuned) if k in run))


def format_check(rows: Sequence[dict[str, Any]]) -> str:
    """The plant-step check as markdown: CT at the zoo's h against h = 0.1 ms."""
    if not rows:
        return ""
    by: dict[tuple[str, int, bool], dict[float, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["robot"], r["case"], r["exact_model"]), {})[r["substep"]] = r
    lines = [
        "| robot | run | h [ms] | RMS e per phase at h | RMS e per phase at 0.1 ms | max rel. difference |",
        "|---|---|---|---|---|---|",
    ]
    for (robot, case, exact), runs in by.items():
        fine = runs.get(FINE_SUBSTEP)
        coarse = [r for h, r in runs.items() if h != FINE_SUBSTEP]
        if fine is None or not coarse:
            continue
        c = coarse[0]
        diffs = [
            abs(a - b) / abs(b)
            for a, b in zip(c["rms_error"], fine["rms_error"])
            if a is not None and b is not None and b != 0
        ]
        what = (
            "CT, exact model (no payload/disturbance), Case 1" if exact else f"CT, full scenario, Case {case}"
        )
        coarse_rms = " / ".join(_num(x) for x in c["rms_error"])
        fine_rms = " / ".join(_num(x) for x in fine["rms_error"])
        lines.append(
            f"| {robot} | {what} | {1e3 * c['substep']:.3g} | {coarse_rms} | {fine_rms} | "
            f"{_num(max(diffs) if diffs else None, '.1e')} |"
        )
    return "\n".join(lines) + "\n"


def format_markdown(summary: dict[str, Any]) -> str:
    """``zoo.md``: settings, robots, the compact table, the full table, the plant-step check."""
    s = summary["settings"]
    parts = [
        "# Robot zoo\n",
        f"Horizon {s['horizon']:g} s, Ts = {1e3 * s['ts']:g} ms, seed {s['seed']}, cases {s['cases']}; "
        f"{len(summary['rows'])} runs in {s['wall_time_s']:.0f} s on {s['workers']} workers. "
        "Rules: `smnn_pin/assembly.py` (generic scenario), `smnn_pin/studies/zoo/` (table, plant step), "
        "`smnn_pin/controllers/weighted.py` (gains rule).\n",
        "## Robots\n",
        "| robot | joints | locked | mass [kg] | effort limits | rule weights D |",
        "|---|---|---|---|---|---|",
    ]
    for r in summary["robots"]:
        effort = ", ".join(f"{x:g}" for x in r["effort_limit"])
        weights = ", ".join(f"{x:.2g}" for x in r["rule_weights"])
        locked = ", ".join(r["locked_joints"]) or "-"
        parts.append(f"| {r['name']} | {r['nv']} | {locked} | {r['mass']:.3g} | {effort} | {weights} |")
    parts += [
        "",
        "## Summary (RMS error over all joints, phases after the payload change)\n",
        format_summary_table(summary["rows"], summary_keys(summary["rows"])),
        "## Every run\n",
        format_table(summary["rows"]),
        "## Against the field (docs/against-the-field.md)\n",
        format_field_table(summary["rows"]),
    ]
    if summary.get("check"):
        parts += ["## Plant step check (computed torque)\n", format_check(summary["check"])]
    return "\n".join(parts)
