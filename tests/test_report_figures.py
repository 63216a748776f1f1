"""Each report's main figure: drawn from the study, and its data equal to the tidy tables beside it.

Small real studies (plain engine, short runs) through the API; the figures' plotted data are read
back from the matplotlib objects and compared with ``NAME-cells.csv`` and the per-run results.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from robot_runtime import api
from robot_runtime.swarm import experiments, figures
from robot_runtime.swarm.study import snapshot_index

BASE = {"swarm": {"duration_s": 40, "robots": 4, "distances_m": [2, 3, 4], "engine": "plain"}}
CONTAINMENT = {
    "name": "fig-containment",
    "report": "containment",
    "reps": 3,
    "base": BASE,
    "axes": [{"name": "dc", "key": "control.work_area_radius_m", "values": [2, 3]}],
    "paper": {"mean": [[1.0, None], [2.0, 3.0], [3.0, 3.5]]},
}
DISTANCE = {
    "name": "fig-distance",
    "report": "distance",
    "reps": 3,
    "window_s": 10,
    "base": BASE,
    "axes": [
        {
            "name": "case",
            "values": [{"value": "near", "set": {}}, {"value": "far", "set": {"world.start_distance_m": [3, 4]}}],
        }
    ],
    "paper": {"near": [1.0, 1.5]},
}
HEATMAP = {
    "name": "fig-heat",
    "report": "heatmap",
    "reps": 2,
    "base": {"swarm": {"duration_s": 20, "robots": 3, "distances_m": [3], "engine": "plain"}},
    "axes": [
        {"name": "vn", "values": [{"value": 0, "set": {}}]},
        {"name": "M", "key": "control.multiplier_M", "values": [2, 6]},
        {"name": "D", "key": "control.divisor_D", "values": [10, 1000]},
    ],
    "paper": {"claims": ["Larger M holds more robots."]},
}


def _cells(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _table(folder, name: str, measure: str) -> list[dict]:
    return [r for r in _cells(folder / f"{name}-cells.csv") if r["measure"] == measure]


def test_containment_figure_is_robots_within_dr_against_dr_as_count_and_share(tmp_path):
    study = api.run_study(CONTAINMENT, seed=2, out=tmp_path)
    folder = tmp_path / "fig-containment" / "seed-2"
    assert (folder / "fig-containment-within.png").stat().st_size > 0
    fig = figures.containment_figure(study.summary(), robots=4, paper=CONTAINMENT["paper"])
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    table = _table(folder, "fig-containment", "within")
    for dc in (2, 3):
        line = lines[f"d_c = {dc:g} m"]
        rows = {float(r["dr_m"]): float(r["mean"]) for r in table if float(r["dc_m"]) == dc}
        x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        for dr, value in zip(x, y, strict=True):
            if dr < dc:
                assert np.isnan(value)  # d_r < d_c is not a containment statistic
            else:
                assert value == pytest.approx(rows[dr], abs=1e-4)
    share = [a for a in ax.child_axes if "share" in a.get_ylabel()]
    assert share, "no share-of-the-swarm axis"
    assert "the paper's table" in [t.get_text() for t in fig.legends[0].get_texts()]
    assert ax.get_legend() is None  # the legend is outside the axes


def test_distance_figure_is_distance_against_time_and_its_windows_are_the_table(tmp_path):
    study = api.run_study(DISTANCE, seed=3, out=tmp_path)
    folder = tmp_path / "fig-distance" / "seed-3"
    assert (folder / "fig-distance-distance.png").stat().st_size > 0
    summary = study.summary()
    table = {(r["case"], r["measure"]): float(r["mean"]) for r in _cells(folder / "fig-distance-cells.csv")}
    for k, case in enumerate(summary["case"]):
        curve = np.asarray(summary["curve"][k]["mean"], float)
        np.testing.assert_allclose(curve, study.run_results[k].mean_distance.mean(axis=0), atol=1e-4)
        w = experiments.window_steps(study.experiment, study.cells[k].config)
        assert curve[:w].mean() == pytest.approx(table[(case, "mean_distance_first")], abs=1e-3)
        assert curve[-w:].mean() == pytest.approx(table[(case, "mean_distance_last")], abs=1e-3)
    fig = figures.distance_figure(summary, window_s=10, paper=DISTANCE["paper"])
    ax = fig.axes[0]
    paper_bars = [ln for ln in ax.get_lines() if ln.get_linewidth() == 3.0 and len(ln.get_xdata()) == 2]
    assert sorted(float(ln.get_ydata()[0]) for ln in paper_bars) == [1.0, 1.5]
    assert ax.get_xlabel() == "time (s)" and ax.get_legend() is None


def test_heatmap_cells_show_mean_ci_and_n_and_the_claims(tmp_path):
    study = api.run_study(HEATMAP, seed=1, out=tmp_path)
    folder = tmp_path / "fig-heat" / "seed-1"
    assert (folder / "fig-heat-heatmaps.png").stat().st_size > 0
    fig = figures.heatmap_figure(study.summary(), axis_labels={}, robots=3, claims=HEATMAP["paper"]["claims"])
    texts = [t.get_text() for t in fig.axes[0].texts]
    for row in _table(folder, "fig-heat", "within"):
        assert f"{float(row['mean']):.1f}\n±{float(row['ci95']):.1f}" in texts
    everything = " ".join(t.get_text() for t in fig.texts) + fig._suptitle.get_text()
    assert "n = 2 runs" in everything and "Larger M holds more robots." in everything


def test_generic_within_has_a_share_form_and_a_legend_beside_the_data(tmp_path):
    spec = {
        "name": "fig-generic",
        "report": "generic",
        "reps": 2,
        "measure": "within_fraction",
        "base": {"swarm": {"duration_s": 20, "distances_m": [2, 4], "engine": "plain"}},
        "axes": [
            {"name": "N", "key": "swarm.robots", "values": [3, 6]},
            {"name": "M", "key": "control.multiplier_M", "values": [2, 20]},
        ],
    }
    study = api.run_study(spec, seed=1, out=tmp_path)
    folder = tmp_path / "fig-generic" / "seed-1"
    assert (folder / "fig-generic-within_fraction.png").exists()
    rows = _cells(folder / "fig-generic-cells.csv")
    within = {(r["cell"], r["dr_m"]): float(r["mean"]) for r in rows if r["measure"] == "within"}
    for r in rows:
        if r["measure"] == "within_fraction":  # robots within, as a share of that cell's swarm
            assert float(r["mean"]) == pytest.approx(within[(r["cell"], r["dr_m"])] / int(r["N"]), abs=1e-9)
            assert 0.0 <= float(r["mean"]) <= 1.0
    fig = figures.generic_figure(study.summary(), axis_labels={})
    assert all(ax.get_legend() is None for ax in fig.axes) and fig.legends


def test_snapshots_show_a_typical_cell_unless_the_file_names_one(tmp_path):
    spec = dict(CONTAINMENT, axes=[{"name": "dc", "key": "control.work_area_radius_m", "values": [1, 2, 3]}], paper={})
    study = api.run_study(spec, seed=1)
    score = [r.within.mean() for r in study.run_results]
    assert snapshot_index(study.experiment, study.cells, study.run_results) == int(np.argsort(score, kind="stable")[1])
    named = api.run_study(dict(spec, snapshot_cell=2), seed=1, reps=2)
    assert snapshot_index(named.experiment, named.cells, named.run_results) == 2
