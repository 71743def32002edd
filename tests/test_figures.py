"""Every figure the README and the docs quote comes from docs/figures.json (issue 32).

The file holds each figure's value, the command that gives it and the machine it was measured
on; docs/figures.md is made from it, and every page that quotes a figure quotes the file's
value, so a number edited by hand in a page (or in the file alone) fails here.
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("figures", ROOT / "benchmarks" / "figures.py")
assert SPEC is not None and SPEC.loader is not None
figures = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(figures)

DATA = json.loads((ROOT / "docs" / "figures.json").read_text(encoding="utf-8"))

# A wall time in prose: "about 60 s", "took 3 min", "in 56 s", "4 minutes", "200 us".
WALL_TIME = re.compile(
    r"\b(?:about|took|takes|in)\s+\**\d[\d.,]*(?:-\d[\d.,]*)?\**\s*(?:s|min|minutes|seconds|hours?)\b"
    r"|\b\d[\d.,]*\s*(?:minutes|us|µs)\b"
)


def stale_quotes(data: dict, read) -> list[str]:
    """The quotes whose file no longer carries the figure's value (read(file) -> its text)."""
    out = []
    for f in data["figures"]:
        for q in f.get("quotes", []):
            text = figures.quote_text(f, q)
            if text not in read(q["file"]):
                out.append(f"{q['file']}: {f['id']} should read {text!r}")
    return out


def _read(file: str) -> str:
    return (ROOT / file).read_text(encoding="utf-8")


def test_the_page_is_made_from_the_data_file():
    page = (ROOT / "docs" / "figures.md").read_text(encoding="utf-8")
    assert page == figures.render_page(DATA), (
        "docs/figures.md differs from what docs/figures.json makes: "
        "run `python benchmarks/figures.py --page` (never edit the page by hand)"
    )


def test_every_quote_carries_the_data_files_value():
    assert stale_quotes(DATA, _read) == []


def test_an_edited_number_fails():
    """The check above can fail: one README number edited by hand is caught."""
    readme = _read("README.md")
    figure = next(f for f in DATA["figures"] if f["id"] == "ur5_ratio_ct12")
    quoted = figures.quote_text(figure, figure["quotes"][0])
    assert quoted in readme
    edited = readme.replace(quoted, quoted.replace(figures.display(figure), "600x"))
    stale = stale_quotes(DATA, lambda file: edited if file == "README.md" else _read(file))
    assert stale == [f"README.md: ur5_ratio_ct12 should read {quoted!r}"]


def test_every_figure_names_its_command_and_where_it_ran():
    ids = [f["id"] for f in DATA["figures"]]
    assert len(ids) == len(set(ids)), "figure ids are unique"
    sections = {s["id"] for s in DATA["sections"]}
    for f in DATA["figures"]:
        assert f["section"] in sections, f["id"]
        assert f["what"] and f["command"], f["id"]
        if f["measure"] is not None:
            assert f["measure"] in figures.MEASURES, f["id"]
        if f["measure"] is not None and f["value"] is not None and f["date"] is not None:
            m = f["machine"]
            assert m["cpu"] and m["cores"] >= 1 and m["load"] is not None, f"{f['id']}: its machine and load"


@pytest.mark.parametrize("page", ["README.md", "docs/paper.md", "docs/getting-started.md", "docs/index.md"])
def test_no_wall_time_outside_the_figures(page):
    """A wall time in these pages is a quote of docs/figures.json (so it has its conditions)."""
    text = _read(page)
    for f in DATA["figures"]:
        for q in f.get("quotes", []):
            if q["file"] == page:
                text = text.replace(figures.quote_text(f, q), "")
    assert WALL_TIME.findall(text) == [], f"{page}: a timing not in docs/figures.json"


def _tune_study(tmp_path, tune_cases):
    """A study.json as experiments/tune_study.py writes it, with made-up errors."""
    evals = {f"case{c}-seed{s}": {"after": 1.0} for c in (1, 2) for s in (0, 1, 2)}
    study = {}
    for k, robot in enumerate(("ur10", "xarm7", "panda")):
        ct = {key: {"after": 2.0 + k + 0.5 * (key == "case1-seed0")} for key in evals}
        tuned = {key: {"after": 1e-3 * (1 + int(key[-1]) + int(key[4]))} for key in evals}
        entry = {"ct": {"eval": ct}}
        for wall, controller in ((10.0, "smnn:practical"), (20.0, "slotine-li")):
            entry[controller] = {"tune_cases": list(tune_cases), "tune_wall_s": wall, "tuned": tuned}
        study[robot] = entry
    (tmp_path / "study.json").write_text(json.dumps(study))
    return tmp_path


def test_a_tune_study_gives_its_figures(tmp_path):
    """The six tunes' wall time, and tuned on both cases, the worst ratio over CT on the held-out seeds."""
    assert figures.tune_study(_tune_study(tmp_path, (2,))) == {"tune_study_case2": 90.0}
    out = figures.tune_study(_tune_study(tmp_path, (1, 2)))
    # UR10 Case 1: CT 2.0 on seeds 1, 2 (2.5 on seed 0, which the tune saw), tuned 3e-3 and 4e-3
    assert out["tune_study_both"] == 90.0
    assert out["tuned_ur10_c1"] == pytest.approx(2.0 / 4e-3, rel=1e-12)
    assert out["tuned_ur10_c2"] == pytest.approx(2.0 / 5e-3, rel=1e-12)
    assert out["tuned_xarm7_c1"] == pytest.approx(3.0 / 4e-3, rel=1e-12)
    assert out["tuned_xarm7_c2"] == pytest.approx(3.0 / 5e-3, rel=1e-12)
    assert out["ur10_ct_lost"] == 2.5
    assert set(out) <= {f["id"] for f in DATA["figures"]}
    # a study still running: UR10's figures once its practical SMNN is in, no wall time yet
    study = json.loads((tmp_path / "study.json").read_text())
    del study["xarm7"], study["panda"]
    (tmp_path / "study.json").write_text(json.dumps(study))
    assert set(figures.tune_study(tmp_path)) == {"tuned_ur10_c1", "tuned_ur10_c2", "ur10_ct_lost"}


def test_a_value_given_by_hand_needs_its_load():
    """`--set ID=VALUE` (the suite time of a CI run) is refused without the load it ran at."""
    import subprocess
    import sys

    argv = [sys.executable, str(ROOT / "benchmarks" / "figures.py"), "--set", "suite=600"]
    proc = subprocess.run(argv, capture_output=True, text=True)
    assert proc.returncode == 2 and "--set and --tune-study need --load and --load-after" in proc.stderr
    proc = subprocess.run(
        [*argv[:-1], "suite=ten", "--load", "1", "--load-after", "1"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "expected ID=NUMBER" in proc.stderr


def test_a_number_is_rounded_once_to_its_digits():
    """1727.6 reads 1,730 (three digits, whole, separated); 260.52 reads 261, not 260 via 260.5."""
    assert figures.number(1727.6) == "1,730"
    assert figures.number(260.52) == "261"
    assert figures.number(4.663e-05, {"style": "sci", "digits": 2}) == "4.7e-5"
