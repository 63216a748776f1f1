"""One configuration of the swarm world: the robot runtime's own sections plus a ``swarm`` section.

A ``SwarmConfig`` is made of the runtime's sections (``robot_runtime.app.config``), so a swarm
simulates exactly the robot a runtime config describes:

- ``robot`` (speed_m_s, radius_m), ``control`` (every key, dt = 1 / rate_hz; d_c = 10 m unless
  d_c or A_th is given), ``sound_model`` (inline or ``include:``), ``nest`` (motion, start,
  speed fraction, pause distance, radius, volume), ``world`` (``walls``, ``start_distance_m``);
- ``swarm``: what only a swarm has (robot count, robot-robot contact, engine, the d_r values of
  the containment statistic, duration, ``targets``). Targets are placed by ``targets.placement``:
  ``uniform-area`` (the default), ``uniform-radius`` (a disc only: r = R u, denser near the
  centre), ``radial-power`` (a disc only: r = R u^p with ``radius_exponent`` p; 0.5 is
  uniform-area, 1 uniform-radius) or ``fixed`` (the same positions in every run, from ``positions_xy_m`` or from
  ``positions_file``, a YAML list of [x, y] pairs relative to the config file: a real arena).

A runtime config file (``configs/sim.yaml``) loads as it is: ``backends`` is validated, then ignored, and
``run.duration_s`` is the duration unless ``swarm.duration_s`` is given. Ignored too: the keys
that only mean something for one robot on a real or simulated base (``robot.name``,
``control.stale_sample_s``, ``world.start_pose``, ``world.nest_is_obstacle``; in the swarm the
nest's body is not an obstacle, as in the paper's simulation). Robots start uniformly over the
area of the annulus ``world.start_distance_m`` around the nest.

``load_config`` is the runtime's own loader (``robot_runtime.app.config.parse``) with the ``swarm``
section added: a file is validated by the same code, with the same messages, whether ``run``,
``swarm`` or ``reproduce`` reads it (its ``backends`` are validated too, then ignored).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_runtime.app import config as runtime_config
from robot_runtime.app.config import RobotSections
from robot_runtime.app.consistency import check_duration
from robot_runtime.core import resources
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build, spec
from robot_runtime.core.yaml_io import read_yaml

PLACEMENTS = ("uniform-area", "uniform-radius", "radial-power", "fixed")
DISC_PLACEMENTS = ("uniform-radius", "radial-power")


@dataclass(frozen=True)
class TargetsConfig:
    count: int = spec(0, ge=0, doc="number of targets (fixed placement: that of the positions)")
    area: str = spec("circle", choices=("circle", "rectangle"), doc="search area shape")
    center_xy_m: tuple[float, float] = spec((0.0, 0.0), doc="circle centre (m)")
    radius_m: float = spec(14.0, gt=0, doc="circle radius (m)")
    min_xy_m: tuple[float, float] = spec((0.0, 0.0), doc="rectangle lower-left corner (m)")
    max_xy_m: tuple[float, float] = spec((100.0, 100.0), doc="rectangle upper-right corner (m)")
    placement: str = spec(
        "uniform-area",
        choices=PLACEMENTS,
        doc="uniform-area, uniform-radius (disc: r = R u), radial-power (disc: r = R u^p) or fixed positions",
    )
    radius_exponent: float | None = spec(
        None,
        gt=0,
        le=4,
        doc="radial-power placement: p in r = R u^p (0.5 uniform over the "
        "area, 1 uniform in radius, larger is denser near the centre)",
    )
    positions_xy_m: tuple[tuple[float, float], ...] = spec((), doc="fixed placement: the [x, y] of every target (m)")
    positions_file: str | None = spec(
        None, doc="fixed placement: a YAML list of [x, y] (m), relative to the config file"
    )

    def validate(self) -> None:
        key = "swarm.targets"
        if self.placement in DISC_PLACEMENTS and self.area != "circle":
            raise ConfigError(
                f"placement '{self.placement}' needs area 'circle' (a rectangle has no radius)", key=f"{key}.placement"
            )
        if self.placement == "radial-power" and self.radius_exponent is None:
            raise ConfigError(
                "placement 'radial-power' needs radius_exponent (0.5 is uniform over the area, 1 uniform in radius)",
                key=f"{key}.radius_exponent",
            )
        if self.placement != "radial-power" and self.radius_exponent is not None:
            raise ConfigError("radius_exponent needs placement 'radial-power'", key=f"{key}.placement")
        given = bool(self.positions_xy_m) or self.positions_file is not None
        if self.placement != "fixed" and given:
            raise ConfigError("positions_xy_m and positions_file need placement 'fixed'", key=f"{key}.placement")
        if self.placement == "fixed":
            if self.positions_file is not None and self.positions_xy_m:
                raise ConfigError("give positions_xy_m or positions_file, not both", key=key)
            if self.positions_file is None and not self.positions_xy_m:
                raise ConfigError("placement 'fixed' needs positions_xy_m or positions_file", key=key)
            if self.positions_xy_m and self.count not in (0, len(self.positions_xy_m)):
                raise ConfigError(
                    f"count {self.count} differs from the {len(self.positions_xy_m)} fixed positions (leave count out)",
                    key=f"{key}.count",
                )


def _read_target_positions(targets: TargetsConfig, source: str | None, base_dir: Path | None) -> TargetsConfig:
    """A fixed placement's ``positions_file`` read into ``positions_xy_m`` (and ``count``)."""
    if targets.placement != "fixed":
        return targets
    if targets.positions_file is not None:
        path = ((base_dir or Path.cwd()) / targets.positions_file).resolve()
        data = read_yaml(path, "target positions file")
        positions = build(_Positions, {"positions_xy_m": data}, source=str(path)).positions_xy_m
        if not positions:
            raise ConfigError("the file lists no target positions", source=str(path))
        targets = dataclasses.replace(targets, positions_xy_m=positions, positions_file=None)
    try:
        targets.validate()
    except ConfigError as err:
        raise ConfigError(str(err), source=source) from None
    return dataclasses.replace(targets, count=len(targets.positions_xy_m))


@dataclass(frozen=True)
class _Positions:
    """A target positions file's content, validated like the inline key."""

    positions_xy_m: tuple[tuple[float, float], ...] = spec((), doc="[x, y] of every target (m)")


@dataclass(frozen=True)
class SwarmSection:
    """The ``swarm`` section: what only a swarm simulation has."""

    robots: int = spec(10, ge=1, doc="exploration robots per run")
    robot_contact: bool = spec(False, doc="robot-robot contact: overlaps are separated, both robots turn")
    engine: str = spec(
        "auto", choices=("auto", "compiled", "plain"), doc="compiled kernel, plain controller steps, or auto (compiled)"
    )
    distances_m: tuple[float, ...] = spec(
        (6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0), doc="d_r values of the containment statistic"
    )
    duration_s: float | None = spec(
        None,
        le=runtime_config.MAX_DURATION_S,
        doc="simulated time; empty: until a moving nest ends its line (default: run.duration_s if the file has it)",
    )
    targets: TargetsConfig = field(default_factory=TargetsConfig)

    def validate(self) -> None:
        if self.duration_s is not None and self.duration_s <= 0:
            raise ConfigError(f"swarm.duration_s must be > 0, got {self.duration_s}")
        if list(self.distances_m) != sorted(self.distances_m) or not self.distances_m:
            raise ConfigError("swarm.distances_m must be a non-empty increasing list")


@dataclass(frozen=True)
class SwarmConfig(RobotSections):
    """One configuration of the swarm world: the runtime's sections plus ``swarm``."""

    swarm: SwarmSection = field(default_factory=SwarmSection)

    def validate(self) -> None:
        if self.swarm.duration_s is None and (not self.nest_moving or self.nest.motion == "sweep"):
            raise ConfigError(
                "swarm.duration_s is required unless the nest moves along a straight line "
                "(a sweep repeats until the run ends)"
            )
        duration = self.swarm.duration_s
        if duration is None:
            duration = self._nest_line_s()
            if duration > runtime_config.MAX_DURATION_S:
                raise ConfigError(
                    f"the nest needs {duration:.3g} s to drive its {self.nest_path().length_m:g} m "
                    f"line at v_n = {self.nest.speed_fraction:g}, more than the "
                    f"{runtime_config.MAX_DURATION_S:g} s a run may last; give swarm.duration_s "
                    "or a faster nest"
                )
        # At least one step; a swarm shorter than a block mean is odd but still a simulation (tests use it).
        check_duration(duration, self.control, None, "swarm.duration_s", blocks=False)

    @property
    def duration_s(self) -> float | None:
        return self.swarm.duration_s

    def _nest_line_s(self) -> float:
        """How long the nest takes to drive its whole line: the run's length without ``swarm.duration_s``."""
        return self.nest_path().length_m / self.nest_speed_m_s

    @property
    def n_steps(self) -> int:
        duration = self.duration_s
        if duration is None:
            duration = self._nest_line_s()
        return max(1, int(round(duration / self.dt_s)))

    @property
    def use_kernel(self) -> bool:
        return self.swarm.engine != "plain"


def load_config(data: Any, source: str | None = None, base_dir: Path | None = None) -> SwarmConfig:
    """Validate YAML data (a swarm file, a runtime config file or an experiment cell) into a ``SwarmConfig``.

    ``base_dir`` is where ``sound_model.include`` is looked up (the config file's directory).
    """
    run, swarm = (data.get("run"), data.get("swarm")) if isinstance(data, dict) else (None, None)
    if isinstance(run, dict) and "duration_s" in run and not (isinstance(swarm, dict) and "duration_s" in swarm):
        # A runtime file's run length is the swarm's, unless the swarm section says otherwise.
        data = {**data, "swarm": {**(swarm if isinstance(swarm, dict) else {}), "duration_s": run["duration_s"]}}
    robot, extra = runtime_config.parse(data, source=source, base_dir=base_dir, extra_sections={"swarm": SwarmSection})
    shared = {f.name: getattr(robot, f.name) for f in dataclasses.fields(RobotSections)}
    section = extra["swarm"]
    section = dataclasses.replace(section, targets=_read_target_positions(section.targets, source, base_dir))
    cfg = SwarmConfig(**shared, swarm=section)
    try:
        cfg.validate()
    except ConfigError as err:
        raise ConfigError(str(err), source=source) from None
    return cfg


def load_file(path: str | Path | None, overrides: list[str]) -> tuple[SwarmConfig, int | None]:
    """(config, ``run.seed`` or None) of a swarm or runtime config file (or a shipped one by name,
    as ``run --config`` takes it) with ``--set`` overrides. Without a file, the defaults with a 1500 s run.
    """
    try:
        if path is None:
            data = runtime_config.apply_overrides({"swarm": {"duration_s": 1500}}, overrides)
            return load_config(data, source="(defaults)"), seed_of(data)
        path = resources.config_path(path)
        data = runtime_config.read_config_data(path, overrides)
        return load_config(data, source=str(path), base_dir=Path(path).resolve().parent), seed_of(data)
    except ConfigError as err:
        raise runtime_config.blame_overrides(err, overrides) from None


def seed_of(data: Any) -> int | None:
    """``run.seed`` of raw config data, if it gives one."""
    run = data.get("run") if isinstance(data, dict) else None
    return run.get("seed") if isinstance(run, dict) and isinstance(run.get("seed"), int) else None
