"""Tidy result tables and result directories: what a study leaves on disk besides its report.

- ``run_rows``: one row per configuration x repetition x measure (``NAME-runs.csv``), with the
  axis values and the resolved value of every swept key as columns, the run's seed and
  repetition, ``measure``, ``dr_m`` / ``t_s`` where the measure has one, and ``value``;
- ``cell_rows``: the same per configuration x measure with ``mean``, ``ci95`` and ``n``
  (``NAME-cells.csv``);
- ``write_table``: CSV (plain ``pandas.read_csv`` reads it), a ``NAME.meta.json`` sidecar with
  the provenance, and Parquet (provenance in the schema metadata) when pyarrow is installed;
- ``LabelledArray``: deprecated, the study's arrays are xarray ``DataArray`` objects now
  (``swarm.datasets``); kept one release for code that builds one itself;
- ``result_dir`` / ``claim_dir``: ``OUT/NAME/seed-S/``, refused when it already holds results,
  unless forced.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot_runtime.core import provenance as prov
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.files import (
    FOLDER_LOCK_NAME,
    OutputBusyError,
    hold_output,
    output_dir_problem,
    release_output,
)
from robot_runtime.core.schema import to_dict
from robot_runtime.swarm import world
from robot_runtime.swarm.experiments import Cell, Experiment, found_times, mean_ci, measure_samples

MEASURE_COLUMNS = ("measure", "dr_m", "t_s")
#: Columns that are numbers in every row, NaN where a row has none (CSV: empty; Parquet: NaN).
FLOAT_COLUMNS = ("dc_m", "dr_m", "t_s", "value", "mean", "ci95")


def dotted(mapping: Any, key: str) -> Any:
    node = mapping
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def swept_keys(exp: Experiment) -> list[str]:
    keys: list[str] = []
    for axis in exp.axes:
        keys += [k for k in axis.keys if k not in keys]
    return keys


def _scalar(value: Any) -> Any:
    """A table cell: numbers and text as they are, anything else (a list, a point) as JSON text."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return json.dumps(prov.json_safe(value))


def cell_columns(exp: Experiment, cell: Cell) -> dict:
    """The columns that say which configuration a row belongs to."""
    cols: dict = {"experiment": exp.name, "cell": cell.index}
    for axis, label in zip(exp.axes, cell.labels, strict=True):
        cols[axis.name] = _scalar(label)
    resolved = to_dict(cell.config)
    for key in swept_keys(exp):
        if key not in cols:
            cols[key] = _scalar(dotted(resolved, key))
    cols["dc_m"] = cell.config.work_area_radius_m  # d_c even where A_th was given
    return cols


def measure_times(exp: Experiment, cell_list: Sequence[Cell]) -> list[float]:
    times = found_times(exp, list(cell_list))
    if exp.report == "search":  # the curves' grid too, so the figure is one read_csv away
        from robot_runtime.swarm.experiments import curve_times

        times = sorted(set(times) | {round(float(t), 6) for t in curve_times(list(cell_list))})
    return times


def run_rows(exp: Experiment, cell_list: Sequence[Cell], results: Sequence[world.RunResults], seed: int) -> list[dict]:
    """One row per configuration x repetition x measure."""
    rows = []
    times = measure_times(exp, cell_list)
    for cell, res in zip(cell_list, results, strict=True):
        base = cell_columns(exp, cell)
        for measure, dr, t, samples in measure_samples(exp, cell, res, times):
            for rep, value in zip(res.reps, samples, strict=True):
                rows.append(
                    {
                        **base,
                        "seed": int(seed),
                        "rep": int(rep),
                        "measure": measure,
                        "dr_m": dr,
                        "t_s": t,
                        "value": float(value),
                    }
                )
    return rows


def cell_rows(exp: Experiment, cell_list: Sequence[Cell], results: Sequence[world.RunResults]) -> list[dict]:
    """One row per configuration x measure: mean, 95 % CI half-width and the number of runs."""
    rows = []
    times = measure_times(exp, cell_list)
    for cell, res in zip(cell_list, results, strict=True):
        base = cell_columns(exp, cell)
        for measure, dr, t, samples in measure_samples(exp, cell, res, times):
            m, h = mean_ci(samples)
            rows.append(
                {
                    **base,
                    "measure": measure,
                    "dr_m": dr,
                    "t_s": t,
                    "mean": float(m),
                    "ci95": float(h) if math.isfinite(h) else None,
                    "n": int(len(samples)),
                }
            )
    return rows


def _columns(rows: Sequence[dict]) -> list[str]:
    names: list[str] = []
    for row in rows:
        names += [k for k in row if k not in names]
    return names


def write_table(
    path: Path, rows: Sequence[dict], provenance: dict, *, parquet: bool = True, description: str = ""
) -> list[Path]:
    """Write ``rows`` as CSV (+ ``.meta.json`` sidecar, + Parquet when pyarrow is there); the paths."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = _columns(rows)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for row in rows:
            writer.writerow(
                ["" if row.get(n) is None else repr(row[n]) if isinstance(row[n], float) else row[n] for n in names]
            )
    written = [path, prov.write_sidecar(path, provenance, description=description, columns=names, rows=len(rows))]
    if parquet:
        pq_path = write_parquet(path.with_suffix(".parquet"), rows, names, provenance)
        if pq_path is not None:
            written.append(pq_path)
    return written


def write_parquet(path: Path, rows: Sequence[dict], names: Sequence[str], provenance: dict) -> Path | None:
    """The table as Parquet, or None when pyarrow is not installed (the CSV has it all)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for n in names:
        column = [row.get(n) for row in rows]
        kinds = {type(v) for v in column if v is not None}
        if n in FLOAT_COLUMNS:  # NaN, not null, where a row has no d_r or time: what read_csv gives
            column = [math.nan if v is None else float(v) for v in column]
        elif kinds and not kinds <= {int, float, bool} and kinds != {str}:
            column = [None if v is None else str(v) for v in column]  # mixed labels: text
        elif kinds <= {int, float} and float in kinds:
            column = [None if v is None else float(v) for v in column]
        data[n] = column
    table = pa.table(data)
    table = table.replace_schema_metadata({b"robot_runtime.provenance": json.dumps(provenance).encode()})
    pq.write_table(table, path)
    return path


@dataclass(frozen=True)
class LabelledArray:
    """Deprecated: an array with named axes. ``Study.array`` returns an xarray ``DataArray`` now."""

    values: np.ndarray
    dims: tuple[str, ...]
    coords: dict[str, list]
    name: str = ""

    def __post_init__(self) -> None:
        import warnings

        warnings.warn(
            "LabelledArray is deprecated: Study.array() returns an xarray DataArray "
            "(robot_runtime.api.mean_ci for the mean and interval)",
            DeprecationWarning,
            stacklevel=3,
        )
        if len(self.dims) != self.values.ndim:
            raise ValueError(f"{len(self.dims)} names for an array of {self.values.ndim} dimensions")
        for d, n in zip(self.dims, self.values.shape, strict=True):
            if len(self.coords[d]) != n:
                raise ValueError(f"axis {d!r} has {len(self.coords[d])} values for {n} entries")

    def sel(self, **where: Any) -> LabelledArray:
        """The sub-array at the given axis values, e.g. ``sel(dc=8.0, dr=10.0)``."""
        index: list = [slice(None)] * self.values.ndim
        dims = list(self.dims)
        for name, value in where.items():
            if name not in self.dims:
                raise KeyError(f"no axis {name!r}; axes are {', '.join(self.dims)}")
            i = self.dims.index(name)
            try:
                index[i] = self.coords[name].index(value)
            except ValueError:
                raise KeyError(f"{value!r} is not a value of {name!r}: {self.coords[name]}") from None
            dims.remove(name)
        coords = {d: self.coords[d] for d in dims}
        return LabelledArray(np.asarray(self.values[tuple(index)]), tuple(dims), coords, self.name)

    def mean_ci(self, dim: str = "rep") -> tuple[LabelledArray, LabelledArray]:
        """Mean and 95 % confidence half-width over ``dim`` (default: the repetitions)."""
        axis = self.dims.index(dim)
        m, h = mean_ci(self.values, axis=axis)
        dims = tuple(d for d in self.dims if d != dim)
        coords = {d: self.coords[d] for d in dims}
        return LabelledArray(np.asarray(m), dims, coords, self.name), LabelledArray(
            np.asarray(h), dims, coords, f"{self.name} ci95"
        )


def result_dir(out: str | Path, name: str, seed: int) -> Path:
    """Where one study's files go: ``OUT/NAME/seed-S``."""
    return Path(out) / name / f"seed-{int(seed)}"


def claim_dir(path: Path, stem: str, *, force: bool = False, key: str = "--out") -> Path:
    """Make ``path`` ready for a study's files named ``STEM*``; refuse one that already holds some.

    The folder is locked for the rest of the process (``files.hold_output(..., folder=True)``; a
    library caller gives it back with ``release_dir``), so a second study writing into the same
    folder is refused at once instead of mixing its files in. With ``force`` the old files of the
    study (``written_by_study``: ``STEM.*`` and ``STEM-*``) are removed first (nothing else in the
    folder is touched), so no stale figure or table
    of an earlier run is left beside the new ones.
    """
    if not stem or "/" in stem or stem in (".", ".."):  # experiment names are checked; this is the last guard
        raise ConfigError(f"{stem!r} cannot name a study's files", key=key)
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{path} is a file, not a folder for results", key=key)
    problem = output_dir_problem(path)  # a folder that can be created and takes files, before any work
    if problem:
        raise ConfigError(problem, key=key)
    created = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError(f"cannot create the results folder {path}: {err.strerror}", key=key) from None
    lock_dir(path, key=key)
    old = written_by_study(path, stem)
    if old and not force:
        release_dir(path)
        if created:
            path.rmdir()
        raise ConfigError(
            f"{path} already holds results ({old[0].name}, ...); pass --force to replace them, "
            "or choose another --out or --seed",
            key=key,
        )
    for p in old:
        p.unlink()
    return path


def lock_dir(path: Path, *, key: str = "--out") -> None:
    """Hold the lock of the existing results folder ``path`` for the process; busy: one-line ``ConfigError``."""
    try:
        hold_output(path, folder=True)
    except OutputBusyError as err:
        raise ConfigError(str(err), key=key) from None


def written_by_study(path: Path, stem: str) -> list[Path]:
    """The files a study named ``stem`` writes into ``path``: ``STEM.*`` and ``STEM-*`` (its JSON,
    Markdown, tables, sidecars and figures), so ``--force`` never removes a file of another name."""
    if not path.is_dir():
        return []
    return sorted(
        p
        for p in path.iterdir()
        if p.is_file()
        and p.name != FOLDER_LOCK_NAME
        and (p.name.startswith(f"{stem}.") or p.name.startswith(f"{stem}-"))
    )


def release_dir(path: Path) -> None:
    """Give back the lock ``claim_dir`` took (a library call that has written its folder)."""
    release_output(path, folder=True)
