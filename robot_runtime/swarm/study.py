"""A study: an experiment's sweep simulated, then its tables and its report written, in that order.

``prepare`` loads an experiment (a name, a file or a mapping) and checks, before anything is
simulated, every configuration of the sweep and that the report can lay out its axes.
``simulate`` runs it (in-process or on Dask, identical numbers) into a ``Study``, which holds the
per-run results with their cells and provenance and gives them back as tidy rows, xarray
``DataArray`` / ``Dataset`` objects (``swarm.datasets``) or pandas DataFrames. ``Study.write``
puts the tidy tables (and NetCDF, with xarray) on disk first, then the JSON summary, the figures
and the markdown, so a failing report never loses the simulation.

``single`` wraps one configuration (the ``swarm`` command) as a study without axes.

``claim`` readies a study's folder and its checkpoint (``swarm.checkpoint``) before any work: a
new study starts empty, an interrupted one (same experiment, configuration, seed, repetitions
and version) is resumed from its finished chunks, anything else is refused with one line.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_runtime.core import provenance as prov
from robot_runtime.core.errors import ConfigError, MissingDependencyError
from robot_runtime.core.schema import to_dict
from robot_runtime.swarm import checkpoint, datasets, distributed, experiments, results, world
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm.experiments import Cell, Experiment

#: What the swarm command's study is called (its files: swarm.json, swarm-runs.csv, ...).
SINGLE_NAME = "swarm"


def prepare(experiment: str | Path | Mapping | Experiment) -> tuple[Experiment, list[Cell]]:
    """The experiment and its validated cells; layout problems raise ``ConfigError`` now."""
    if isinstance(experiment, Experiment):
        exp = experiment
        cell_list = experiments.cells(exp)
        experiments.check_layout(exp, cell_list)
        return exp, cell_list
    if isinstance(experiment, Mapping):
        exp = experiments.experiment_from_mapping(dict(experiment), source="(mapping)")
    else:
        exp = experiments.load_experiment(experiment)
    return exp, experiments.cells(exp)


def _config_provenance(exp: Experiment, cell_list: list[Cell]) -> dict:
    return {
        "experiment": to_dict(exp) | {"source": prov.portable_source(exp.source)},
        "cells": [{"cell": c.index, "labels": list(c.labels), "resolved": to_dict(c.config)} for c in cell_list],
    }


def identity(exp: Experiment, cell_list: list[Cell], seed: int, reps: int, chunk_reps: int) -> dict:
    """What a resumed study must share with the interrupted one (not the file's path: it may move)."""
    experiment = {k: v for k, v in to_dict(exp).items() if k != "source"}  # where the file is may change
    configs = {"experiment": experiment, "cells": [to_dict(c.config) for c in cell_list]}
    return checkpoint.identity(exp.name, configs, seed=seed, reps=reps, chunk_reps=chunk_reps)


def claim(
    folder: str | Path,
    stem: str,
    ident: dict,
    total_runs: int,
    *,
    force: bool = False,
    resume: bool = False,
    finished_ok: bool = False,
    key: str = "--out",
) -> checkpoint.ChunkStore:
    """Ready ``folder`` for the study ``stem`` and return its checkpoint (see the module doc).

    ``force`` removes the study's earlier files and chunks first; ``resume`` insists that there is
    an interrupted study to continue. A finished study is never replaced without ``force``: it is
    refused, or with ``finished_ok`` (``reproduce all`` resumed) returned with ``finished`` set,
    for the caller to leave as it is.
    """
    folder = Path(folder)
    chunks = checkpoint.chunk_dir(folder, stem)
    if folder.is_dir():  # a second study writing here is refused before it reads the manifest
        results.lock_dir(folder, key=key)
    if force:
        results.claim_dir(folder, stem, force=True, key=key)
        shutil.rmtree(chunks, ignore_errors=True)
        return checkpoint.ChunkStore(chunks, ident, {}, total_runs=total_runs)
    if (chunks / checkpoint.MANIFEST).exists():
        store = checkpoint.ChunkStore.open(chunks, ident, total_runs=total_runs, key=key)
        if store.finished and finished_ok:
            return store
        if store.finished:
            raise ConfigError(
                f"{folder} already holds results (this study, finished); pass --force to "
                "replace them, or choose another --out or --seed",
                key=key,
            )
        # What an interrupted report left is not a result: it is written again from the chunks.
        results.claim_dir(folder, stem, force=True, key=key)
        return store
    if resume:
        raise ConfigError(f"nothing to resume in {folder}: it holds no interrupted {stem} study", key=key)
    results.claim_dir(folder, stem, force=False, key=key)
    return checkpoint.ChunkStore(chunks, ident, {}, total_runs=total_runs)


@dataclass
class Study:
    """The per-run results of a sweep, with what is needed to label them and say how they were made."""

    experiment: Experiment
    cells: list[Cell]
    run_results: list[world.RunResults]
    seed: int
    reps: int
    provenance: dict
    wall_time_s: float = 0.0
    store: checkpoint.ChunkStore | None = field(default=None, repr=False)
    _summary: dict | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.experiment.name

    @property
    def results(self) -> list[world.RunResults]:
        """Deprecated: ``run_results`` (the old name read like the ``swarm.results`` module)."""
        import warnings

        warnings.warn("Study.results is deprecated: use Study.run_results", DeprecationWarning, stacklevel=2)
        return self.run_results

    @property
    def axes(self) -> dict[str, list]:
        """Each axis name with its values, in sweep order."""
        return {a.name: a.labels for a in self.experiment.axes}

    def summary(self) -> dict:
        """The report's statistics (the JSON file's content, without provenance)."""
        if self._summary is None:
            if self.experiment.axes:
                self._summary = experiments.summarise(self.experiment, self.run_results, self.cells)
            else:
                self._summary = single_summary(self.cells[0].config, self.run_results[0])
        return dict(self._summary)

    def run_rows(self) -> list[dict]:
        """One row per configuration x repetition x measure (the ``NAME-runs.csv`` table)."""
        return results.run_rows(self.experiment, self.cells, self.run_results, self.seed)

    def cell_rows(self) -> list[dict]:
        """One row per configuration x measure with mean, 95 % CI and n (``NAME-cells.csv``)."""
        return results.cell_rows(self.experiment, self.cells, self.run_results)

    def array(self, measure: str = "within"):
        """One measure as an xarray ``DataArray``: dims (*axes, "rep"[, "dr" or "t_s"]), provenance in attrs."""
        return datasets.measure_dataarray(
            self.experiment,
            self.cells,
            self.run_results,
            measure,
            results.measure_times(self.experiment, self.cells),
            self.provenance,
        )

    def dataset(self):
        """Every measure as one xarray ``Dataset`` (``dataset().to_dataframe()``: the runs table's values)."""
        return datasets.study_dataset(
            self.experiment,
            self.cells,
            self.run_results,
            results.measure_times(self.experiment, self.cells),
            self.provenance,
        )

    def to_dataframe(self, per: str = "run"):
        """The tidy table as a pandas DataFrame: ``per="run"`` (every run) or ``"cell"`` (statistics).

        Numeric columns are numbers (a measure without a d_r or a time has NaN there, as in the CSV).
        """
        try:
            import pandas as pd
        except ImportError as err:
            raise MissingDependencyError(
                "Study.to_dataframe needs pandas: pip install 'robot-runtime[swarm]' "
                "(or use run_rows(), cell_rows() or array())"
            ) from err
        if per not in ("run", "cell"):
            raise ValueError(f"per must be 'run' or 'cell', got {per!r}")
        frame = pd.DataFrame(self.run_rows() if per == "run" else self.cell_rows())
        for name in results.FLOAT_COLUMNS:
            if name in frame:
                frame[name] = pd.to_numeric(frame[name], errors="coerce").astype("float64")
        for name in ("cell", "seed", "rep", "n"):
            if name in frame:
                frame[name] = frame[name].astype("int64")
        return frame

    def write(
        self, out_dir: str | Path, *, fmt: str = "png", dpi: int = 200, snapshots: bool = True, parquet: bool = True
    ) -> list[Path]:
        """Tables first (CSV, sidecars, Parquet), then NAME.json, figures and NAME.md; the paths.

        Stopped half-way by a signal, it removes the report files it had written: a folder never
        holds part of a report that looks like a result (the chunks stay; a re-run writes it whole).
        """
        try:
            return self._write(Path(out_dir), fmt=fmt, dpi=dpi, snapshots=snapshots, parquet=parquet)
        except KeyboardInterrupt:  # a stop signal (SignalAbort is one); a failed figure keeps the tables
            for p in results.written_by_study(Path(out_dir), self.name):
                p.unlink(missing_ok=True)
            raise

    def _write(self, out: Path, *, fmt: str, dpi: int, snapshots: bool, parquet: bool) -> list[Path]:
        from robot_runtime.swarm import reporting

        stem = self.name
        tables = results.write_table(
            out / f"{stem}-runs.csv",
            self.run_rows(),
            self.provenance,
            parquet=parquet,
            description="one row per configuration x repetition x measure",
        )
        tables += results.write_table(
            out / f"{stem}-cells.csv",
            self.cell_rows(),
            self.provenance,
            parquet=parquet,
            description="one row per configuration x measure: "
            "mean and 95 % CI half-width (Student's t) over the repetitions",
        )
        summary = self.summary()
        if datasets.available():
            nc = datasets.write_netcdf(self.dataset(), out / f"{stem}.nc")
            if nc is not None:
                tables.append(nc)
        if not self.experiment.axes:
            written = tables + [prov.write_json(out / f"{stem}.json", summary, self.provenance)]
            self._finish()
            return written
        exp = self.experiment
        recording = snap = None
        if snapshots:
            from robot_runtime.swarm import engine

            snap = self.cells[snapshot_index(exp, self.cells, self.run_results)]
            recording = engine.record_run(snap.config, self.seed, snap.index, 0, every_n_steps=40)
        cfg = (snap or self.cells[0]).config
        report = reporting.write_report(
            exp,
            summary,
            out,
            recording=recording,
            wall=cfg.world.walls.wall(),
            provenance=self.provenance,
            timing_s=self.wall_time_s,
            tables=tables,
            fmt=fmt,
            dpi=dpi,
            robots=cfg.swarm.robots,
            targets=cfg.swarm.targets.count,
            snapshot_title=snapshot_title(self, snap) if snap else "",
            targets_box=targets_box(cfg),
            same_size=len({c.config.swarm.robots for c in self.cells}) == 1,
        )
        self._finish()
        return tables + report

    def _finish(self) -> None:
        if self.store is not None and self.store.folder.parent.exists():
            self.store.mark_finished()


def snapshot_index(exp: Experiment, cell_list: list[Cell], res: list[world.RunResults]) -> int:
    """The cell the snapshots show: the file's ``snapshot_cell``, else a typical one.

    Typical: the cell whose main measure (the share of the swarm within d_r, averaged over the
    d_r values, for containment, heat maps and ``within``; targets found by the end for a search;
    the mean distance otherwise) is the median over the cells, so the snapshots show neither the
    best nor a degenerate corner of the sweep.
    """
    import numpy as np

    if exp.snapshot_cell is not None:
        return min(exp.snapshot_cell, len(cell_list) - 1)
    if len(cell_list) < 3:
        return len(cell_list) - 1 if exp.report in ("distance", "search") else 0
    if exp.report == "search" or (exp.report == "generic" and exp.measure == "found"):
        score = [float(np.isfinite(r.found_time_s).sum(axis=1).mean()) for r in res]
    elif exp.report == "distance" or exp.measure == "mean_distance":
        score = [float(r.mean_distance.mean()) for r in res]
    else:
        score = [float(r.within.mean() / c.config.swarm.robots) for r, c in zip(res, cell_list, strict=True)]
    order = sorted(range(len(score)), key=lambda i: (score[i], i))
    return order[len(order) // 2]


def snapshot_title(study: Study, cell: Cell) -> str:
    cfg = cell.config
    nest = f"nest {cfg.nest.motion} at v_n = {cfg.nest.speed_fraction:g}" if cfg.nest_moving else "stationary nest"
    return (
        f"{study.name}, cell {experiments.cell_name(study.experiment, cell)}: run 0 of {study.reps}, "
        f"seed {study.seed}\n{cfg.swarm.robots} robot{'s' if cfg.swarm.robots != 1 else ''}, "
        f"d_c = {cfg.work_area_radius_m:.3g} m, "
        f"M = {cfg.control.multiplier_M:g}, D = {cfg.control.divisor_D:g}, {nest}"
    )


def targets_box(cfg: swarm_config.SwarmConfig) -> tuple | None:
    t = cfg.swarm.targets
    if not t.count:
        return None
    if t.area == "circle":
        c = t.center_xy_m
        return (c[0] - t.radius_m, c[1] - t.radius_m), (c[0] + t.radius_m, c[1] + t.radius_m)
    return tuple(t.min_xy_m), tuple(t.max_xy_m)


def simulate(
    experiment: Experiment,
    cell_list: list[Cell],
    seed: int,
    reps: int,
    *,
    runner: distributed.Runner | None = None,
    workers: int = 0,
    scheduler: str | None = None,
    chunk_reps: int = 30,
    progress: Callable[[int], None] | None = None,
    command: list[str] | None = None,
    store: checkpoint.ChunkStore | None = None,
    **provenance_extra: Any,
) -> Study:
    """Simulate every cell ``reps`` times under master ``seed``; the results as a ``Study``.

    With ``store`` (from ``claim``) every finished chunk is kept on disk and the chunks already
    there are not run again.
    """
    started = prov.now_utc()
    if store is not None and store.done_runs:
        provenance_extra["resumed_with_runs_done"] = store.done_runs  # how much an earlier start had finished
    t0 = time.perf_counter()
    res = distributed.run_sweep(
        [c.config for c in cell_list],
        seed,
        reps,
        runner=runner,
        workers=workers,
        scheduler=scheduler,
        chunk_reps=chunk_reps,
        progress=progress,
        store=store,
    )
    elapsed = time.perf_counter() - t0
    provenance = prov.collect(
        seed=seed,
        reps=reps,
        config=_config_provenance(experiment, cell_list),
        command=command,
        started=started,
        experiment=experiment.name,
        wall_time_s=round(elapsed, 3),
        **provenance_extra,
    )
    return Study(experiment, cell_list, res, int(seed), int(reps), provenance, elapsed, store)


def single(
    cfg: swarm_config.SwarmConfig, *, name: str = SINGLE_NAME, source: str | None = None
) -> tuple[Experiment, list[Cell]]:
    """One configuration as an experiment without axes (what ``swarm`` runs)."""
    exp = Experiment(name=name, report="generic", title="one swarm configuration")
    object.__setattr__(exp, "source", source)
    return exp, [Cell(0, experiments.Labels((), ()), cfg)]


def single_statistics(cfg: swarm_config.SwarmConfig, res: world.RunResults) -> dict:
    """One configuration's numbers, unrounded: ``duration_s``, ``dr`` and ``within`` (mean and 95 %
    CI half-width arrays) and, with targets, ``t_s`` (five times) and ``found`` (mean, half-width)."""
    import numpy as np

    duration_s = experiments.run_length_s(cfg)
    out: dict[str, Any] = {
        "duration_s": duration_s,
        "dr": [float(d) for d in cfg.swarm.distances_m],
        "within": experiments.mean_ci(res.within),
    }
    if cfg.swarm.targets.count:
        out["t_s"] = t_s = np.linspace(0, duration_s, 6)[1:]
        out["found"] = experiments.mean_ci(experiments.found_by(res.found_time_s, t_s))
    return out


def single_summary(cfg: swarm_config.SwarmConfig, res: world.RunResults) -> dict:
    """``swarm.json``: robots within each d_r and, with targets, found at five times (mean, 95 % CI)."""
    stats = single_statistics(cfg, res)
    mean, ci = stats["within"]
    out = {
        "experiment": SINGLE_NAME,
        "reps": int(res.within.shape[0]),
        "robots": cfg.swarm.robots,
        "duration_s": stats["duration_s"],
        "within": {"dr": stats["dr"], "mean": experiments.json_rounded(mean), "ci95": experiments.json_rounded(ci)},
    }
    if "found" in stats:
        fm, fh = stats["found"]
        out["found"] = {
            "t_s": [float(t) for t in stats["t_s"]],
            "mean": experiments.json_rounded(fm),
            "ci95": experiments.json_rounded(fh),
        }
    return out
