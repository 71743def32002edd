"""The real-loop study's page, ``real_loop.md``: a table per interface and case, the gains, the goal."""

from __future__ import annotations

from typing import Any, Sequence

from .setting import BASELINES

#: Column key -> header.
HEADERS = {
    "ct": "x CT (same lam)",
    "ct-tuned": "x CT tuned",
    "slotine-li": "x Slotine-Li",
    "slotine-li-tuned": "x Slotine-Li tuned",
    "smc": "x SMC",
}


def fmt(x: Any, spec: str = ".2g") -> str:
    """A cell: ``-`` for None, yes/no for a bool, else ``format(x, spec)``."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return format(x, spec)


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    return [k for k in BASELINES if any(k in r for r in rows)]


def format_markdown(
    rows: Sequence[dict[str, Any]], settings: dict[str, Any], tunes: Sequence[dict[str, Any]] = ()
) -> str:
    """The study's page: its settings, one table per interface and case, the gains, the tuned goal."""
    lines = ["# On a real loop", "", settings_line(settings), ""]
    cols = _columns(rows)
    for interface in settings["interfaces"]:
        for case in settings["cases"]:
            sel = [r for r in rows if r["interface"] == interface and r["case"] == case]
            if not sel:
                continue
            lines += [f"## {interface}, Case {case}", ""]
            head = ["arm", "seed", "lam", "RMS [2,6)", "RMS [6,10]", "chattering", "peak", "diverged"]
            head += ["robustness", *(HEADERS[k] for k in cols), "sensor"]
            lines += ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
            for r in sel:
                p = r["practical"]
                ratios = [" / ".join(fmt(v, ".3g") for v in r.get(f"x_{k}", [None, None])) for k in cols]
                lines.append(
                    f"| {r['robot']} | {r['seed']} | {r['lam']:.3g} | {fmt(p.get('rms[2,6)'))} "
                    f"| {fmt(p.get('rms[6,10)'))} | {fmt(p.get('chattering'), '.2%')} "
                    f"| {fmt(p.get('peak'), '.2f')} | {fmt(p.get('diverged'))} "
                    f"| {fmt(r.get('robustness'))} | {' | '.join(ratios)} | {r['sensor']} |"
                )
            lines.append("")
    if tunes:
        lines += format_gains(rows, tunes) + [""] + format_goal(rows) + [""]
    return "\n".join(lines)


def settings_line(settings: dict[str, Any]) -> str:
    """The paragraph under the title: the loop, the horizon, the seeds, the ratios' meaning."""
    text = (
        f"Interfaces {', '.join(settings['interfaces'])}; plant error {settings['plant_error']} (the nominal "
        f"model told armature {settings['nominal_armature']} kg m^2); sensor {settings['sensor']}; horizon "
        f"{settings['horizon']:g} s; seeds {settings['seeds']}. Ratios: baseline RMS / practical RMS on "
        "[2, 6) / [6, 10] (> 1: the practical SMNN is better); CT (same lam) runs at the practical "
        "SMNN's lam."
    )
    tune = settings.get("tune")
    if tune:
        text += (
            f" CT and Slotine-Li tuned: {tune['trials']} trials each of `smnn-pin tune`'s TPE (sampler "
            f"seed {tune['sampler_seed']}, batches of {tune['batch']}) on the same loop, Case "
            f"{tune['case']}, seed {tune['seed']}, objective `{tune['objective']}`, constraints: no "
            f"divergence, peak torque within the limits, robustness <= {tune['robustness_bound']:g}, "
            "chattering <= "
            f"{tune['chattering_bound']:.0%} of the limit per sample; saved in `{tune['folder']}`."
        )
    return text


def _gains_text(options: Any) -> str:
    if options is None:
        return "no feasible trial"
    if not options:
        return "its defaults (they beat every trial)"
    return ", ".join(f"{k} {fmt(v, '.4g')}" for k, v in sorted(options.items()))


def format_gains(rows: Sequence[dict[str, Any]], tunes: Sequence[dict[str, Any]]) -> list[str]:
    """Each baseline's gains per arm and interface (the tuned ones from their tunes)."""
    lams = {(r["robot"], r["interface"]): r["lam"] for r in rows}
    by = {(t["config"]["robot"], t["config"]["interface"], t["config"]["controller"]): t for t in tunes}
    lines = [
        "## The baselines' gains",
        "",
        "CT (same lam) runs at the practical SMNN's lam; Slotine-Li and SMC at their defaults (lam 12); "
        "the tuned ones at their tune's best feasible trial (its objective, and the defaults' on the "
        "same run, in rad).",
        "",
        "| interface | arm | CT (same lam) | CT tuned | its objective (defaults) "
        "| Slotine-Li tuned | its objective (defaults) |",
        "|---|---|---|---|---|---|---|",
    ]
    for (robot, interface), lam in lams.items():
        cells = []
        for ctrl in ("ct", "slotine-li"):
            t = by.get((robot, interface, ctrl))
            if t is None:
                cells += ["-", "-"]
                continue
            value = t["best"]["value"] if t.get("best") else None
            cells += [_gains_text(t["options"]), f"{fmt(value, '.3g')} ({fmt(t['default_value'], '.3g')})"]
        lines.append(f"| {interface} | {robot} | lam {lam:.3g} | {' | '.join(cells)} |")
    return lines


def goal_rows(rows: Sequence[dict[str, Any]], seeds: Sequence[int] = (1, 2)) -> dict[str, Any]:
    """The tuned-CT goal on the judged seeds: rows at least 1x on both phases, and the others."""
    judged = [r for r in rows if r["seed"] in seeds and "x_ct-tuned" in r]
    missed = [r for r in judged if any(v is None or v < 1.0 for v in r["x_ct-tuned"])]
    return {"judged": len(judged), "met": len(judged) - len(missed), "missed": missed}


def format_goal(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The tuned-CT goal's summary: rows judged (seeds 1 and 2), met, and each missed row's ratios."""
    goal = goal_rows(rows)
    if not goal["judged"]:
        return []
    lines = [
        "## Against CT tuned on that loop",
        "",
        f"Judged on seeds 1 and 2 (the tune ran on seed 0): {goal['met']} of {goal['judged']} rows at least "
        "1x on both [2, 6) and [6, 10].",
    ]
    if goal["missed"]:
        lines += ["", "| interface | case | arm | seed | x CT tuned |", "|---|---|---|---|---|"]
        for r in goal["missed"]:
            ratios = " / ".join(fmt(v, ".3g") for v in r["x_ct-tuned"])
            lines.append(f"| {r['interface']} | {r['case']} | {r['robot']} | {r['seed']} | {ratios} |")
    return lines
