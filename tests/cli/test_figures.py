"""Every figure of the README's examples, rendered and read as an engineer reads it: no text
box (title, axis label, tick label, legend) overlaps another axes' text, and every axis that
shows data has a label with its unit."""

from __future__ import annotations

import itertools
from typing import Any

import pytest

from impedtool.report import figures
from tests.support import SPECS

DIMENSIONLESS = ("coherence", "success", "ratio", "count")
"""Axis labels that need no unit in brackets."""


def _text_boxes(fig: Any) -> list[tuple[Any, Any, str]]:
    renderer = fig.canvas.get_renderer()
    out = []
    if fig._suptitle is not None and fig._suptitle.get_text():
        out.append((None, fig._suptitle.get_window_extent(renderer), "suptitle"))
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        items = [(ax.title, "title"), (ax.xaxis.label, "xlabel"), (ax.yaxis.label, "ylabel")]
        for axis, kind in ((ax.xaxis, "xtick"), (ax.yaxis, "ytick")):
            low, high = sorted(axis.get_view_interval())
            items += [(t, kind) for t, loc in zip(axis.get_ticklabels(), axis.get_ticklocs(),
                                                  strict=False)
                      if low <= loc <= high]
        for text, kind in items:
            if text.get_visible() and text.get_text():
                out.append((ax, text.get_window_extent(renderer), f"{kind} '{text.get_text()}'"))
        legend = ax.get_legend()
        if legend is not None:
            out.append((ax, legend.get_window_extent(renderer), "legend"))
    return out


def figure_problems(fig: Any) -> list[str]:
    fig.canvas.draw()
    problems = []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        if not (ax.lines or ax.collections or ax.patches or ax.images):
            continue
        for name, label in (("x", ax.get_xlabel()), ("y", ax.get_ylabel())):
            if ax.get_shared_x_axes().get_siblings(ax) != [ax] and name == "x" and not label:
                continue  # a shared x axis is labelled once, under the bottom panel
            if not label:
                problems.append(f"'{ax.get_title()}': no {name} label")
            elif "[" not in label and not label.lower().startswith(DIMENSIONLESS):
                problems.append(f"'{ax.get_title()}': {name} label '{label}' has no unit")
    boxes = _text_boxes(fig)
    for (ax1, b1, what1), (ax2, b2, what2) in itertools.combinations(boxes, 2):
        if ax1 is ax2:
            continue
        if "tick" in what1 and "tick" in what2:
            continue
        if b1.overlaps(b2) and min(b1.width, b2.width) > 0 and min(b1.height, b2.height) > 0:
            problems.append(f"{what1} overlaps {what2}")
    return problems


@pytest.fixture
def drawn(monkeypatch):
    """The figures drawn, checked before they are saved."""
    found: list[list[str]] = []
    real = figures.save

    def checked(fig: Any, path: Any) -> None:
        found.append(figure_problems(fig))
        real(fig, path)

    monkeypatch.setattr(figures, "save", checked)
    return found


README_FIGURES = [
    ("stability", SPECS / "testbed_spring.yaml"),
    ("stability", SPECS / "testbed_spring.yaml", "--sweep", "delay=0:0.3:7"),
    ("stability", SPECS / "testbed_spring.yaml", "--sweep",
     "environment_stiffness=2000:10000:4"),
    ("stability", SPECS / "dual_arm_spring.yaml"),
    ("stability", SPECS / "franka_torque_spring.yaml"),
    ("stability", "--delay", "0,0.05,0.1", "--damping-range", "30:3000:12"),
    ("verify", "--spec", SPECS / "testbed_spring.yaml"),
    ("simulate", SPECS / "planar_insertion.yaml"),
    ("design", SPECS / "planar_insertion_uncertain.yaml"),
]


@pytest.mark.slow
@pytest.mark.parametrize("args", README_FIGURES, ids=lambda a: " ".join(map(str, a))[-60:])
def test_every_readme_figure_reads_cleanly(cli, tmp_path, drawn, args):
    run = cli(*args, "--plot", tmp_path / "f.png")
    assert run.exit_code in (0, 1), run.stderr
    assert (tmp_path / "f.png").stat().st_size > 0
    assert drawn and drawn[0] == [], drawn[0]


def test_the_checker_finds_overlaps_and_missing_units():
    plt = figures.pyplot()
    fig, (a, b) = plt.subplots(2, 1, figsize=(3, 2))
    a.plot([0, 1], [0, 1])
    b.plot([0, 1], [0, 1])
    a.set_xlabel("frequency [Hz]")
    a.set_ylabel("stiffness")
    b.set_title("a long title placed right under the first panel's x label")
    problems = figure_problems(fig)
    plt.close(fig)
    assert any("has no unit" in p for p in problems)
    assert any("no x label" in p for p in problems)
    assert any("overlaps" in p for p in problems)


@pytest.mark.slow
def test_the_impedance_matrix_figure_reads_cleanly(cli, tmp_path, drawn):
    import numpy as np

    from tests.synthetic import two_axis_runs

    paths = two_axis_runs(tmp_path, np.array([[800.0, 40.0], [40.0, 500.0]]), 100.0, 100 * 120)
    run = cli("verify", *paths, "--plot", tmp_path / "m.png")
    assert run.exit_code == 0, run.stderr
    assert drawn and drawn[0] == [], drawn[0]


def test_the_jamming_diagram_figure_reads_cleanly(cli, tmp_path, drawn):
    from tests.cli.test_cli_simulate_rank import WHITNEY

    spec = tmp_path / "w.yaml"
    spec.write_text(WHITNEY)
    run = cli("simulate", spec, "--duration", "0.1", "--jamming-diagram", "1 cm,3 cm",
              "--plot", tmp_path / "j.png")
    assert run.exit_code in (0, 1), run.stderr
    assert (tmp_path / "j-jamming.png").stat().st_size > 0
    assert len(drawn) == 2 and drawn[1] == [], drawn
