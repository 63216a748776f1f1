"""Reading a ``--record`` file back into pandas, with the pinned rerun SDK's own reader.

The SDK's route (``rerun.chunk.RrdReader(path).stream().to_chunks()``) gives one Arrow record
batch per chunk, and the chunks of one entity need not share a schema (a static chunk has no
``step`` column; a later chunk may carry another component), so concatenating their batches
fails. This module does it once, per entity:

- ``read_recording(path)``: ``{entity path: DataFrame}``, one row per logged step sorted by
  ``step``, with ``time_s`` (the ``control_time`` timeline in seconds) and one column per
  component; a one-element list is unwrapped (``Scalars:scalars`` -> a float), a 2-D point or
  vector is split into ``NAME.x`` / ``NAME.y``. Static entities (logged once, no ``step``) come
  back under their path too, with their single row.
- ``scalar_table(path)``: every scalar entity of the recording as one wide table indexed by
  ``step``, the columns named by entity path (``robots/explorer/level/filtered``), ``time_s``
  first: the shape of the run's CSV log.

It needs the ``telemetry`` extra (rerun-sdk, which brings pyarrow) and pandas.
"""

from __future__ import annotations

from pathlib import Path

from robot_runtime.core.errors import InputError, MissingDependencyError
from robot_runtime.core.extras import install_command


def _libraries():
    try:
        import pandas as pd
        import pyarrow as pa
        from rerun.chunk import RrdReader
    except ImportError as err:
        raise MissingDependencyError(
            f"reading a recording needs rerun-sdk and pandas ({err.name} is not "
            f"installed): {install_command('telemetry')}"
        ) from err
    return pd, pa, RrdReader


def _columns(batch, pa) -> dict[str, list]:
    out = {}
    for name in batch.schema.names:
        if name == "rerun.controls.RowId":
            continue
        col = batch.column(name)
        if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
            col = col.cast(pa.int64())  # nanoseconds
        out[name] = col.to_pylist()
    return out


def _tidy(pd, columns: dict[str, list]):
    """One entity's rows as a DataFrame: single values unwrapped, 2-D points split, sorted by step."""
    data: dict[str, list] = {}
    for name, values in columns.items():
        if name == "control_time":
            data["time_s"] = [None if v is None else v / 1e9 for v in values]
            continue
        if all(isinstance(v, list) and len(v) == 1 for v in values if v is not None):
            values = [None if v is None else v[0] for v in values]
        if values and all(isinstance(v, list) and len(v) == 2 for v in values if v is not None):
            data[f"{name}.x"] = [None if v is None else v[0] for v in values]
            data[f"{name}.y"] = [None if v is None else v[1] for v in values]
        else:
            data[name] = values
    frame = pd.DataFrame(data)
    if "step" in frame:
        frame = frame.sort_values("step", kind="stable").reset_index(drop=True)
        frame["step"] = frame["step"].astype("int64")
    return frame


def read_recording(path: str | Path) -> dict:
    """``{entity path: DataFrame}`` of a ``.rrd`` recording (see the module doc)."""
    pd, pa, RrdReader = _libraries()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no recording at {path}")
    parts: dict[tuple[str, str], dict[str, list]] = {}  # (entity, static or temporal) -> columns
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        kind = "temporal" if "step" in batch.schema.names else "static"
        key = (chunk.entity_path.lstrip("/"), kind)
        columns = _columns(batch, pa)
        rows = len(next(iter(columns.values()), []))
        target = parts.setdefault(key, {})
        filled = len(next(iter(target.values()), []))
        for name in set(target) | set(columns):  # chunks of one entity may differ in components
            target.setdefault(name, [None] * filled).extend(columns.get(name, [None] * rows))
    out = {}
    for (entity, kind), columns in sorted(parts.items()):
        if kind == "static" and (entity, "temporal") in parts:
            out[f"{entity}:static"] = _tidy(pd, columns)
        else:
            out[entity] = _tidy(pd, columns)
    return out


def scalar_table(path: str | Path):
    """Every scalar entity as one wide DataFrame indexed by ``step``, ``time_s`` first."""
    pd, _, _ = _libraries()
    series, times = {}, []
    entities = read_recording(path)
    for entity, frame in entities.items():
        if "step" not in frame or "Scalars:scalars" not in frame:
            continue
        indexed = frame.set_index("step")
        values = indexed["Scalars:scalars"]
        width = max((len(v) for v in values if isinstance(v, list)), default=0)
        if width:  # several series on one entity (safety): one column each, named as the viewer names them
            static = entities.get(f"{entity}:static")
            names = (
                static["SeriesLines:names"].iloc[0] if static is not None and "SeriesLines:names" in static else None
            )
            names = names if isinstance(names, list) and len(names) == width else [str(i) for i in range(width)]
            for i, name in enumerate(names):
                series[f"{entity}/{name}"] = values.map(lambda v, i=i: v[i] if isinstance(v, list) else v).astype(
                    "float64"
                )
        else:
            series[entity] = values.astype("float64")
        if "time_s" in indexed:
            times.append(indexed["time_s"])
    table = pd.DataFrame(series)
    if times:
        table.insert(0, "time_s", pd.concat(times).groupby(level=0).first())
    table.index.name = "step"
    return table.sort_index()
