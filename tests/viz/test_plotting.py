"""Figures: each plot takes a result, draws one axes per joint (or on given axes) and shows its data.

The runs are short: the elbow (nv = 2), the Panda (nv = 7, a 4 × 2 grid with one cell hidden),
the continuous-joint elbow (nq ≠ nv, where Fig. 2 shows p) and a run loaded back from disk.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import CONTINUOUS_ELBOW_URDF
from matplotlib.axes import Axes
from matplotlib.figure import Figure

import elbowsat
from elbowsat.viz import plotting

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: The per-joint figures and the series each one must draw, joint by joint.
JOINT_PLOTS = {
    "plot_positions": ("q", "q_d"),
    "plot_velocities": ("v", "v_d"),
    "plot_controls": ("u",),
    "plot_filtered_error": ("r", "eta"),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Short runs by label; ``disk`` is the elbow run saved and loaded back."""
    elbow = elbowsat.Scenario.from_dict({"duration": 0.3}).run()
    panda = elbowsat.Scenario.from_dict({"duration": 0.05}, robot="panda").run()
    folder = tmp_path_factory.mktemp("plot_runs")
    urdf = folder / "continuous_elbow.urdf"
    urdf.write_text(CONTINUOUS_ELBOW_URDF)
    continuous = elbowsat.Scenario.from_dict(
        {"robot": str(urdf), "duration": 0.05, "plant": {"torque_limit": [13.0, 4.0]}}
    ).run()
    elbow.save(folder / "elbow")
    return {"elbow": elbow, "panda": panda, "continuous": continuous, "disk": elbowsat.load_result(folder / "elbow")}


LABELS = ("elbow", "panda", "disk")


def _nv(result) -> int:
    return int(result.v.shape[1])


def _draws(ax: Axes, y: np.ndarray) -> bool:
    """Whether some line of ``ax`` has exactly the data ``y``."""
    return any(np.array_equal(np.asarray(line.get_ydata(), dtype=float), y) for line in ax.get_lines())


@pytest.mark.parametrize("label", LABELS)
@pytest.mark.parametrize("function", sorted(JOINT_PLOTS))
def test_joint_plot_has_one_axes_per_joint(runs, label, function):
    result = runs[label]
    figure, axes = getattr(plotting, function)(result)
    assert isinstance(figure, Figure)
    assert len(axes) == _nv(result)
    visible = [ax for ax in figure.axes if ax.get_visible()]
    assert visible == list(axes)
    for i, ax in enumerate(axes):
        assert isinstance(ax, Axes) and ax.get_lines(), i
        if result.q.shape[1] == _nv(result):
            for name in JOINT_PLOTS[function]:
                assert _draws(ax, getattr(result, name)[:, i]), (function, name, i)


def test_panda_grid_hides_the_spare_cell(runs):
    figure, axes = plotting.plot_positions(runs["panda"])
    assert len(figure.axes) == 8 and len(axes) == 7
    assert [ax.get_visible() for ax in figure.axes].count(False) == 1


def test_controls_show_the_bounds(runs):
    result = runs["elbow"]
    _, axes = plotting.plot_controls(result)
    for i, ax in enumerate(axes):
        for sign in (-1.0, 1.0):
            assert _draws(ax, np.full(2, sign * result.torque_limit[i])), (i, sign)


def test_positions_show_p_when_nq_differs_from_nv(runs):
    result = runs["continuous"]
    assert result.q.shape[1] == 4 and _nv(result) == 2
    figure, axes = plotting.plot_positions(result)
    assert len(axes) == 2 and "Tracking error" in figure.get_suptitle()
    for i, ax in enumerate(axes):
        assert _draws(ax, result.p[:, i])


def test_positions_warn_nothing_when_nq_differs_from_nv(runs):
    """``elbowsat simulate --robot arm.urdf`` with continuous joints must not print a matplotlib warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plotting.plot_positions(runs["continuous"])


@pytest.mark.parametrize("label", LABELS)
def test_estimates_draw_theta_hat_and_zeta_hat(runs, label):
    result = runs[label]
    figure, axes = plotting.plot_estimates(result)
    assert isinstance(figure, Figure) and len(axes) == 2
    theta = result.theta_hat
    for j in range(theta.shape[1]):
        assert _draws(axes[0], theta[:, j]), j
    zeta = result.zeta_hat
    if np.ptp(zeta) == 0:  # a flat ζ̂ is explained in words rather than drawn as a line
        assert any("stayed at" in text.get_text() for text in axes[1].texts)
    else:
        assert _draws(axes[1], zeta)
    assert "kg" in axes[0].get_ylabel()  # θ̂ has units


@pytest.mark.parametrize("label", ["elbow", "panda"])
@pytest.mark.parametrize("function", sorted(JOINT_PLOTS))
def test_joint_plot_draws_on_given_axes(runs, label, function):
    result = runs[label]
    figure = Figure()
    given = list(figure.subplots(_nv(result), 1, squeeze=False)[:, 0])
    returned_figure, returned = getattr(plotting, function)(result, axes=given)
    assert returned_figure is figure
    assert list(returned) == given
    assert all(ax.get_lines() for ax in given)
    assert len(figure.axes) == _nv(result)  # nothing added


def test_estimates_draw_on_given_axes(runs):
    figure = Figure()
    given = list(figure.subplots(2, 1))
    returned_figure, returned = plotting.plot_estimates(runs["elbow"], axes=given)
    assert returned_figure is figure and list(returned) == given


@pytest.mark.parametrize("function", sorted(JOINT_PLOTS))
def test_wrong_number_of_axes(runs, function):
    figure = Figure()
    with pytest.raises(ValueError, match="need 2 axes"):
        getattr(plotting, function)(runs["elbow"], axes=list(figure.subplots(3, 1)))


@pytest.mark.parametrize("label", ["elbow", "disk"])
def test_save_figures_writes_five_pngs(runs, label, tmp_path):
    written = plotting.save_figures(runs[label], tmp_path)
    names = ["fig2_positions.png", "fig3_velocities.png", "fig4_controls.png", "fig5_estimates.png", "fig6_r_eta.png"]
    assert [Path(p).name for p in written] == names
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)  # no temporary file left
    for path in written:
        content = Path(path).read_bytes()
        assert content[:8] == PNG_SIGNATURE and len(content) > 5_000


# --- comparison overlays ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def compared():
    """Three short elbow runs, the oracle among them, as ``compare`` would load them."""
    return {
        name: elbowsat.Scenario.from_dict({"duration": 0.3}, controller=name).run()
        for name in ("proposed", "slotine-li", "oracle")
    }


def _subset(compared, count):
    return dict(list(compared.items())[:count]) if count == 2 else compared


@pytest.mark.parametrize("count", [2, 3])
def test_comparison_error_overlay(compared, count):
    results = _subset(compared, count)
    figure, ax = plotting.plot_comparison_error(results)
    assert isinstance(figure, Figure) and isinstance(ax, Axes)
    labels = [line.get_label() for line in ax.get_lines()]
    expected = [f"{n} (reference)" if r.info.reference else n for n, r in results.items()]
    assert labels == expected
    for line, result in zip(ax.get_lines(), results.values(), strict=True):
        np.testing.assert_allclose(line.get_ydata(), np.maximum(np.linalg.norm(result.p, axis=1), 1e-8))
    assert ax.get_yscale() == "log"


@pytest.mark.parametrize("count", [2, 3])
@pytest.mark.parametrize(("function", "series"), [("plot_comparison_torques", "u"), ("plot_comparison_positions", "q")])
def test_comparison_joint_overlays(compared, count, function, series):
    results = _subset(compared, count)
    figure, axes = getattr(plotting, function)(results)
    assert isinstance(figure, Figure) and len(axes) == 2
    for i, ax in enumerate(axes):
        for name, result in results.items():
            assert _draws(ax, getattr(result, series)[:, i]), (name, i)


def test_comparison_overlays_on_given_axes(compared):
    figure = Figure()
    ax = figure.subplots()
    assert plotting.plot_comparison_error(compared, ax=ax) == (figure, ax)
    figure = Figure()
    given = list(figure.subplots(2, 1))
    returned_figure, returned = plotting.plot_comparison_torques(compared, axes=given)
    assert returned_figure is figure and list(returned) == given


def test_comparison_overlays_on_the_panda(runs):
    results = {
        "proposed": runs["panda"],
        "pd-gravity": elbowsat.Scenario.from_dict({"duration": 0.05}, robot="panda", controller="pd-gravity").run(),
    }
    for function in (plotting.plot_comparison_torques, plotting.plot_comparison_positions):
        _, axes = function(results)
        assert len(axes) == 7


def test_save_comparison_figures(compared, tmp_path):
    written = plotting.save_comparison_figures(compared, tmp_path)
    assert [Path(p).name for p in written] == list(plotting.COMPARISON_FIGURES)
    for path in written:
        assert Path(path).read_bytes()[:8] == PNG_SIGNATURE


def test_plotting_uses_no_pyplot(tmp_path):
    """The figures are drawn without pyplot's global state, so they work headless."""
    env = os.environ.copy()
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(elbowsat.__file__).resolve().parent.parent), *filter(None, [env.get("PYTHONPATH")])]
    )
    code = "import sys, elbowsat.viz.plotting; print('matplotlib.pyplot' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"


def test_fig4_legend_covers_no_inset(section4_result):
    """The legend stands below the plots, clear of every inset, its title and the figure's (issue 22, item 9)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure, axes = plotting.plot_controls(section4_result)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    legend = figure.legends[0].get_window_extent(renderer)
    insets = [child for ax in axes for child in ax.child_axes]
    assert insets, "Section 4's move is short: Fig. 4 has its insets"
    for inset in insets:
        for box in (inset.get_window_extent(renderer), inset.title.get_window_extent(renderer)):
            assert not legend.overlaps(box)
    for ax in axes:
        assert not legend.overlaps(ax.get_window_extent(renderer))
    (title,) = [text for text in figure.texts if text.get_text() == "Controls"]  # the suptitle
    assert not legend.overlaps(title.get_window_extent(renderer))
    box = figure.bbox
    assert box.x0 <= legend.x0 and legend.x1 <= box.x1 and box.y0 <= legend.y0 and legend.y1 <= box.y1
