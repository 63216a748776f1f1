"""The public Python API: run a swarm study or one robot from a mapping or a file, get labelled results.

::

    from robot_runtime import api

    study = api.run_study("containment", reps=10, seed=1)      # a shipped experiment, a file or a dict
    within = study.array("within")                             # xarray DataArray: dims ("dc", "rep", "dr")
    mean, ci = api.mean_ci(within, "rep")                      # mean and 95 % CI half-width over the runs
    ds = study.dataset()                                       # every measure; provenance in ds.attrs
    df = study.to_dataframe()                                  # one row per configuration x run x measure
    study.write("results/containment/seed-1")                  # the same files as `reproduce`

    summary = api.run_robot({"run": {"duration_s": 60}}, observers=[MyObserver()])

Everything here is a thin layer over the modules the command line uses (``swarm.study``,
``app.explorer``), so a study run from Python and ``robot-runtime reproduce`` give the same
numbers for the same seed. docs/api.md documents every function; ``examples/`` runs them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from robot_runtime.app import config as runtime_config
from robot_runtime.app.records import RunInfo, RunObserver, StepRecord
from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm import results, study
from robot_runtime.swarm.datasets import mean_ci
from robot_runtime.swarm.experiments import EXPERIMENT_NAMES, Experiment
from robot_runtime.swarm.results import LabelledArray  # deprecated: Study.array returns an xarray DataArray
from robot_runtime.swarm.study import Study

__all__ = [
    "EXPERIMENT_NAMES",
    "Experiment",
    "LabelledArray",
    "RunInfo",
    "RunObserver",
    "StepRecord",
    "Study",
    "load_experiment",
    "load_robot_config",
    "load_swarm_config",
    "mean_ci",
    "run_robot",
    "run_study",
    "run_swarm",
]

ConfigSource = str | Path | Mapping | None


def load_robot_config(config: ConfigSource = None, overrides: Sequence[str] = ()) -> runtime_config.RuntimeConfig:
    """A robot's configuration from a file path, a mapping (the YAML's structure) or None (configs/sim.yaml).

    ``overrides`` are ``"dotted.key=value"`` strings, as ``--set`` takes them.
    """
    if isinstance(config, Mapping):
        data = runtime_config.apply_overrides(dict(config), list(overrides))
        return runtime_config.from_mapping(data, source="(mapping)")
    return runtime_config.load(config, list(overrides))


def load_swarm_config(config: ConfigSource = None, overrides: Sequence[str] = ()) -> swarm_config.SwarmConfig:
    """A swarm configuration (robot sections plus ``swarm``) from a path, a mapping or None (defaults, 1500 s)."""
    if isinstance(config, Mapping):
        data = runtime_config.apply_overrides(dict(config), list(overrides))
        return swarm_config.load_config(data, source="(mapping)")
    return swarm_config.load_file(None if config is None else str(config), list(overrides))[0]


def load_experiment(experiment: str | Path | Mapping) -> Experiment:
    """An experiment by name (``containment``...), file path or mapping, checked like ``reproduce`` checks it."""
    return study.prepare(experiment)[0]


def run_study(
    experiment: str | Path | Mapping | Experiment,
    *,
    reps: int | None = None,
    seed: int = 1,
    workers: int = 0,
    scheduler: str | None = None,
    chunk_reps: int = 30,
    out: str | Path | None = None,
    force: bool = False,
    resume: bool = False,
    fmt: str = "png",
    dpi: int = 200,
) -> Study:
    """Simulate an experiment's sweep; with ``out``, also write its files into ``out/NAME/seed-S/``.

    ``reps`` defaults to the experiment's. The experiment and the result folder (when ``out`` is
    given) are checked before anything is simulated; a folder with finished results needs
    ``force=True``. With ``out`` every finished chunk is kept as it completes, and the same call
    on an interrupted folder (``resume=True`` insists on one) runs only what is missing.
    """
    _check_runs(reps=reps, seed=seed, workers=workers, chunk_reps=chunk_reps, reps_optional=True)
    _check_figures(fmt, dpi)
    exp, cells = study.prepare(experiment)
    reps = exp.reps if reps is None else reps
    if reps < 2:
        raise ValueError(f"reps must be at least 2 (a confidence interval needs two runs), got {reps}")
    folder = store = None
    if out is not None:
        folder = results.result_dir(out, exp.name, seed)
        store = study.claim(
            folder,
            exp.name,
            study.identity(exp, cells, seed, reps, chunk_reps),
            len(cells) * reps,
            force=force,
            resume=resume,
            key="out",
        )
    elif resume:
        raise ValueError("resume=True needs out (the folder of the interrupted study)")
    try:
        scale: dict[str, Any] = {"workers": workers, "scheduler": scheduler, "chunk_reps": chunk_reps}
        result = study.simulate(exp, cells, seed, reps, **scale, store=store, entry="robot_runtime.api.run_study")
        if folder is not None:
            result.write(folder, fmt=fmt, dpi=dpi)
    finally:
        if folder is not None:
            results.release_dir(folder)  # a library call gives its folder back when it is done
    return result


def run_swarm(
    config: ConfigSource = None,
    *,
    overrides: Sequence[str] = (),
    reps: int = 30,
    seed: int = 1,
    workers: int = 0,
    scheduler: str | None = None,
    chunk_reps: int = 30,
) -> Study:
    """Simulate one swarm configuration ``reps`` times: a ``Study`` without axes."""
    _check_runs(reps=reps, seed=seed, workers=workers, chunk_reps=chunk_reps)
    cfg = load_swarm_config(config, overrides)
    exp, cells = study.single(cfg, source=None if isinstance(config, Mapping) or config is None else str(config))
    scale: dict[str, Any] = {"workers": workers, "scheduler": scheduler, "chunk_reps": chunk_reps}
    return study.simulate(exp, cells, seed, reps, **scale, entry="robot_runtime.api.run_swarm")


def run_robot(
    config: ConfigSource = None,
    *,
    overrides: Sequence[str] = (),
    observers: Sequence[RunObserver] = (),
    duration_s: float | None = None,
    seed: int | None = None,
    role: str = "explorer",
) -> dict[str, Any]:
    """Run one robot (``explorer`` or ``nest``) through the control loop; returns the run's summary.

    ``observers`` receive ``on_start(RunInfo)``, ``on_step(StepRecord)`` every step and
    ``on_finish(summary)``; they are closed at the end. With the default configuration the
    robot and its nest are simulated and the run is faster than real time.
    """
    observers = _observers(observers)
    if seed is not None:
        _whole("seed", seed, lo=0)
    extra = list(overrides)
    if duration_s is not None:
        extra.append(f"run.duration_s={duration_s}")
    if seed is not None:
        extra.append(f"run.seed={seed}")
    cfg = load_robot_config(config, extra)
    if role == "explorer":
        from robot_runtime.app.explorer import run_explorer

        return run_explorer(cfg, observers)
    if role == "nest":
        from robot_runtime.app.nest_robot import run_nest

        return run_nest(cfg, observers)
    raise ValueError(f"role must be 'explorer' or 'nest', got {role!r}")


# -- the arguments, checked as the command line checks its options (one line, ConfigError) ------


def _whole(name: str, value, *, lo: int, hi: int | None = None) -> int:
    """``value`` must be a whole number (an int, not a bool or a float) within [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be a whole number, got {value!r} ({type(value).__name__})", key=name)
    if value < lo or (hi is not None and value > hi):
        bounds = f"between {lo} and {hi}" if hi is not None else f"at least {lo}"
        raise ConfigError(f"{name} must be {bounds}, got {value}", key=name)
    return value


def _check_runs(*, reps, seed, workers, chunk_reps, reps_optional: bool = False) -> None:
    if not (reps_optional and reps is None):
        _whole("reps", reps, lo=2)  # a confidence interval needs two runs
    _whole("seed", seed, lo=0)
    _whole("workers", workers, lo=0)  # -1 used to wait for workers that never came
    _whole("chunk_reps", chunk_reps, lo=1)


def _check_figures(fmt, dpi) -> None:
    from robot_runtime.swarm.figures import FORMATS

    if fmt not in FORMATS:
        raise ConfigError(f"fmt must be one of {', '.join(FORMATS)}, got {fmt!r}", key="fmt")
    if isinstance(dpi, bool) or not isinstance(dpi, int | float) or not 10 <= dpi <= 2400:
        raise ConfigError(f"dpi must be a number from 10 to 2400, got {dpi!r}", key="dpi")


def _observers(observers) -> list:
    """None is no observers; anything else must be RunObservers."""
    if observers is None:
        return []
    try:
        found = list(observers)
    except TypeError:
        raise ConfigError(
            f"observers must be a list of RunObserver, got {type(observers).__name__}", key="observers"
        ) from None
    wrong = [o for o in found if not isinstance(o, RunObserver)]
    if wrong:
        raise ConfigError(f"observers must be RunObserver instances, got {type(wrong[0]).__name__}", key="observers")
    return found
