"""A study's results as xarray objects: one ``DataArray`` per measure, one ``Dataset`` for them all.

Dimensions are the experiment's axes (named as in the file), ``rep`` (the repetition number),
and ``dr`` (metres, for ``within`` and ``within_fraction``) or ``t_s`` (seconds, for ``found``)
where the measure has one; coordinates are the axis values in sweep order. The numbers are
those of ``experiments.measure_samples``, the one definition every table uses, so
``dataset().to_dataframe()`` and ``NAME-runs.csv`` hold the same values. Provenance is kept in
``attrs["provenance"]`` as JSON text (what NetCDF attributes can hold), with ``seed``, ``reps``,
``version`` and ``experiment`` as plain attributes beside it.

``write_netcdf`` writes the dataset as NetCDF 3 through scipy (an engine of the ``swarm``
extra), so no HDF5 library is needed; ``mean_ci`` is the mean and 95 % CI over one dimension.
xarray comes with the ``swarm`` extra; without it these raise ``MissingDependencyError``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robot_runtime.core import provenance as prov
from robot_runtime.core.errors import MissingDependencyError
from robot_runtime.core.extras import install_command
from robot_runtime.swarm import world
from robot_runtime.swarm.experiments import Cell, Experiment, measure_samples

#: The dimension a measure has beyond the axes and ``rep``, and its unit.
POINT_DIMS = {"within": ("dr", "m"), "within_fraction": ("dr", "m"), "found": ("t_s", "s")}
UNITS = {
    "within": "robots",
    "within_fraction": "1",
    "found": "targets",
    "mean_distance": "m",
    "mean_distance_first": "m",
    "mean_distance_last": "m",
}


def available() -> bool:
    """xarray is installed (nothing is imported to find out)."""
    import importlib.util

    return importlib.util.find_spec("xarray") is not None


def xarray():
    try:
        import xarray as xr
    except ImportError as err:
        raise MissingDependencyError(f"a study's xarray results need xarray: {install_command('swarm')}") from err
    return xr


def _attrs(exp: Experiment, provenance: dict | None, measure: str | None = None) -> dict:
    out: dict[str, object] = {"experiment": exp.name}
    if measure:
        out.update(measure=measure, units=UNITS.get(measure, ""))
    if provenance:
        out.update(
            seed=provenance.get("seed"),
            reps=provenance.get("reps"),
            version=provenance.get("version"),
            provenance=json.dumps(prov.json_safe(provenance)),
        )
    return {k: v for k, v in out.items() if v is not None}


def measures(exp: Experiment, cell: Cell, res: world.RunResults, times: list[float]) -> list[str]:
    return list(dict.fromkeys(m for m, _, _, _ in measure_samples(exp, cell, res, times)))


def measure_dataarray(
    exp: Experiment,
    cell_list: Sequence[Cell],
    results: Sequence[world.RunResults],
    measure: str,
    times: list[float],
    provenance: dict | None = None,
):
    """One measure over the sweep: dims (*axes, "rep"[, "dr" or "t_s"]) with their values."""
    xr = xarray()
    known = measures(exp, cell_list[0], results[0], times)
    if measure not in known:
        raise KeyError(f"no measure {measure!r} in this study; measures: {', '.join(known)}")
    axes_values = [list(axis.labels) for axis in exp.axes]
    reps = [int(r) for r in results[0].reps]
    point, unit = POINT_DIMS.get(measure, (None, None))
    first = [(dr, t) for m, dr, t, _ in measure_samples(exp, cell_list[0], results[0], times) if m == measure]
    points = [dr if point == "dr" else t for dr, t in first] if point else []
    shape = [len(v) for v in axes_values] + [len(reps)] + ([len(points)] if point else [])
    values = np.full(shape, np.nan)
    for cell, res in zip(cell_list, results, strict=True):
        idx = tuple(axes_values[i].index(lab) for i, lab in enumerate(cell.labels))
        samples = [s for m, _, _, s in measure_samples(exp, cell, res, times) if m == measure]
        values[idx] = np.stack(samples, axis=-1) if point else samples[0]
    dims = [*(a.name for a in exp.axes), "rep", *([point] if point else [])]
    coords = {a.name: v for a, v in zip(exp.axes, axes_values, strict=True)} | {"rep": reps}
    if point:
        coords[point] = xr.Variable(point, np.asarray(points, float), attrs={"units": unit})
    return xr.DataArray(values, dims=dims, coords=coords, name=measure, attrs=_attrs(exp, provenance, measure))


def study_dataset(
    exp: Experiment,
    cell_list: Sequence[Cell],
    results: Sequence[world.RunResults],
    times: list[float],
    provenance: dict | None = None,
):
    """Every measure of the study as one ``Dataset`` (variables named as the ``measure`` column)."""
    xr = xarray()
    arrays = [
        measure_dataarray(exp, cell_list, results, m, times, provenance)
        for m in measures(exp, cell_list[0], results[0], times)
    ]
    for a in arrays:
        a.attrs = {k: v for k, v in a.attrs.items() if k in ("measure", "units")}  # provenance once, below
    return xr.Dataset({a.name: a for a in arrays}, attrs=_attrs(exp, provenance))


def mean_ci(array, dim: str = "rep"):
    """Mean and 95 % confidence half-width (Student's t) of a ``DataArray`` over ``dim``."""
    xr = xarray()
    from robot_runtime.swarm.experiments import mean_ci as _mean_ci

    axis = array.dims.index(dim)
    m, h = _mean_ci(array.values, axis=axis)
    keep = [d for d in array.dims if d != dim]
    coords = {d: array.coords[d] for d in keep if d in array.coords}
    mean = xr.DataArray(np.asarray(m), dims=keep, coords=coords, name=array.name, attrs=dict(array.attrs))
    half = xr.DataArray(
        np.asarray(h),
        dims=keep,
        coords=coords,
        name=f"{array.name}_ci95",
        attrs={**array.attrs, "description": f"95 % CI half-width over {dim} (Student's t)"},
    )
    return mean, half


def write_netcdf(dataset, path: Path) -> Path | None:
    """``dataset`` as NetCDF 3 (scipy engine); None when xarray or scipy is missing (the tables hold it all)."""
    try:
        import scipy.io  # noqa: F401  (the engine xarray writes NetCDF 3 with)
    except ImportError:
        return None
    out = dataset.copy()
    for name in list(out.coords):  # NetCDF 3 has no 64-bit integers and no mixed-type text
        coord = out.coords[name]
        if coord.dtype == object:
            out = out.assign_coords({name: [str(v) for v in coord.values]})
        elif coord.dtype.kind in "iu":
            out = out.assign_coords({name: coord.values.astype(np.int32)})
    out.to_netcdf(path, engine="scipy", format="NETCDF3_64BIT")
    return path
