"""Research-grade outputs of the swarm commands: provenance, tidy tables, layouts, result folders, figures."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from robot_runtime import api
from robot_runtime.core import provenance
from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import experiments, figures, results, study
from tests.support import run_cli

# The two experiment files of the issue that used to break after (or while) simulating.
HEATMAP_ONE_AXIS = """\
name: one-axis-heatmap
report: heatmap
reps: 3
base: {swarm: {duration_s: 20, distances_m: [3]}}
axes:
  - {name: M, key: control.multiplier_M, values: [2, 6]}
"""
CONTAINMENT_OVER_M = """\
name: m-sweep
report: containment
reps: 3
base: {swarm: {duration_s: 20, distances_m: [6, 8]}, control: {work_area_radius_m: 8}}
axes:
  - {name: M, key: control.multiplier_M, values: [2, 6, 10]}
"""
SMALL_SEARCH = {
    "name": "small-search",
    "report": "search",
    "reps": 3,
    "times_s": [10, 20],
    "base": {
        "swarm": {
            "duration_s": 20,
            "robots": 4,
            "distances_m": [3],
            "targets": {"count": 15, "area": "circle", "radius_m": 3},
        }
    },
    "axes": [
        {
            "name": "case",
            "values": [
                {
                    "value": "Bounded",
                    "set": {
                        "world.walls.kind": "circle",
                        "world.walls.radius_m": 3,
                        "control.multiplier_M": 1,
                        "control.divisor_D": 1,
                    },
                },
                {"value": "d_c = 2", "set": {"control.work_area_radius_m": 2}},
            ],
        }
    ],
    "paper": {"Bounded": [5.0, 8.0]},
}


def _write(tmp_path, name, text) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def search_study():
    exp, cells = study.prepare(SMALL_SEARCH)
    return study.simulate(exp, cells, seed=4, reps=3)


# --- the broken experiment files: caught before any simulation ------------------------------------------


@pytest.mark.parametrize(
    "body, words",
    [
        (HEATMAP_ONE_AXIS, ["report 'heatmap' lays out 3 axes", "the file has 1 (M)", "report: generic"]),
        (
            CONTAINMENT_OVER_M,
            [
                "puts d_c in the columns",
                "'M' (control.multiplier_M) does not change it",
                "d_c = 8, 8, 8 m",
                "report: generic",
            ],
        ),
    ],
)
def test_a_report_that_cannot_lay_out_its_axes_stops_before_simulating(tmp_path, body, words):
    path = _write(tmp_path, "exp.yaml", body)
    res = run_cli("reproduce", str(path), "--out", str(tmp_path / "out"))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr and str(path) in lines[0]
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / "out").exists()  # nothing simulated, nothing written


def test_other_layout_checks():
    bad = [
        (
            {
                "name": "x",
                "report": "search",
                "times_s": [5],
                "base": {"swarm": {"duration_s": 5}},
                "axes": [{"name": "case", "values": [{"value": "a", "set": {}}]}],
            },
            "targets.count = 0",
        ),
        ({"name": "x", "report": "generic", "base": {"swarm": {"duration_s": 5}}}, "the file has 0"),
        (
            {
                "name": "x",
                "report": "distance",
                "base": {"swarm": {"duration_s": 5}},
                "axes": [
                    {"name": "a", "key": "swarm.robots", "values": [1, 2]},
                    {"name": "b", "key": "control.multiplier_M", "values": [1, 2]},
                ],
            },
            "lays out 1 axis",
        ),
        (
            {
                "name": "x",
                "report": "generic",
                "base": {"swarm": {"duration_s": 5}},
                "axes": [{"name": "a", "key": "swarm.robots", "values": [1, 1]}],
            },
            "more than once",
        ),
        (
            {
                "name": "x",
                "report": "heatmap",
                "base": {"swarm": {"duration_s": 5}},
                "axes": [
                    {"name": "a", "key": "swarm.distances_m", "values": [[1], [2]]},
                    {"name": "b", "key": "control.multiplier_M", "values": [1]},
                    {"name": "c", "key": "control.divisor_D", "values": [1]},
                ],
            },
            "same swarm.distances_m",
        ),
    ]
    for data, words in bad:
        with pytest.raises(ConfigError, match=words.replace(".", r"\.")):
            experiments.experiment_from_mapping(data, source="t.yaml")


def test_any_sweep_with_the_generic_report_shows_the_swept_values(tmp_path):
    body = CONTAINMENT_OVER_M.replace("report: containment", "report: generic")
    path = _write(tmp_path, "exp.yaml", body)
    res = run_cli("reproduce", str(path), "--out", str(tmp_path / "out"), "--format", "svg")
    assert res.returncode == 0, res.stderr
    folder = tmp_path / "out" / "m-sweep" / "seed-1"
    summary = json.loads((folder / "m-sweep.json").read_text())
    assert summary["M"] == [2, 6, 10] and summary["dr"] == [6.0, 8.0] and summary["order"] == ["dr", "M"]
    assert np.array(summary["mean"]).shape == (2, 3) and np.array(summary["ci95"]).shape == (2, 3)
    md = (folder / "m-sweep.md").read_text()
    assert "| M | within |" in md and "| 10 |" in md
    svg = (folder / "m-sweep-within.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "95 % CI" in svg
    pd = pytest.importorskip("pandas")
    runs = pd.read_csv(folder / "m-sweep-runs.csv")
    assert sorted(runs["control.multiplier_M"].unique()) == [2, 6, 10]
    within8 = runs[(runs.measure == "within") & (runs.dr_m == 8)].groupby("M")["value"].mean()
    np.testing.assert_allclose(within8.loc[[2, 6, 10]].to_numpy(), summary["mean"][1], atol=1e-4)


def test_generic_report_with_two_axes(tmp_path):
    data = {
        "name": "two",
        "report": "generic",
        "measure": "mean_distance",
        "reps": 2,
        "base": {"swarm": {"duration_s": 10, "robots": 3}},
        "axes": [
            {"name": "M", "key": "control.multiplier_M", "values": [2, 6]},
            {
                "name": "case",
                "values": [
                    {"value": "slow", "set": {"robot.speed_m_s": 0.3}},
                    {"value": "fast", "set": {"robot.speed_m_s": 0.6}},
                ],
            },
        ],
    }
    exp, cells = study.prepare(data)
    s = study.simulate(exp, cells, seed=1, reps=2)
    summary = s.summary()
    assert summary["order"] == ["window", "M", "case"] and np.array(summary["mean"]).shape == (1, 2, 2)
    paths = s.write(tmp_path, snapshots=False)
    assert (tmp_path / "two-mean_distance.png") in paths
    rows = s.run_rows()
    assert {r["robot.speed_m_s"] for r in rows} == {0.3, 0.6} and {r["case"] for r in rows} == {"slow", "fast"}


# --- provenance, tidy tables, result folders -----------------------------------------------------------


def test_provenance_says_how_an_output_was_made(repo_root):
    p = provenance.collect(
        seed=7,
        reps=3,
        config={"control": {"M": 6.0, "x": float("nan")}, "t": (1, 2)},
        command=["/some/where/bin/robot-runtime", "reproduce", "all"],
    )
    assert p["seed"] == 7 and p["reps"] == 3 and p["package"] == "robot-runtime" and p["version"]
    assert p["command"] == ["robot-runtime", "reproduce", "all"]  # no machine paths
    assert p["config"] == {"control": {"M": 6.0, "x": None}, "t": [1, 2]}
    assert p["machine"]["cores"] >= 1 and "numpy" in p["machine"]["libraries"]
    assert p["started_utc"].endswith("+00:00")
    head = subprocess.run(["git", "-C", str(repo_root), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0 and (repo_root / ".git").exists():
        assert p["git"]["commit"] == head.stdout.strip() and isinstance(p["git"]["dirty"], bool)
    assert provenance.git_commit(repo_root / "docs") is None  # not a checkout's top: no commit claimed
    assert provenance.command_line([str(repo_root / "robot_runtime" / "__main__.py"), "run"]) == [
        "python",
        "-m",
        "robot_runtime",
        "run",
    ]
    json.dumps(p)  # plain JSON


def test_json_safe_is_the_one_sanitiser_of_json_outputs():
    import dataclasses
    from pathlib import Path

    import numpy as np

    @dataclasses.dataclass(frozen=True)
    class Point:
        x: float
        where: Path

    data = {1: (np.float64(2.5), np.arange(2)), "p": Point(float("inf"), Path("a/b")), "n": [np.nan, None]}
    assert provenance.json_safe(data) == {"1": [2.5, [0, 1]], "p": {"x": None, "where": "a/b"}, "n": [None, None]}
    assert provenance.json_safe(Point) is Point  # a class is no value to convert


def test_study_files_tables_and_provenance(search_study, tmp_path):
    paths = search_study.write(tmp_path, fmt="png", dpi=60)
    names = {p.name for p in paths}
    assert {
        "small-search-runs.csv",
        "small-search-runs.meta.json",
        "small-search-cells.csv",
        "small-search.json",
        "small-search.md",
        "small-search-found.png",
        "small-search-snapshots.png",
    } <= names
    summary = json.loads((tmp_path / "small-search.json").read_text())
    prov = summary["provenance"]
    assert prov["seed"] == 4 and prov["reps"] == 3 and prov["experiment"] == "small-search"
    cells = prov["config"]["cells"]
    assert [c["labels"] for c in cells] == [["Bounded"], ["d_c = 2"]]
    assert cells[0]["resolved"]["world"]["walls"]["kind"] == "circle"  # fully resolved, per cell
    assert cells[1]["resolved"]["control"]["work_area_radius_m"] == 2
    meta = json.loads((tmp_path / "small-search-runs.meta.json").read_text())
    assert meta["provenance"]["seed"] == 4 and meta["rows"] == len(search_study.run_rows())
    # Tidy: one row per configuration x repetition x measure, swept keys as columns.
    rows = search_study.run_rows()
    measures = {(r["measure"], r["dr_m"], r["t_s"]) for r in rows}
    assert len(rows) == 2 * 3 * len(measures)
    assert {"case", "world.walls.kind", "control.multiplier_M", "rep", "seed", "value"} <= set(rows[0])
    found20 = [r["value"] for r in rows if r["measure"] == "found" and r["t_s"] == 20.0 and r["case"] == "Bounded"]
    assert summary["mean"][0][1] == pytest.approx(np.mean(found20), abs=1e-4)
    pd = pytest.importorskip("pandas")
    df = pd.read_csv(tmp_path / "small-search-runs.csv")  # plain read_csv, no arguments
    assert len(df) == len(rows) and set(df["case"]) == {"Bounded", "d_c = 2"}
    cells_df = pd.read_csv(tmp_path / "small-search-cells.csv")
    assert set(cells_df.columns) >= {"mean", "ci95", "n"} and (cells_df["n"] == 3).all()
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(tmp_path / "small-search-runs.parquet")
    assert table.num_rows == len(rows)
    assert json.loads(table.schema.metadata[b"robot_runtime.provenance"])["seed"] == 4


def test_a_dotted_experiment_name_keeps_every_figure(tmp_path):
    # "v0.35-found" once became "v0.png", and the snapshots figure then overwrote it.
    exp, cells = study.prepare({**SMALL_SEARCH, "name": "search-h0.35"})
    paths = study.simulate(exp, cells, seed=4, reps=2).write(tmp_path, dpi=40)
    names = sorted(p.name for p in paths if p.suffix == ".png")
    assert names == ["search-h0.35-found.png", "search-h0.35-snapshots.png"]
    assert all((tmp_path / n).stat().st_size > 0 for n in names)


def test_the_search_report_names_its_largest_difference_from_the_paper(search_study, tmp_path):
    search_study.write(tmp_path, dpi=40, snapshots=False)
    summary = json.loads((tmp_path / "small-search.json").read_text())
    diffs = summary["difference_from_paper"]["Bounded"]
    assert summary["max_abs_difference_from_paper"] == pytest.approx(max(abs(d) for d in diffs), abs=1e-3)
    worst = max(abs(d) for d in diffs)
    assert f"Largest difference from the paper: {worst:.2f} targets" in (tmp_path / "small-search.md").read_text()


def test_xarray_results_and_dataframes_match_the_tidy_table(search_study, tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("xarray")
    within = search_study.array("within")
    assert within.dims == ("case", "rep", "dr") and list(within.coords["case"].values) == ["Bounded", "d_c = 2"]
    assert within.shape == (2, 3, 1) and list(within.coords["rep"].values) == [0, 1, 2]
    np.testing.assert_array_equal(within.sel(case="d_c = 2").values[:, 0], search_study.run_results[1].within[:, 0])
    assert json.loads(within.attrs["provenance"])["seed"] == search_study.seed
    found = search_study.array("found")
    assert found.dims == ("case", "rep", "t_s") and 10.0 in found.coords["t_s"].values
    mean, ci = api.mean_ci(found, "rep")
    assert mean.dims == ("case", "t_s") and np.all(np.diff(mean.values, axis=1) >= 0)
    with pytest.raises(KeyError):
        within.sel(case="nope")
    assert search_study.cells[1].labels["case"] == "d_c = 2" and search_study.cells[1].labels[0] == "d_c = 2"
    # The dataset, the DataFrame and the CSV are one table: every run's value of every measure.
    search_study.write(tmp_path, dpi=40, snapshots=False)
    csv = pd.read_csv(tmp_path / "small-search-runs.csv")
    frame = search_study.to_dataframe()
    assert frame["t_s"].dtype == "float64" and frame["dr_m"].dtype == "float64" and frame["rep"].dtype == "int64"
    pd.testing.assert_frame_equal(frame, csv, check_dtype=False)
    parquet = pd.read_parquet(tmp_path / "small-search-runs.parquet")
    assert parquet["t_s"].dtype == "float64" and parquet["t_s"].isna().sum() == csv["t_s"].isna().sum()
    ds = search_study.dataset()
    for _, row in csv.iterrows():
        var = ds[row["measure"]]
        where = {"case": row["case"], "rep": row["rep"]}
        if "dr" in var.dims:
            where["dr"] = row["dr_m"]
        if "t_s" in var.dims:
            where["t_s"] = row["t_s"]
        assert float(var.sel(**where)) == pytest.approx(row["value"], abs=1e-12)
    import xarray as xr

    nc = xr.open_dataset(tmp_path / "small-search.nc", engine="scipy")
    np.testing.assert_array_equal(nc["within"].values, ds["within"].values)
    assert json.loads(nc.attrs["provenance"])["seed"] == search_study.seed
    nc.close()
    assert set(search_study.to_dataframe(per="cell")["measure"]) >= {"within", "found", "mean_distance"}


def test_a_failing_figure_keeps_the_tables_and_the_json(search_study, tmp_path, monkeypatch):
    from robot_runtime.swarm.reporting import ReportError

    def broken(*args, **kwargs):
        raise IndexError("list index out of range")

    monkeypatch.setattr(figures, "plot_search", broken)
    with pytest.raises(ReportError, match="search curves: IndexError") as err:
        search_study.write(tmp_path, dpi=50)
    assert "the results are written" in str(err.value)
    for name in (
        "small-search-runs.csv",
        "small-search-cells.csv",
        "small-search.json",
        "small-search.md",
        "small-search-snapshots.png",
    ):
        assert (tmp_path / name).exists(), name
    assert not (tmp_path / "small-search-found.png").exists()


def test_reproduce_never_overwrites_and_separates_seeds(tmp_path):
    path = _write(
        tmp_path,
        "exp.yaml",
        CONTAINMENT_OVER_M.replace("report: containment", "report: generic").replace(
            "values: [2, 6, 10]", "values: [2]"
        ),
    )
    out = tmp_path / "res"
    first = run_cli("reproduce", str(path), "--out", str(out), "--seed", "1", "--reps", "2")
    assert first.returncode == 0, first.stderr
    seed1 = out / "m-sweep" / "seed-1" / "m-sweep.json"
    before = seed1.read_text()
    again = run_cli("reproduce", str(path), "--out", str(out), "--seed", "1", "--reps", "2")
    assert again.returncode == 2 and "already holds results" in again.stderr and "--force" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    other = run_cli("reproduce", str(path), "--out", str(out), "--seed", "2", "--reps", "2")
    assert other.returncode == 0 and (out / "m-sweep" / "seed-2" / "m-sweep.json").exists()
    assert seed1.read_text() == before  # seed 2 did not touch seed 1
    stale = seed1.with_name("m-sweep-old.png")
    stale.write_bytes(b"x")
    forced = run_cli("reproduce", str(path), "--out", str(out), "--seed", "1", "--reps", "3", "--force")
    assert forced.returncode == 0, forced.stderr
    assert json.loads(seed1.read_text())["reps"] == 3 and not stale.exists()


def test_claim_dir_leaves_other_files_alone(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    results.claim_dir(tmp_path, "exp")  # only exp* files count as results
    (tmp_path / "exp.json").write_text("{}")
    with pytest.raises(ConfigError, match="already holds results"):
        results.claim_dir(tmp_path, "exp")
    results.claim_dir(tmp_path, "exp", force=True)
    assert not (tmp_path / "exp.json").exists() and (tmp_path / "notes.txt").read_text() == "mine"
    with pytest.raises(ConfigError, match="is a file"):
        results.claim_dir(tmp_path / "notes.txt", "exp")


def test_swarm_and_design_write_provenance_and_refuse_to_overwrite(tmp_path):
    args = [
        "swarm",
        "--reps",
        "3",
        "--seed",
        "5",
        "--set",
        "swarm.duration_s=10",
        "--set",
        "swarm.robots=3",
        "--set",
        "swarm.targets.count=5",
        "--out",
        str(tmp_path),
    ]
    res = run_cli(*args)
    assert res.returncode == 0, res.stderr
    data = json.loads((tmp_path / "swarm.json").read_text())
    assert set(data) >= {"within", "found", "provenance"} and data["provenance"]["seed"] == 5
    assert data["provenance"]["config"]["cells"][0]["resolved"]["swarm"]["robots"] == 3
    assert (tmp_path / "swarm-runs.csv").exists()
    assert run_cli(*args).returncode == 2
    design = run_cli("design", "--dw", "5", "--reps", "2", "--duration", "20", "--out", str(tmp_path / "d"))
    assert design.returncode == 0, design.stderr
    found = json.loads((tmp_path / "d" / "design.json").read_text())
    assert found["goal"]["dw_m"] == 5 and found["provenance"]["reps"] == 2 and "paper_rule" in found


# --- figures a reviewer would accept ---------------------------------------------------------------------


def test_figure_format_and_dpi(search_study, tmp_path):
    from matplotlib.image import imread

    small = search_study.write(tmp_path / "a", dpi=50, snapshots=False)
    large = search_study.write(tmp_path / "b", dpi=100, snapshots=False)
    w_small = imread(next(p for p in small if p.suffix == ".png")).shape[1]
    w_large = imread(next(p for p in large if p.suffix == ".png")).shape[1]
    assert w_large == pytest.approx(2 * w_small, rel=0.05)
    pdf = search_study.write(tmp_path / "c", fmt="pdf", snapshots=False)
    assert next(p for p in pdf if p.suffix == ".pdf").read_bytes()[:5] == b"%PDF-"
    bad = run_cli("reproduce", "containment", "--dpi", "5", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "--dpi" in bad.stderr


def test_search_curves_show_the_paper_and_name_the_interval(search_study):
    fig = figures.search_figure(search_study.summary(), paper=SMALL_SEARCH["paper"], targets=15, title="t")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "Bounded, paper" in labels and "95 % CI of the mean" in labels
    paper_line = next(line for line in ax.get_lines() if line.get_label() == "Bounded, paper")
    assert list(paper_line.get_ydata()) == [5.0, 8.0] and list(paper_line.get_xdata()) == [10.0, 20.0]
    assert ax.get_xlabel() == "time (s)" and ax.get_ylabel() == "targets found (of 15)"


def test_heatmap_panels_share_one_labelled_colour_scale_per_dr():
    summary = {
        "order": ["vn", "dr", "M", "D"],
        "vn": [0, 0.25],
        "dr": [10.0, 16.0],
        "M": [2, 6],
        "D": [1, 10],
        "mean": [
            [[[1.0, 2.0], [3.0, 4.0]], [[5.0, 6.0], [7.0, 8.0]]],
            [[[0.5, 0.6], [0.7, 0.8]], [[2.0, 2.5], [3.0, 9.0]]],
        ],
    }
    fig = figures.heatmap_figure(
        summary,
        axis_labels={"M": "M (turn multiplier)", "D": "D (turn divisor)", "vn": "v_n (nest speed / v_r)"},
        robots=10,
    )
    images = [ax.images[0] for ax in fig.axes if ax.images]
    assert len(images) == 4 and {im.get_clim() for im in images} == {(0.0, 10.0)}
    bars = [ax for ax in fig.axes if not ax.images and ax.get_ylabel().startswith("robots within")]
    assert [b.get_ylabel().splitlines()[0] for b in bars] == ["robots within d_r = 10 m", "robots within d_r = 16 m"]
    panels = [ax for ax in fig.axes if ax.images]
    assert all(ax.get_xlabel() == "D (turn divisor)" for ax in panels)
    assert panels[0].get_title() == "v_n = 0, d_r = 10 m"


def test_snapshot_frame_follows_the_nest_not_lost_robots(search_study):
    from robot_runtime.swarm.world import Recording

    times = np.array([0.0, 10.0])
    robots = np.array([[[1.0, 1.0], [2.0, 0.0]], [[1.5, 1.0], [-100.0, -150.0]]])  # one robot lost far away
    nest = np.array([[0.0, 0.0], [30.0, 0.0]])  # a moving nest
    rec = Recording(times, robots, np.zeros((2, 2)), nest, 10.0, None, None)
    lo, hi = figures.snapshot_frame(rec)
    assert lo[0] <= -14 and hi[0] >= 44 and lo[1] <= -14 and hi[1] >= 14  # d_c + 4 m around the path
    assert lo[0] > -20 and lo[1] > -20  # the lost robot does not stretch it
    fig = figures.snapshot_figure(rec, title="case X")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)" and fig.get_suptitle() == "case X"
    last = fig.axes[1]
    assert "1 outside the frame" in last.get_title()
    marks = [c for c in last.collections if c.get_label().startswith("robot outside")]
    ((x, y),) = marks[0].get_offsets()
    assert x == pytest.approx(lo[0]) and y == pytest.approx(lo[1])  # drawn at the frame's edge


def test_provenance_names_configuration_sources_without_machine_paths(tmp_path):
    from robot_runtime.core import resources
    from robot_runtime.swarm import study

    assert provenance.portable_source(resources.shipped_file("sim.yaml")) == "shipped:sim.yaml"
    assert provenance.portable_source("my.yaml") == "my.yaml" and provenance.portable_source("(mapping)") == "(mapping)"
    inside = Path.cwd() / "sub" / "x.yaml"
    assert provenance.portable_source(str(inside)) == "sub/x.yaml"  # relative to the working directory
    exp, cells = study.prepare("containment")
    made = provenance.collect(config=study._config_provenance(exp, cells))
    assert made["config"]["experiment"]["source"] == "shipped:experiments/containment.yaml"
    res = run_cli("run", "--duration", "2", "--log", str(tmp_path / "run.csv"))
    assert res.returncode == 0, res.stderr
    meta = (tmp_path / "run.meta.json").read_text()
    assert json.loads(meta)["run"]["config_source"] == "shipped:sim.yaml"
    assert str(provenance.PACKAGE_ROOT) not in meta and str(resources.shipped_dir()) not in meta
