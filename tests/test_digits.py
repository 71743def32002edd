"""The digits the study tables may claim of chaotic closed loops.

:data:`smnn_pin.studies.digits.CHAOTIC_CONTROLLERS` is a measurement (its module
docstring: the same runs under three OpenBLAS kernels, which a test may not select);
the tests check the set names controllers and that the tables follow it.
"""

from __future__ import annotations

import pytest

from smnn_pin.controllers import REGISTRY
from smnn_pin.studies.digits import CHAOTIC_CONTROLLERS, ZOO_NOTE, ZOO_SENSITIVE_CONTROLLERS, sig


def test_paper_table_shows_chaotic_studies_with_two_digits():
    from smnn_pin.studies.paper.table import results_markdown

    def study(name, controller, value):
        cell = {"n": 1, "mean": value, "min": value, "max": value}
        summ = {k: [cell] for k in ("rms_e_0", "rms_e_1", "rms_e_2", "max_e_end", "rms_tau", "chattering")}
        summ["eps_final"] = {"n": 0}
        run = {"status": "ok", "metrics": {}}
        return {
            "name": name,
            "controller": controller,
            "figure": None,
            "nv": 1,
            "summary": summ,
            "runs": [run],
        }

    studies = [study("a", "ct", 0.0123456), study("b", "smnn", 0.0123456)]
    report = {"horizon": 10.0, "ts": 1e-3, "studies": studies}
    md = results_markdown(report)
    ct_row, smnn_row = [line for line in md.splitlines() if line.startswith("| a") or line.startswith("| b")]
    assert "0.0123 " in ct_row and "0.012 " in smnn_row and "0.0123" not in smnn_row
    assert "2 significant digits" in md


def test_every_chaotic_name_is_a_controller():
    assert CHAOTIC_CONTROLLERS <= set(REGISTRY)
    assert ZOO_SENSITIVE_CONTROLLERS <= set(REGISTRY)
    assert not ZOO_SENSITIVE_CONTROLLERS & CHAOTIC_CONTROLLERS


@pytest.mark.parametrize(
    ("x", "digits", "text"),
    [
        (1765.0, 2, "1800"),
        (0.000733, 2, "7.3e-04"),
        (0.0492, 2, "0.049"),
        (9.96, 2, "10"),
        (0.0492, 3, "0.0492"),
    ],
)
def test_significant_digits(x, digits, text):
    assert sig(x, digits) == text


def _zoo_row(controller, rms, robot="ur5", case=1, peak=0.7):
    """A zoo table row with RMS error ``rms`` on both phases after 2 s."""
    return {
        "robot": robot,
        "case": case,
        "controller": controller,
        "phases": [[0.0, 2.0], [2.0, 6.0], [6.0, 10.0]],
        "rms_error": [0.1, rms, rms],
        "rms_torque_ratio": 0.5,
        "peak_torque_ratio": peak,
        "chattering_ratio": 0.001,
        "diverged": False,
        "t_end": 10.0,
    }


def test_zoo_field_table_rows_and_digits():
    from smnn_pin.studies.zoo.rows import compare_to_ct
    from smnn_pin.studies.zoo.table import format_field_table

    rows = [_zoo_row("ct", 0.0563), _zoo_row("slotine-li", 0.00171), _zoo_row("smnn", 0.000381)]
    compare_to_ct(rows)
    lines = format_field_table(rows).splitlines()
    ct, sli, smnn = (
        next(line for line in lines if f"| {label} |" in line)
        for label in ("CT", "Slotine-Li", "SMNN (paper)")
    )
    assert "5.63e-02 / 5.63e-02" in ct and "baseline" in ct
    assert "1.71e-03" in sli and "beats CT (x32.9, x32.9)" in sli
    assert "3.8e-04 / 3.8e-04" in smnn and "beats CT (x150, x150)" in smnn


def test_zoo_tables_show_the_practical_smnn_with_three_digits_and_its_robustness():
    """Since the URDF rule (issue 24) the practical SMNN's zoo rows are stable: 3 digits, no note."""
    from smnn_pin.studies.zoo.rows import compare_to_ct, compare_to_field
    from smnn_pin.studies.zoo.table import format_field_table, format_summary_table

    rows = [
        _zoo_row(c, rms, robot="ur10", case=2, peak=1.0)
        for c, rms in (("ct", 0.0563), ("slotine-li", 0.0246912), ("practical", 0.0123456))
    ]
    rows[2]["robustness"] = 2.5e-11
    compare_to_ct(rows)
    compare_to_field(rows)
    assert rows[2]["vs_best"] == pytest.approx([2.0, 2.0])
    field = format_field_table(rows)
    line = next(x for x in field.splitlines() if "practical SMNN" in x and x.startswith("| ur10"))  # (a row)
    assert "1.23e-02 / 1.23e-02" in line and "2.5e-11" in line and "| x2, x2 |" in line
    assert ZOO_NOTE not in field and "chaotic closed loops" not in field
    summary = format_summary_table(rows, keys=("ct", "practical"))
    assert ZOO_NOTE not in summary and "1.23e-02 / 1.23e-02" in summary
