"""Experiment files -> a sweep of configurations, and the statistics of each kind of experiment.

An experiment file (``configs/experiments/*.yaml``) has a ``base`` swarm configuration and a list
of ``axes``; the sweep is their Cartesian product. An axis value is either a number applied to
the axis ``key`` (a dotted key of the swarm configuration, e.g. ``control.multiplier_M``) or a mapping
``{value: LABEL, set: {dotted.key: value, ...}}`` for a case that changes several keys. The
``report`` kind says which statistic is tabulated and how the axes are laid out:

- ``containment``: robots within d_r (rows) for each d_c (columns), ``null`` where d_r < d_c; one
  axis, which must change d_c;
- ``heatmap``: robots within d_r for every (first axis, d_r) panel over the grid of the second
  (rows) and third (columns) axes; three axes;
- ``search``: targets found by each case at ``times_s``; one axis, targets in every cell;
- ``distance``: the explorers' mean distance from the nest in the first and last ``window_s``; one axis;
- ``generic``: any ``measure`` (``within``, ``found``, ``mean_distance``) against one or two
  axes of any keys.

``check_layout`` tells before anything is simulated whether the report can lay out the axes it
is given (a ``ConfigError`` naming the file otherwise). Every cell reports the mean over
repetitions and the half-width of its 95 % confidence interval (Student's t, reps - 1 degrees of
freedom). ``measure_samples`` is the one definition of each measure, for the reports and the
tidy tables alike.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from robot_runtime.app import config as runtime_config
from robot_runtime.core import resources
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build, loader_set, spec
from robot_runtime.core.yaml_io import read_yaml
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import world

EXPERIMENTS_DIR = resources.shipped_file("experiments")  # inside the installed package
EXPERIMENT_NAMES = resources.EXPERIMENT_NAMES


REPORTS = ("containment", "heatmap", "search", "distance", "generic")
MEASURES = ("within", "within_fraction", "found", "mean_distance")

#: Figure labels (with units) of the usual axes, by key or by axis name; an axis's ``label`` wins.
AXIS_LABELS = {
    "control.work_area_radius_m": "d_c (m)",
    "dc": "d_c (m)",
    "control.multiplier_M": "M (turn multiplier)",
    "M": "M (turn multiplier)",
    "control.divisor_D": "D (turn divisor)",
    "D": "D (turn divisor)",
    "nest.speed_fraction": "v_n (nest speed / v_r)",
    "vn": "v_n (nest speed / v_r)",
    "swarm.robots": "robots per run",
    "robot.speed_m_s": "v_r (m/s)",
    "control.base_turn_probability": "P_b (per step)",
}


#: What an experiment name may be: it names a folder under ``--out`` and every file in it.
_PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
#: The most configurations one experiment may sweep (each one is a full set of runs).
MAX_CELLS = 10_000


def _same_value(label: Any) -> Any:
    """Axis values compared as the numbers they are (1 and 1.0 are one value), others as text."""
    if isinstance(label, int | float) and not isinstance(label, bool):
        return float(label)
    return str(label)


@dataclass(frozen=True)
class Axis:
    name: str = spec(doc="label of the axis in tables and JSON")
    values: tuple[Any, ...] = spec(doc="numbers for ``key``, or {value: LABEL, set: {dotted.key: value}}")
    key: str | None = spec(None, doc="dotted configuration key that plain values set")
    label: str | None = spec(None, doc="axis label in figures, with units (default: known keys, else name)")

    @property
    def keys(self) -> tuple[str, ...]:
        """Every dotted key this axis sets (its ``key`` and the keys of its cases' ``set``)."""
        keys = [self.key] if self.key else []
        for v in self.values:
            if isinstance(v, dict):
                keys += [k for k in (v.get("set") or {}) if k not in keys]
        return tuple(keys)

    @property
    def labels(self) -> list:
        return [v.get("value") if isinstance(v, dict) else v for v in self.values]

    @property
    def figure_label(self) -> str:
        return self.label or AXIS_LABELS.get(self.key or "") or AXIS_LABELS.get(self.name) or self.name


@dataclass(frozen=True)
class Experiment:
    name: str = spec(doc="experiment name (file stem)")
    report: str = spec(choices=REPORTS, doc="kind of statistic and layout")
    title: str = spec("", doc="one-line description")
    reps: int = spec(30, ge=2, doc="repetitions per configuration")
    base: dict = spec(
        default_factory=dict,
        doc="the swarm configuration every cell starts from (sections robot, control, sound_model, nest, world, swarm)",
    )
    axes: tuple[Axis, ...] = spec(default_factory=tuple, doc="the sweep")
    times_s: tuple[float, ...] = spec(default_factory=tuple, doc="search: times of the table")
    window_s: float = spec(100.0, gt=0, doc="distance: length of the first and last windows")
    notes: tuple[str, ...] = spec(
        default_factory=tuple,
        doc="statements the report prints under its title (e.g. a modelling inference the settings rest on)",
    )
    paper: dict = spec(default_factory=dict, doc="the paper's values, for comparison")
    snapshot_cell: int | None = spec(
        None,
        ge=0,
        doc="index of the configuration whose run 0 the snapshots "
        "show (default: a typical cell, the median of the sweep's main measure)",
    )
    measure: str = spec(
        "within",
        choices=MEASURES,
        doc="generic: robots within each d_r, targets found at times_s, or the mean distance from the nest",
    )
    source: str | None = loader_set(None)  # the file it was read from
    # The file set window_s: a default window is clipped to the run by the measure, one the file asks
    # for must fit. No setting, so no table, provenance record or study identity shows it.
    window_given: bool = loader_set(False, recorded=False)

    def validate(self) -> None:
        if not _PLAIN_NAME.fullmatch(self.name or "") or self.name in (".", ".."):
            # The name becomes a folder under --out and the stem of every file in it.
            raise ConfigError(
                f"the experiment name {self.name!r} is not a plain name: use letters, digits, "
                "'-', '_' and '.', starting with a letter or digit (no '/', no empty name)",
                key="name",
            )
        for axis in self.axes:
            _check_axis(axis)
        self._check_axes_apart()
        bad_times = [t for t in self.times_s if not (isinstance(t, int | float) and math.isfinite(t) and t >= 0)]
        if bad_times:
            raise ConfigError(
                f"times_s holds {bad_times[0]!r}: give times in seconds from 0 to the run's duration", key="times_s"
            )
        if self.report == "search" and not self.times_s:
            raise ConfigError("a search experiment needs times_s")
        n_cells = math.prod(len(a.values) for a in self.axes)
        if n_cells > MAX_CELLS:
            raise ConfigError(
                f"the sweep has {n_cells:,} cells ({' x '.join(str(len(a.values)) for a in self.axes)}), "
                f"{n_cells * self.reps:,} runs at {self.reps} reps: more than the {MAX_CELLS:,} cells "
                "one experiment may have; sweep fewer values",
                key="axes",
            )

    def _check_axes_apart(self) -> None:
        """No two axes share a name or set the same key."""
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise ConfigError(f"two axes are named {sorted({n for n in names if names.count(n) > 1})[0]!r}")
        for i, a in enumerate(self.axes):
            for b in self.axes[i + 1 :]:
                both = [k for k in a.keys if k in b.keys]
                if both:
                    raise ConfigError(
                        f"axes {a.name!r} and {b.name!r} both set {both[0]}: each cell would take "
                        "the second axis's value, so the first axis would sweep nothing"
                    )


def _check_axis(axis) -> None:
    """One axis: values given, each a plain value (with the axis's key) or a case {value, set}, none twice."""
    if not axis.values:
        raise ConfigError(f"axis {axis.name!r} has no values")
    for v in axis.values:
        _check_axis_value(axis, v)
    labels = [_same_value(lab) for lab in axis.labels]
    twice = [lab for lab in axis.labels if labels.count(_same_value(lab)) > 1]
    if twice:
        raise ConfigError(f"axis {axis.name!r} has the value {twice[0]} more than once (1 and 1.0 are one value)")


def _check_axis_value(axis, v) -> None:
    if not isinstance(v, dict) and axis.key is None:
        raise ConfigError(f"axis {axis.name!r} has plain values but no 'key' to set")
    if isinstance(v, dict) and set(v) - {"value", "set"}:
        raise ConfigError(f"axis {axis.name!r}: a case value takes only 'value' and 'set', got {sorted(v)}")
    if isinstance(v, dict) and not isinstance(v.get("set") or {}, dict):
        raise ConfigError(
            f"axis {axis.name!r}: the case {v.get('value')!r} has 'set' = {v['set']!r}; "
            "'set' is a mapping of dotted keys to values, e.g. {set: {nest.speed_fraction: "
            "0.1}}"
        )


@dataclass(frozen=True)
class Cell:
    """One configuration of the sweep: its axis labels, its index and its validated config."""

    index: int
    labels: Labels | tuple[Any, ...]
    config: swarm_config.SwarmConfig


class Labels(tuple):
    """A cell's axis values, in axis order (``labels[0]``) and by axis name (``labels["M"]``)."""

    names: tuple[str, ...]

    def __new__(cls, values, names) -> Labels:
        obj = super().__new__(cls, values)
        obj.names = tuple(names)
        return obj

    def __getitem__(self, key):
        if isinstance(key, str):
            if key not in self.names:
                raise KeyError(f"no axis {key!r}; axes are {', '.join(self.names) or 'none'}")
            return tuple.__getitem__(self, self.names.index(key))
        return tuple.__getitem__(self, key)

    def keys(self) -> tuple[str, ...]:
        return self.names

    def as_dict(self) -> dict[str, Any]:
        return dict(zip(self.names, self, strict=True))

    def __getnewargs__(self):  # pickled (a Dask task, a copy) with its names
        return tuple(self), self.names


def load_experiment(name_or_path: str | Path) -> Experiment:
    """An experiment by name (a shipped ``experiments/NAME.yaml``) or by file path."""
    path = resources.experiment_path(name_or_path)
    if not path.exists():
        raise ConfigError(f"experiment file not found: {path}; known experiments: {', '.join(EXPERIMENT_NAMES)}")
    return experiment_from_mapping(read_yaml(path, "experiment file"), source=str(path))


def experiment_from_mapping(data: Any, *, source: str | None = None) -> Experiment:
    """An experiment from already-parsed data (the Python API), validated like a file.

    Every configuration of the sweep and the report's layout of the axes are checked now, so a
    bad study stops before anything is simulated.
    """
    exp = replace(
        build(Experiment, data, source=source),
        source=source,
        window_given=isinstance(data, dict) and "window_s" in data,
    )
    check_layout(exp, cells(exp))
    return exp


def _layout_error(exp: Experiment, message: str) -> ConfigError:
    return ConfigError(message, source=exp.source, key="report")


def check_layout(exp: Experiment, cell_list: list[Cell]) -> None:
    """Raise ``ConfigError`` unless the report kind can lay out the experiment's axes and cells."""
    kind, axes = exp.report, exp.axes
    names = ", ".join(a.name for a in axes) or "none"
    wanted = {"containment": (1, 1), "heatmap": (3, 3), "search": (1, 1), "distance": (1, 1), "generic": (1, 2)}
    low, high = wanted[kind]
    if not low <= len(axes) <= high:
        count = f"{low}" if low == high else f"{low} or {high}"
        shape = {
            "containment": " (d_c, in the columns)",
            "heatmap": " (panels, rows, columns; e.g. vn, M, D)",
            "search": " (the cases)",
            "distance": " (the cases)",
            "generic": "",
        }[kind]
        hint = "" if kind == "generic" else "; report: generic plots any measure against one or two axes"
        raise _layout_error(
            exp,
            f"report {kind!r} lays out {count} {'axis' if high == 1 else 'axes'}{shape}, "
            f"the file has {len(axes)} ({names}){hint}",
        )
    if kind in ("containment", "heatmap") or (kind == "generic" and exp.measure in ("within", "within_fraction")):
        drs = {tuple(c.config.swarm.distances_m) for c in cell_list}
        if len(drs) > 1:
            raise _layout_error(
                exp, f"report {kind!r} needs the same swarm.distances_m in every cell; set it in base, not in an axis"
            )
    if kind == "containment":
        dcs = [c.config.work_area_radius_m for c in cell_list]
        if len(set(dcs)) != len(dcs):
            axis = axes[0]
            what = f"{axis.name!r}" + (f" ({axis.key})" if axis.key else "")
            raise _layout_error(
                exp,
                f"report 'containment' puts d_c in the columns, but axis {what} does not "
                f"change it (d_c = {', '.join(f'{d:g}' for d in dcs)} m); sweep "
                "control.work_area_radius_m, or use report: generic for other keys",
            )
    _check_against_cells(exp, cell_list)
    needs_targets = kind == "search" or (kind == "generic" and exp.measure == "found")
    if needs_targets:
        empty = [c for c in cell_list if c.config.swarm.targets.count == 0]
        if empty:
            raise _layout_error(
                exp,
                f"report {kind!r} counts targets found, but the cell "
                f"{cell_name(exp, empty[0])} has swarm.targets.count = 0",
            )


def _check_against_cells(exp: Experiment, cell_list: list[Cell]) -> None:
    """What only the cells can tell: times within the runs, the snapshot cell, the window, the paper's table."""
    shortest = min(run_length_s(c.config) for c in cell_list)
    late = [t for t in exp.times_s if t > shortest]
    if late:
        raise ConfigError(
            f"times_s holds {late[0]:g} s, beyond the {shortest:g} s a run lasts", source=exp.source, key="times_s"
        )
    if exp.snapshot_cell is not None and exp.snapshot_cell >= len(cell_list):
        raise ConfigError(
            f"snapshot_cell is {exp.snapshot_cell}, but the sweep has {len(cell_list)} cell(s) "
            f"(0 to {len(cell_list) - 1})",
            source=exp.source,
            key="snapshot_cell",
        )
    uses_window = exp.report == "distance" or (exp.report == "generic" and exp.measure.startswith("mean_distance"))
    if uses_window and exp.window_given and exp.window_s > shortest:
        raise ConfigError(
            f"window_s is {exp.window_s:g} s, longer than the {shortest:g} s a run lasts",
            source=exp.source,
            key="window_s",
        )
    problem = _paper_shape_problem(exp, cell_list)
    if problem:
        raise ConfigError(problem, source=exp.source, key="paper")


def _paper_shape_problem(exp: Experiment, cell_list: list[Cell]) -> str | None:
    """Why the ``paper`` table cannot be compared with this report's table, or None."""
    paper = exp.paper or {}
    if exp.report == "containment" and "mean" in paper:
        rows, cols = len(cell_list[0].config.swarm.distances_m), len(cell_list)
        mean = paper["mean"]
        if not (
            isinstance(mean, list) and len(mean) == rows and all(isinstance(r, list) and len(r) == cols for r in mean)
        ):
            return (
                f"paper.mean must be {rows} rows (one per d_r) of {cols} values (one per d_c), null where there is none"
            )
    if exp.report == "search":
        times = len(found_times(exp, cell_list))
        cases = {str(lab) for c in cell_list for lab in c.labels}
        for case, row in paper.items():
            if str(case) not in cases:
                return f"paper has the case {case!r}, which no axis value names ({', '.join(sorted(cases))})"
            if not (isinstance(row, list) and len(row) == times):
                return f"paper.{case} must list {times} values, one per time in times_s"
    return None


def cell_name(exp: Experiment, cell: Cell) -> str:
    """``dc=8, M=6``: the cell's axis values, for messages and titles."""
    return ", ".join(f"{a.name}={lab}" for a, lab in zip(exp.axes, cell.labels, strict=True)) or "(the only cell)"


def cells(exp: Experiment) -> list[Cell]:
    """The sweep: one validated configuration per combination of axis values."""
    out = []
    choices = [list(a.values) for a in exp.axes]
    for index, combo in enumerate(itertools.product(*choices)):
        data = copy.deepcopy(exp.base)
        labels = []
        for axis, v in zip(exp.axes, combo, strict=True):
            if isinstance(v, dict):
                labels.append(v.get("value"))
                for k, val in (v.get("set") or {}).items():
                    runtime_config.set_dotted(data, k, val)
            else:
                labels.append(v)
                assert axis.key is not None  # _check_axis_value: plain values come with a key
                runtime_config.set_dotted(data, axis.key, v)
        try:
            cfg = swarm_config.load_config(
                data, source=exp.source, base_dir=Path(exp.source).resolve().parent if exp.source else None
            )
        except ConfigError as err:
            if not exp.axes:
                raise
            key = ", ".join(f"{a.name}={lab}" for a, lab in zip(exp.axes, labels, strict=True))
            raise ConfigError(f"{err} (in the cell {key})") from None
        out.append(Cell(index, Labels(labels, [a.name for a in exp.axes]), cfg))
    return out


def mean_ci(samples: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and 95 % confidence half-width (Student's t) along ``axis``."""
    from scipy import stats

    samples = np.asarray(samples, float)
    n = samples.shape[axis]
    mean = samples.mean(axis=axis)
    if n < 2:
        return mean, np.full_like(mean, np.nan)
    half = stats.t.ppf(0.975, n - 1) * samples.std(axis=axis, ddof=1) / np.sqrt(n)
    return mean, half


def curve_times(cell_list: list[Cell]) -> np.ndarray:
    """The 101 times of a search report's curves (0 to the longest run)."""
    return np.linspace(0.0, max(run_length_s(c.config) for c in cell_list), 101)


def found_by(found_time_s: np.ndarray, times_s) -> np.ndarray:
    """Targets found by each time: (R, K) found times -> (R, len(times))."""
    times = np.asarray(times_s, float)
    return (found_time_s[:, :, None] <= times).sum(axis=1).astype(float)


def json_rounded(a) -> list | float | None:
    """Arrays to JSON lists rounded to 4 decimals, NaN -> null."""
    arr = np.asarray(a, float)
    return [json_rounded(x) for x in arr] if arr.ndim else (None if not np.isfinite(arr) else round(float(arr), 4))


def run_length_s(cfg: swarm_config.SwarmConfig) -> float:
    return cfg.n_steps * cfg.dt_s


def found_times(exp: Experiment, cell_list: list[Cell]) -> list[float]:
    """The times at which targets found are counted: ``times_s``, else five even steps to the end."""
    if exp.times_s:
        return [float(t) for t in exp.times_s]
    end = max(run_length_s(c.config) for c in cell_list)
    return [float(t) for t in np.linspace(0.0, end, 6)[1:]]


def window_steps(exp: Experiment, cfg: swarm_config.SwarmConfig) -> int:
    """How many mean-distance samples (one per block) make ``window_s``."""
    return max(1, int(round(exp.window_s / (cfg.control.block_size * cfg.dt_s))))


def measure_samples(
    exp: Experiment, cell: Cell, res: world.RunResults, times_s: list[float]
) -> list[tuple[str, float | None, float | None, np.ndarray]]:
    """Every measure of one cell as (measure, d_r in m or None, t in s or None, one value per run).

    ``within``: time-averaged robots within each d_r; ``within_fraction``: the same as a share of
    the swarm (0 to 1, so swarms of different sizes compare); ``found``: targets found by each time (when
    the cell has targets); ``mean_distance``: the robots' mean distance from the nest over the whole
    run, and over its first and last ``window_s`` (``mean_distance_first``, ``mean_distance_last``).
    """
    drs = cell.config.swarm.distances_m
    out: list[tuple[str, float | None, float | None, np.ndarray]]
    out = [("within", float(dr), None, res.within[:, k]) for k, dr in enumerate(drs)]
    out += [
        ("within_fraction", float(dr), None, res.within[:, k] / cell.config.swarm.robots) for k, dr in enumerate(drs)
    ]
    if cell.config.swarm.targets.count:
        counts = found_by(res.found_time_s, times_s)
        out += [("found", None, float(t), counts[:, k]) for k, t in enumerate(times_s)]
    w = window_steps(exp, cell.config)
    out += [
        ("mean_distance", None, None, res.mean_distance.mean(axis=1)),
        ("mean_distance_first", None, None, res.mean_distance[:, :w].mean(axis=1)),
        ("mean_distance_last", None, None, res.mean_distance[:, -w:].mean(axis=1)),
    ]
    return out


def generic_points(exp: Experiment, cell_list: list[Cell]) -> tuple[str, list]:
    """The generic report's panels: (their name, their values) for the experiment's measure."""
    if exp.measure in ("within", "within_fraction"):
        return "dr", [float(d) for d in cell_list[0].config.swarm.distances_m]
    if exp.measure == "found":
        return "t_s", found_times(exp, cell_list)
    return "window", ["whole run"]


def _generic(exp: Experiment, results: list[world.RunResults], cell_list: list[Cell]) -> dict:
    names = [a.name for a in exp.axes]
    values = [a.labels for a in exp.axes]
    point_name, points = generic_points(exp, cell_list)
    shape = [len(points), *(len(v) for v in values)]
    mean, ci = np.full(shape, np.nan), np.full(shape, np.nan)
    times = found_times(exp, cell_list)
    for cell, res in zip(cell_list, results, strict=True):
        idx = tuple(values[i].index(lab) for i, lab in enumerate(cell.labels))
        for measure, dr, t, samples in measure_samples(exp, cell, res, times):
            if measure != exp.measure:
                continue
            at = dr if measure in ("within", "within_fraction") else t if measure == "found" else "whole run"
            m, h = mean_ci(samples)
            mean[(points.index(at), *idx)], ci[(points.index(at), *idx)] = m, h
    return {
        "measure": exp.measure,
        point_name: points,
        **dict(zip(names, values, strict=True)),
        "axes": names,
        "mean": json_rounded(mean),
        "ci95": json_rounded(ci),
        "order": [point_name, *names],
    }


def summarise(exp: Experiment, results: list[world.RunResults], cell_list: list[Cell]) -> dict:
    """The experiment's JSON-ready statistics, keyed by its row and column values."""
    kind = exp.report
    names = [a.name for a in exp.axes]
    reps = int(results[0].within.shape[0]) if results else 0
    out: dict = {"experiment": exp.name, "title": exp.title, "report": kind, "reps": reps}
    if kind == "containment":
        dr = list(cell_list[0].config.swarm.distances_m)
        dc = [c.config.work_area_radius_m for c in cell_list]
        mean = np.full((len(dr), len(dc)), np.nan)
        ci = np.full_like(mean, np.nan)
        for j, res in enumerate(results):
            m, h = mean_ci(res.within)
            keep = np.asarray(dr) >= dc[j]
            mean[keep, j], ci[keep, j] = m[keep], h[keep]
        out.update(dc=dc, dr=dr, mean=json_rounded(mean), ci95=json_rounded(ci))
    elif kind == "heatmap":
        axes_values = [list(dict.fromkeys(c.labels[i] for c in cell_list)) for i in range(len(names))]
        dr = list(cell_list[0].config.swarm.distances_m)
        shape = [len(v) for v in axes_values]
        mean = np.full([shape[0], len(dr), *shape[1:]], np.nan)
        ci = np.full_like(mean, np.nan)
        for c, res in zip(cell_list, results, strict=True):
            idx = [axes_values[i].index(c.labels[i]) for i in range(len(names))]
            m, h = mean_ci(res.within)
            for k in range(len(dr)):
                mean[(idx[0], k, *idx[1:])] = m[k]
                ci[(idx[0], k, *idx[1:])] = h[k]
        out.update(
            {names[0]: axes_values[0], "dr": dr}, **{n: v for n, v in zip(names[1:], axes_values[1:], strict=True)}
        )
        out.update(mean=json_rounded(mean), ci95=json_rounded(ci), order=[names[0], "dr", *names[1:]])
    elif kind == "search":
        times = list(exp.times_s)
        case = [c.labels[0] for c in cell_list]
        stats = [mean_ci(found_by(res.found_time_s, times)) for res in results]
        out.update(
            case=case, t_s=times, mean=json_rounded([s[0] for s in stats]), ci95=json_rounded([s[1] for s in stats])
        )
        grid = curve_times(cell_list)
        curves = [mean_ci(found_by(res.found_time_s, grid)) for res in results]
        out["curve"] = {
            "t_s": json_rounded(grid),
            "mean": json_rounded([c[0] for c in curves]),
            "ci95": json_rounded([c[1] for c in curves]),
        }
    elif kind == "distance":
        case = [c.labels[0] for c in cell_list]
        rows = []
        for c, res in zip(cell_list, results, strict=True):
            w = window_steps(exp, c.config)
            first, last = res.mean_distance[:, :w].mean(axis=1), res.mean_distance[:, -w:].mean(axis=1)
            rows.append([mean_ci(first), mean_ci(last)])
        out.update(
            case=case,
            window=[f"first {exp.window_s:g} s", f"last {exp.window_s:g} s"],
            mean=json_rounded([[r[0][0], r[1][0]] for r in rows]),
            ci95=json_rounded([[r[0][1], r[1][1]] for r in rows]),
        )
        # The curve behind the two numbers: one sample per control block, mean and 95 % CI over runs.
        curve_list: list[dict[str, object]] = []
        for c, res in zip(cell_list, results, strict=True):
            m, h = mean_ci(res.mean_distance)
            block_s = c.config.control.block_size * c.config.dt_s
            curve_list.append(
                {
                    "t_s": json_rounded(np.arange(res.mean_distance.shape[1]) * block_s),
                    "mean": json_rounded(m),
                    "ci95": json_rounded(h),
                }
            )
        out["curve"] = curve_list
    elif kind == "generic":
        out.update(_generic(exp, results, cell_list))
    return out
