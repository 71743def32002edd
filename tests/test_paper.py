"""``smnn-pin paper`` on a short horizon: every file, and a table that the saved runs reproduce."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from tolerances import assert_within_rounding

from smnn_pin.cli import main
from smnn_pin.controllers import REGISTRY
from smnn_pin.exceptions import ConfigurationError
from smnn_pin.metrics import chattering, max_abs_error, rms, rms_error
from smnn_pin.results import load_trajectory
from smnn_pin.studies import paper

HORIZON = 2.2  # covers [0, 2) and, after the payload, [2, 2.2]
SEEDS = 2
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """Run ``smnn-pin paper`` once (2 spawned workers); return (out dir, report, stdout)."""
    out = tmp_path_factory.mktemp("paper")
    mp = pytest.MonkeyPatch()
    lines: list[str] = []
    mp.setattr("builtins.print", lambda *a, **k: lines.append(" ".join(str(x) for x in a)))
    try:
        code = main(
            ["paper", "--out", str(out), "--horizon", str(HORIZON), "--seeds", str(SEEDS), "--workers", "2"]
            + ["--no-progress", "--no-practical"]  # the practical section has its own test below
        )
    finally:
        mp.undo()
    assert code == 0
    report = json.loads((out / "results.json").read_text())
    return out, report, "\n".join(lines)


def non_white_fraction(img: np.ndarray) -> float:
    rgb = img[..., :3].astype(float)
    return float(np.mean(np.any(rgb < 0.95, axis=-1)))


def test_the_studies_are_the_papers():
    studies = paper.paper_studies(5)
    assert [s.name for s in studies] == [
        "fig4_ct_sinusoid_case1",
        "fig5_ct_sinusoid_case2",
        "fig6_smnn_sinusoid_case1",
        "fig7_smnn_sinusoid_case2",
        "fig8_nn_sinusoid_case1",
        "fig9_nn_sinusoid_case2",
        "fig10_smnn_triangle_case1",
        "fig11_smnn_triangle_case2",
        "ct_triangle_case1",
        "ct_triangle_case2",
        "slotine_li_sinusoid_case1",
        "slotine_li_sinusoid_case2",
        "smc_sinusoid_case1",
        "smc_sinusoid_case2",
    ]
    assert all(s.figure is None for s in studies[8:])
    assert [s.figure for s in studies[:8]] == [f"Fig. {i}" for i in range(4, 12)]
    for s in studies:
        assert s.seeds == ((0, 1, 2, 3, 4) if s.controller == "nn" else (0,))
        sc = s.scenario(s.seeds[-1])
        assert (sc.robot, sc.controller, sc.reference, sc.case, sc.seed) == (
            "two_link_wai2003",
            s.controller,
            s.reference,
            s.case,
            s.seeds[-1],
        )
        assert (sc.horizon, sc.ts, sc.substep, sc.payload_time, sc.disturbance_time) == (10, 1e-3, 1e-4, 2, 6)


def test_every_file_is_written(demo):
    out, report, _ = demo
    assert [s["name"] for s in report["studies"]] == [s.name for s in paper.paper_studies(SEEDS)]
    for st in report["studies"]:
        assert (out / st["figure_png"]).is_file() and (out / st["diagnostics_png"]).is_file()
        assert [r["seed"] for r in st["runs"]] == st["seeds"]
        for rec in st["runs"]:
            assert (out / rec["path"] / "trajectory.npz").is_file()
            assert (out / rec["path"] / "metrics.json").is_file()
    assert (out / "results.md").is_file()
    assert len(report["studies"]) == 14 and sum(len(s["runs"]) for s in report["studies"]) == 12 + 2 * SEEDS


@pytest.mark.parametrize("kind", ["figure_png", "diagnostics_png"])
def test_figures_are_real_images(demo, kind):
    out, report, _ = demo
    for st in report["studies"]:
        img = imread(out / st[kind])
        height, width = img.shape[:2]
        assert width == 1200, st[kind]
        if kind == "figure_png":
            assert height == 800, st[kind]  # 2 joint rows of 3.6 in + 0.8 in at 100 dpi
        else:
            # torque x2 (+ S for the field's baselines; + S, eps, norms for the SMNN and NN)
            panels = {"ct": 2, "slotine-li": 3, "smc": 3}.get(st["controller"], 5)
            assert height == round(100 * (2.2 * panels + 0.9)), st[kind]
        assert 0.05 < non_white_fraction(img) < 0.9, st[kind]
        assert img[..., :3].std() > 0.05, st[kind]


def recompute(run_dir: Path) -> dict:
    """The table's numbers of one run, from its saved trajectory, with the metrics functions."""
    r = load_trajectory(run_dir)
    return {
        "rms_e_0": rms_error(r, 0.0, 2.0),
        "rms_e_1": rms_error(r, 2.0, HORIZON, closed=True),
        "rms_e_2": np.full(2, np.nan),  # [6, ...]: past the horizon
        "max_e_end": max_abs_error(r, HORIZON - 2.0, HORIZON),
        "rms_tau": rms(r.tau),
        "chattering": chattering(r.tau),
        "eps_final": float(r.logs["eps"][-1]) if "eps" in r.logs else None,
        "diverged": r.diverged,
    }


def test_json_numbers_equal_the_saved_runs(demo):
    out, report, _ = demo
    for st in report["studies"]:
        again = [recompute(out / rec["path"]) for rec in st["runs"]]
        for rec, ref in zip(st["runs"], again):
            assert rec["diverged"] == ref["diverged"]
            for key in paper.METRICS:
                got = rec["metrics"][key]
                # the report's numbers come from the spawned workers, these from this process: the
                # same functions on the same saved samples, so equal to a sum's rounding (n samples)
                if key == "eps_final":
                    assert (got is None) == (ref[key] is None), (st["name"], key)
                    if got is not None:
                        assert_within_rounding(got, ref[key], n=1, scale=abs(ref[key]) or 1.0, what=key)
                else:
                    got = np.array([np.nan if x is None else x for x in got])
                    want = np.asarray(ref[key], dtype=float)
                    np.testing.assert_array_equal(
                        np.isnan(got), np.isnan(want), err_msg=f"{st['name']} {key}"
                    )
                    finite = np.isfinite(want)
                    if finite.any():
                        n = round(HORIZON / 1e-3) + 1
                        what = f"{st['name']} {key}"
                        assert_within_rounding(got[finite], want[finite], n=n, scale=want[finite], what=what)
        # The summary over seeds is mean / min / max of the per-run numbers.
        for key in ("rms_e_0", "rms_e_1", "max_e_end", "rms_tau", "chattering"):
            vals = np.array([ref[key] for ref in again])
            for j in range(2):
                cell = st["summary"][key][j]
                assert cell["n"] == len(again)
                # a mean of the seeds' numbers (n of them); min and max pick one: exact
                assert_within_rounding(cell["mean"], vals[:, j].mean(), n=len(again), scale=vals[:, j])
                assert (cell["min"], cell["max"]) == (vals[:, j].min(), vals[:, j].max())
            assert st["summary"]["rms_e_2"][0]["n"] == 0


def test_raw_npz_agrees_with_the_table(demo):
    """Independent of smnn_pin: RMS of e on [0, 2) straight from the npz arrays."""
    out, report, _ = demo
    for st in report["studies"]:
        for rec in st["runs"]:
            with np.load(out / rec["path"] / "trajectory.npz") as data:
                t, e = data["t"], data["e"]
            mask = t < 2.0 - 1e-9  # sample times round; 1e-9 s is far below a sample
            rms0 = np.sqrt(np.mean(e[mask] ** 2, axis=0))
            # a mean of n squares, summed in whatever order each side chooses
            assert_within_rounding(rec["metrics"]["rms_e_0"], rms0, n=int(mask.sum()), scale=rms0)
            metrics = json.loads((out / rec["path"] / "metrics.json").read_text())
            rms0 = metrics["phases"][0]["rms_error"]
            assert_within_rounding(rec["metrics"]["rms_e_0"], rms0, n=int(mask.sum()), scale=rms0)


def test_markdown_cells_equal_the_recomputed_numbers(demo):
    out, report, stdout = demo
    md = (out / "results.md").read_text()
    assert md.strip() in stdout  # the table is printed at the end
    rows = [line.strip("|").split(" | ") for line in md.splitlines() if line.startswith("| ")]
    header, body = [c.strip() for c in rows[0]], rows[1:]
    assert header == [
        "study",
        "joint",
        "RMS e [0,2)",
        "RMS e [2,2.2]",
        "RMS e [6,...] (none)",
        "max abs e [0.2,2.2]",
        "RMS tau",
        "chattering",
        "eps(2.2)",
        "status",
    ]
    assert len(body) == 2 * len(report["studies"])
    for i, st in enumerate(report["studies"]):
        again = [recompute(out / rec["path"]) for rec in st["runs"]]
        # chaotic closed loops (smnn, nn) are shown to 2 significant digits (smnn_pin.studies.digits)
        digits = 2 if st["controller"] in ("smnn", "nn") else None
        fmt = lambda x: paper.fmt_number(x, digits)  # noqa: E731
        for j in range(2):
            cells = [c.strip() for c in body[2 * i + j]]
            assert cells[1] == str(j + 1)
            if j == 0:
                assert cells[0].startswith(st["name"])
            for col, key in enumerate(
                ("rms_e_0", "rms_e_1", "rms_e_2", "max_e_end", "rms_tau", "chattering")
            ):
                vals = [float(a[key][j]) for a in again]
                finite = [v for v in vals if np.isfinite(v)]
                if not finite:
                    expected = "-"
                elif len(vals) == 1:
                    expected = fmt(vals[0])
                else:
                    mean, lo, hi = np.mean(finite), min(finite), max(finite)
                    expected = f"{fmt(mean)} [{fmt(lo)}, {fmt(hi)}]"
                assert cells[2 + col] == expected, (st["name"], j, key)
            eps = [a["eps_final"] for a in again]
            if eps[0] is None:
                assert cells[8] == "-"
            elif len(eps) == 1:
                assert cells[8] == fmt(eps[0])


def test_status_is_honest(demo):
    out, report, _ = demo
    md = (out / "results.md").read_text()
    for st in report["studies"]:
        for rec in st["runs"]:
            r = load_trajectory(out / rec["path"])
            lost = bool(np.abs(r.e).max() > paper.LOST_ERROR)
            expected = "diverged" if r.diverged else ("lost" if lost else "ok")
            assert rec["status"] == expected
        row = next(line for line in md.splitlines() if line.startswith(f"| {st['name']}"))
        status = row.strip("|").split(" | ")[-1].strip()
        assert status == paper.status_text(st["runs"])
        bad = [rec for rec in st["runs"] if rec["status"] != "ok"]
        assert ("ok" in status) == (not bad)
    # CT in Case 1 tracks; CT in Case 2 is poor before 2 s (friction is not compensated).
    by_name = {st["name"]: st for st in report["studies"]}
    ct1 = by_name["fig4_ct_sinusoid_case1"]["summary"]["rms_e_0"]
    ct2 = by_name["fig5_ct_sinusoid_case2"]["summary"]["rms_e_0"]
    assert all(ct2[j]["mean"] > 20 * ct1[j]["mean"] for j in range(2))


def test_animation_hook(demo):
    out, report, stdout = demo
    html = out / paper.ANIMATION_FILE
    if paper.find_html_exporter() is None:
        assert report["animation"] is None and not html.exists()
        assert "smnn_pin.viz.export_html is not available" in stdout
    else:
        assert report["animation"] == paper.ANIMATION_FILE and html.is_file()


def test_animation_hook_calls_the_exporter(demo, tmp_path, monkeypatch):
    out, report, _ = demo
    calls = []

    def fake_export(result, path, robot=None, *, fps=40.0):
        calls.append((result, path, robot, fps))
        Path(path).write_text("<html></html>")

    run_dir = (
        out / next(s for s in report["studies"] if s["name"] == paper.ANIMATION_STUDY)["runs"][0]["path"]
    )
    monkeypatch.setattr(paper.animation, "find_html_exporter", lambda: fake_export)
    path = paper.export_animation(run_dir, tmp_path / "a.html", fps=12)
    assert path == tmp_path / "a.html" and path.read_text() == "<html></html>"
    ((result, _, robot, fps),) = calls
    assert fps == 12 and robot is None and result.config["scenario"]["controller"] == "smnn"
    monkeypatch.setattr(paper.animation, "find_html_exporter", lambda: None)
    assert paper.export_animation(run_dir, tmp_path / "b.html") is None
    assert not (tmp_path / "b.html").exists()


def test_table_windows():
    assert paper.table_windows(10.0) == {
        "rms_e_0": (0.0, 2.0, False),
        "rms_e_1": (2.0, 6.0, False),
        "rms_e_2": (6.0, 10.0, True),
        "max_e_end": (8.0, 10.0, True),
    }
    assert paper.table_windows(1.5) == {
        "rms_e_0": (0.0, 1.5, True),
        "rms_e_1": None,
        "rms_e_2": None,
        "max_e_end": (0.0, 1.5, True),
    }
    assert paper.table_header(10.0)[2:6] == ["RMS e [0,2)", "RMS e [2,6)", "RMS e [6,10]", "max abs e [8,10]"]


def test_number_format():
    assert [paper.fmt_number(x) for x in (None, float("nan"), 0.0, 1796.02, 12.345, 0.0696, 8.123e-4)] == [
        "-",
        "-",
        "0",
        "1796",
        "12.3",
        "0.0696",
        "8.12e-04",
    ]
    cell = paper.summarize([1.0, None, 3.0])
    assert cell == {"mean": 2.0, "min": 1.0, "max": 3.0, "n": 2}
    assert paper.fmt_cell(cell, 3) == "2 [1, 3] (n=2)"


def test_bad_arguments(tmp_path, monkeypatch):
    with pytest.raises(ConfigurationError, match=r"^horizon must be > 0 \[s\], got -1.0$"):
        paper.run_paper(tmp_path, horizon=-1.0)
    with pytest.raises(ConfigurationError, match=r"^n_seeds must be an integer >= 1, got 0$"):
        paper.paper_studies(0)
    with pytest.raises(ConfigurationError, match=r"^Unknown reference\(s\) \['square'\]; valid references"):
        paper.run_paper(tmp_path, references=["square"])
    with pytest.raises(ConfigurationError, match=r"^Unknown study name\(s\) \['fig99'\]; valid studies: \["):
        paper.run_paper(tmp_path, studies=["fig99"])
    with pytest.raises(ConfigurationError, match=r"^workers must be >= 1, got 0$"):
        paper.run_jobs([], workers=0)
    monkeypatch.delitem(REGISTRY, "nn")
    with pytest.raises(
        ConfigurationError, match=r"^Controller\(s\) \['nn'\] are not registered; registered: "
    ):
        paper.run_paper(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_experiment_script_runs_in_process(tmp_path):
    """experiments/paper_triangle.py: its studies only, one worker (in-process path)."""
    out = tmp_path / "tri"
    proc = subprocess.run(
        [sys.executable, str(REPO / "experiments" / "paper_triangle.py"), "--out", str(out)]
        + ["--horizon", "0.2", "--workers", "1", "--no-progress", "--no-practical"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "results.json").read_text())
    assert [s["name"] for s in report["studies"]] == [
        "fig10_smnn_triangle_case1",
        "fig11_smnn_triangle_case2",
        "ct_triangle_case1",
        "ct_triangle_case2",
    ]
    assert "| fig10_smnn_triangle_case1 (Fig. 10) | 1 |" in proc.stdout


def test_a_failing_animation_does_not_lose_the_table(tmp_path, monkeypatch):
    from smnn_pin.exceptions import OptionalDependencyError

    def broken(result, path, robot=None, *, fps=40.0):
        raise OptionalDependencyError("meshcat", "HTML animation", "viz")

    monkeypatch.setattr(paper.animation, "find_html_exporter", lambda: broken)
    report = paper.run_paper(
        tmp_path, horizon=0.1, studies=[paper.ANIMATION_STUDY], workers=1, progress=False, practical=False
    )
    assert report["animation"] is None
    assert report["animation_note"].startswith(
        "animation not written: HTML animation needs the package 'meshcat'"
    )
    assert (tmp_path / "results.md").is_file() and (tmp_path / "results.json").is_file()
    assert not (tmp_path / paper.ANIMATION_FILE).exists()


def test_practical_section_is_in_the_results(tmp_path):
    """The practical-SMNN comparison runs with the paper and its table lands in results.md/json."""
    from smnn_pin.studies import practical as ps

    report = paper.run_paper(
        tmp_path,
        horizon=1.0,
        studies=["fig4_ct_sinusoid_case1"],
        workers=2,
        progress=False,
        animation=False,
        practical_conditions=("exact",),
    )
    section = report["practical"]
    assert section["conditions"] == ["exact"] and section["seeds"] == [0]
    assert len(section["records"]) == len(ps.TABLE_CONTROLLERS) * 2 * 2  # controllers x cases x refs
    assert section["figure"] is None  # the figure needs the zoom window at 7 s
    md = (tmp_path / "results.md").read_text()
    assert "## Practical SMNN at 250 N m" in md
    assert section["table"] in md
    assert (tmp_path / "practical" / "table.md").read_text().strip() == section["table"].strip()
    # The table is the worst run of the records it was made from.
    assert ps.format_table(ps.summarize(section["records"])) == section["table"]
    stored = json.loads((tmp_path / "results.json").read_text())["practical"]
    assert stored["table"] == section["table"]
