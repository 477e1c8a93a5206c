"""The figures say what they show: plain axes, errors in mm, labelled cone limits, legends
off the data, scenario and key parameters in the title, every angle defined in the caption."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

import planner
from controller import figures

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def captured(monkeypatch):
    figs = []
    original = figures._save

    def keep(plt, fig, outdir, title, name, caption=""):
        path = original(plt, fig, outdir, title, name, caption)
        figs.append((fig, path))
        return path

    monkeypatch.setattr(figures, "_save", keep)
    return figs


def _check(fig):
    """The figure as ``_save`` wrote it: its ``savefig`` drew it (ticks and offset texts
    set, layout done), so it is measured with a renderer, not drawn a second time."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    r = FigureCanvasAgg(fig).get_renderer()
    text = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    for ax in fig.axes:
        assert ax.yaxis.get_offset_text().get_text() == "", ax.get_ylabel()
        leg = ax.get_legend()
        assert leg is not None
        assert not leg.get_window_extent(r).overlaps(ax.get_window_extent(r)), ax.get_ylabel()
    return text, fig._suptitle.get_text().replace("\n", " ")


def test_run_figures(captured, tmp_path):
    from controller.simulate import preset, run

    result = run(replace(preset("paper"), duration=0.3), progress=False)
    paths = figures.plot_all(result, tmp_path)
    assert [p.name for p in paths] == ["figure7_position.png", "figure8_palms.png",
                                       "figure9_forces.png"]
    for fig, _ in captured:
        _, title = _check(fig)
        assert "scenario paper" in title and "mu = 0.5" in title and "f_cc^d = 10 N" in title
    assert captured[0][0].axes[2].get_ylabel() == "error [mm]"
    assert "phi_i: orientation of palm i" in _check(captured[1][0])[0]
    fig9 = captured[2][0]
    assert "Friction angle i: the signed angle from the contact normal" in _check(fig9)[0]
    labels = [t.get_text() for t in fig9.axes[1].get_legend().get_texts()]
    assert "cone limits +-atan(mu) = +-26.6 deg" in labels
    assert {t.get_text() for t in fig9.axes[1].texts} == {"cone edge +26.6 deg",
                                                          "cone edge -26.6 deg"}


def test_plan_figure(captured, tmp_path):
    plan = planner.plan(json.loads((ROOT / "examples" / "paper.json").read_text()))
    figures.plot_plan(plan, tmp_path / "plan.png", "examples/paper.json")
    (fig, path), = captured
    assert path.is_file()
    caption, title = _check(fig)
    assert caption and "examples/paper.json" in title and "8001 samples" in title and "mu = 0.50" in title
    assert "Friction angle i" in caption and "phi_i" in caption
    fcc = fig.axes[4]
    assert fcc.get_ylim()[0] == 0.0 and fcc.get_ylim()[1] == pytest.approx(12.5)
