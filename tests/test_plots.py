"""Figures: the paper's tracking layout for any nv, diagnostics panels, real non-blank PNGs."""

from __future__ import annotations

import numpy as np
import pytest
from figure_lines import vlines_at
from matplotlib.image import imread
from tolerances import assert_within_rounding

from smnn_pin import Scenario, plots, run
from smnn_pin.exceptions import ConfigurationError
from smnn_pin.loop import SimulationResult

HORIZON = 2.2  # past the 2 s payload event


@pytest.fixture(scope="module")
def ct_result() -> SimulationResult:
    return run(Scenario(controller="ct", case=2, horizon=HORIZON))


@pytest.fixture(scope="module")
def smnn_result() -> SimulationResult:
    return run(Scenario(controller="smnn", case=1, reference="triangle", horizon=HORIZON, seed=3))


def fake_result(nv: int, n: int = 201, diverged: bool = False) -> SimulationResult:
    """A synthetic run of nv joints (no robot needed), events at 0.5 s and 1.5 s."""
    t = np.linspace(0.0, 2.0, n)
    qm = np.sin(np.pi * np.outer(t, np.arange(1, nv + 1)))
    q = 0.9 * qm
    zeros = np.zeros_like(qm)
    return SimulationResult(
        t=t,
        q=q,
        v=zeros.copy(),
        qd=qm.copy(),
        qm=qm,
        dqm=zeros.copy(),
        ddqm=zeros.copy(),
        e=qm - q,
        tau=np.cos(np.outer(t, np.ones(nv))),
        tau_cmd=np.cos(np.outer(t, np.ones(nv))),
        logs={},
        events=[(0.5, "payload"), (1.5, "disturbance on")],
        config={"horizon": 2.0, "ts": 0.01, "controller": {"name": "pd"}, "seed": 7},
        diverged=diverged,
        divergence="state reached 1e+03 (limit 1000)" if diverged else None,
    )


def legend_labels(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]


def non_white_fraction(img: np.ndarray) -> float:
    rgb = img[..., :3].astype(float)
    if rgb.max() > 1.0:
        rgb = rgb / 255.0
    return float(np.mean(np.any(rgb < 0.95, axis=-1)))


def test_tracking_figure_is_the_papers_layout(ct_result):
    fig = plots.tracking_figure(ct_result, title="Fig. 5")
    axes = fig.axes
    assert len(axes) == 4
    titles = [ax.get_title() for ax in axes]
    assert titles == [
        "(a) tracking response at joint 1",
        "(b) tracking error at joint 1",
        "(c) tracking response at joint 2",
        "(d) tracking error at joint 2",
    ]
    assert axes[0].get_ylabel() == "joint 1 position [rad]"
    assert axes[1].get_ylabel() == "joint 1 error [rad]"
    assert axes[2].get_xlabel() == axes[3].get_xlabel() == "time [s]"
    suptitle = fig.get_suptitle()
    for part in ("Fig. 5", "Computed torque", "Case 2 (friction)", "sinusoid", "seed 0", "Ts = 1 ms"):
        assert part in suptitle
    # The response panels hold q_d, q_m and q; the error panel e; the data are the run's (as given: bits).
    assert legend_labels(axes[0]) == ["$q_d$ (command)", "$q_m$ (reference model)", "$q$ (joint)"]
    np.testing.assert_array_equal(axes[2].get_lines()[2].get_ydata(), ct_result.q[:, 1])
    np.testing.assert_array_equal(axes[3].get_lines()[0].get_ydata(), ct_result.e[:, 1])
    # The 2 s payload event is marked on every panel.
    assert [t for t, _ in ct_result.events] == [2.0]
    for ax in axes:
        assert vlines_at(ax) == [2.0]
        assert ax.get_xlim() == (0.0, HORIZON)


@pytest.mark.parametrize("nv", [1, 3])
def test_tracking_figure_any_nv(nv):
    fig = plots.tracking_figure(fake_result(nv), joint_names=[f"j{i}" for i in range(nv)], units="m")
    assert len(fig.axes) == 2 * nv
    letters = [ax.get_title()[:3] for ax in fig.axes]
    assert letters == [f"({c})" for c in "abcdef"[: 2 * nv]]
    assert fig.axes[-1].get_title() == f"({'abcdef'[2 * nv - 1]}) tracking error at j{nv - 1}"
    assert fig.axes[0].get_ylabel() == "j0 position [m]"
    for ax in fig.axes:
        assert vlines_at(ax) == [0.5, 1.5]
    assert "PD + gravity" in fig.get_suptitle() and "seed 7" in fig.get_suptitle()


def test_diverged_run_is_marked():
    res = fake_result(2, diverged=True)
    fig = plots.tracking_figure(res)
    assert "DIVERGED at t = 2.000 s: state reached 1e+03 (limit 1000)" in fig.get_suptitle()
    for ax in fig.axes:
        assert vlines_at(ax) == [0.5, 1.5, 2.0]
    diag = plots.diagnostics_figure(res)
    assert "DIVERGED" in diag.get_suptitle()


def test_wrong_joint_names_and_units_are_refused(ct_result):
    with pytest.raises(ConfigurationError, match=r"^Expected 2 joint names, got 1: \['a'\]$"):
        plots.tracking_figure(ct_result, joint_names=["a"])
    with pytest.raises(ConfigurationError, match=r"^Expected 2 units, got 3: \['rad', 'm', 'm'\]$"):
        plots.tracking_figure(ct_result, units=["rad", "m", "m"])
    with pytest.raises(ConfigurationError, match=r"^smooth must be a finite window >= 0 \[s\], got -1"):
        plots.diagnostics_figure(ct_result, smooth=-1.0)


def test_diagnostics_ct_is_torque_only(ct_result):
    fig = plots.diagnostics_figure(ct_result)
    assert [ax.get_title() for ax in fig.axes] == ["applied torque at joint 1", "applied torque at joint 2"]
    raw = fig.axes[1].get_lines()[0]  # the raw torque, plotted as given: bits
    np.testing.assert_array_equal(raw.get_ydata(), ct_result.tau[:, 1])


def test_diagnostics_smnn_has_s_eps_norms_torque(smnn_result):
    fig = plots.diagnostics_figure(smnn_result, title="Fig. 10")
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0].startswith("sliding surface S")
    assert titles[1].startswith("adaptive bound")
    assert titles[2].startswith("NN parameter norms")
    assert titles[3:] == ["applied torque at joint 1", "applied torque at joint 2"]
    # plotted as given: the same bits
    np.testing.assert_array_equal(fig.axes[0].get_lines()[1].get_ydata(), smnn_result.logs["S"][:, 1])
    np.testing.assert_array_equal(fig.axes[1].get_lines()[0].get_ydata(), smnn_result.logs["eps"])
    assert legend_labels(fig.axes[2]) == ["||W||", "||V||", "||m||", "||s||"]
    for part in ("SMNN", "triangle", "seed 3", "Fig. 10"):
        assert part in fig.get_suptitle()


def test_moving_average():
    x = np.column_stack([np.full(50, 3.0), np.arange(50.0)])
    y = plots.moving_average(x, 5)
    # sums of 5 samples then a division: exact in exact arithmetic (constant; linear data inside)
    assert_within_rounding(y[:, 0], 3.0, n=5, scale=3.0)
    assert_within_rounding(y[2:-2, 1], x[2:-2, 1], n=5, scale=x[:, 1])
    np.testing.assert_array_equal(plots.moving_average(x, 1), x)  # window 1: a copy


@pytest.mark.parametrize("kind", ["tracking", "diagnostics"])
def test_png_is_a_real_image_of_the_right_size(tmp_path, smnn_result, kind):
    save = plots.save_tracking_figure if kind == "tracking" else plots.save_diagnostics_figure
    fig_fn = plots.tracking_figure if kind == "tracking" else plots.diagnostics_figure
    w_in, h_in = fig_fn(smnn_result).get_size_inches()
    path = save(smnn_result, tmp_path / "sub" / f"{kind}.png", dpi=50)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(path)
    assert img.shape[:2] == (round(h_in * 50), round(w_in * 50))
    assert 0.05 < non_white_fraction(img) < 0.9
    assert img[..., :3].std() > 0.05


def test_envelope_keeps_each_columns_extremes_and_the_spikes():
    t = np.linspace(0.0, 600.0, 600_001)
    y = np.sin(t)
    y[123_457] = 50.0  # a spike of one sample
    y[400_000] = np.nan  # a break in the line
    te, ye = plots.envelope(t, y, columns=1000)
    assert len(te) <= 2 * 1000 + 2 + 1
    assert te[0] == t[0] and te[-1] == t[-1] and np.all(np.diff(te) > 0)  # in time order
    assert 50.0 in ye and np.isnan(ye).sum() == 1
    # every column of the envelope spans the same range as the samples in it
    edges = np.linspace(0.0, 600.0, 1001)
    col = np.minimum(np.searchsorted(edges, t, "right") - 1, 999)  # the last column holds t = 600
    cole = np.minimum(np.searchsorted(edges, te, "right") - 1, 999)
    for c in (0, 205, 666, 999):
        assert np.nanmax(y[col == c]) == np.nanmax(ye[cole == c])
        assert np.nanmin(y[col == c]) == np.nanmin(ye[cole == c])


def test_envelope_returns_a_short_line_as_given():
    t, y = np.linspace(0.0, 1.0, 2400), np.cos(np.arange(2400.0))
    te, ye = plots.envelope(t, y, columns=1200)
    assert te is t and ye is y
