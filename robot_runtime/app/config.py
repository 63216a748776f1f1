"""The one configuration loader: runtime files, swarm files and experiment cells into frozen dataclasses.

Sections (all keys carry units in their names; ``robot-runtime config-keys`` lists them all):

- ``robot``: name, speed, body radius, and ``robot.motion`` (``model.motion.MotionRealism``: heading
  and speed noise, acceleration limits of the simulated wheels; none by default);
- ``control``: the chemotaxis controller (rate, block size, P_b, M, D, the work area as either
  ``work_area_radius_m`` (d_c) or ``threshold_level`` (A_th), turn mode and rate, stale rule);
- ``sound_model``: A0, alpha_per_m, Ae, sigma, or ``include: FILE`` naming a fitted model
  (written by ``robot-runtime calibrate fit``; a path relative to the config file);
- ``nest``: motion (stationary, line, sweep), its path and speed fraction, pause distance, volume;
- ``world``: the simulated world (walls, start distances), used only by simulated backends;
- ``backends``: ``microphone``, ``speaker``, ``base``, each ``{backend: NAME, ...}`` whose other
  keys are validated by that backend's own settings class;
- ``run``: duration, clock (``sim`` jumps, ``wall`` is real time), seed.

``parse`` validates these sections for every kind of file; a caller adds its own sections (the
swarm simulator adds ``swarm``) and gets them validated by the same code with the same messages.
``RobotSections`` defines each derived value once (A_th, d_c, the nest's actual speed and path), for the
runtime's ``RuntimeConfig`` and the swarm's ``SwarmConfig`` alike. ``read_sound_model_file`` is
the one reader of sound-model files, for ``include:`` and for the calibration tools.

Every error is a ``ConfigError`` with one line naming the file, the key, the value and what is
allowed. ``--set key=value`` overrides are applied to the YAML data before validation, so they are
validated exactly like the file.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_runtime.app import consistency
from robot_runtime.core import resources
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build, did_you_mean, spec, to_dict
from robot_runtime.core.yaml_io import parse_yaml, read_yaml
from robot_runtime.drivers import registry
from robot_runtime.model.controller import ControllerParams
from robot_runtime.model.motion import MotionRealism
from robot_runtime.model.nest import NestPath, nest_path
from robot_runtime.model.sound_model import SoundModel

log = logging.getLogger(__name__)

#: The longest run accepted (s): about 11.6 days, beyond any battery; 1e300 would never end.
MAX_DURATION_S = 1e6
DEFAULT_CONFIG = resources.config_path(None)  # the shipped sim.yaml, inside the installed package


@dataclass(frozen=True)
class RobotConfig:
    name: str = spec("explorer", doc="robot name (telemetry entity, log headers)")
    speed_m_s: float = spec(0.605, gt=0, le=2.0, doc="forward speed v_r (m/s)")
    radius_m: float = spec(0.176, gt=0, le=1.0, doc="body radius for contact (m)")
    motion: MotionRealism = field(default_factory=MotionRealism)  # simulated bases and the swarm only


@dataclass(frozen=True)
class ControlConfig:
    rate_hz: float = spec(40.0, gt=0, le=1000, doc="control steps per second (dt = 1/rate)")
    block_size: int = spec(40, ge=1, le=100000, doc="samples per block mean (n)")
    base_turn_probability: float = spec(0.0025, gt=0, le=1, doc="P_b, turn probability per step")
    multiplier_M: float = spec(10.0, ge=1, doc="M: P = P_b * M when below threshold and falling")
    divisor_D: float = spec(1000.0, ge=1, doc="D: P = P_b / D when below threshold and rising")
    work_area_radius_m: float | None = spec(None, gt=0, doc="d_c (m); give this or threshold_level")
    threshold_level: float | None = spec(None, gt=0, doc="A_th (level units); give this or d_c")
    turn_mode: str = spec(
        "instant", choices=("instant", "rotate"), doc="instant (simulation) or rotate in place at turn_rate_rad_s"
    )
    turn_rate_rad_s: float = spec(math.pi, gt=0, le=20, doc="rotation rate of rotate-mode turns")
    turn_angle_mean_deg: float = spec(180.0, doc="mean of the random turn angle (deg)")
    turn_angle_std_deg: float = spec(90.0, ge=0, doc="std of the random turn angle (deg)")
    stale_sample_s: float = spec(0.5, gt=0, doc="stop the wheels when the newest sample is older (s)")

    def validate(self) -> None:
        if (self.work_area_radius_m is None) == (self.threshold_level is None):
            raise ConfigError(
                "give exactly one of work_area_radius_m (d_c, metres) and threshold_level (A_th, a level)",
                key="control",
            )

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class NestConfig:
    motion: str = spec("stationary", choices=("stationary", "line", "sweep"), doc="how the nest moves")
    start_xy_m: tuple[float, float] = spec((0.0, 0.0), doc="nest start position (m)")
    heading_deg: float = spec(0.0, doc="direction of a straight-line path (deg)")
    speed_fraction: float = spec(0.0, ge=0, le=1, doc="v_n: nest speed as a fraction of robot speed")
    line_length_m: float = spec(100.0, gt=0, doc="length of a straight-line path (m)")
    sweep_min_xy_m: tuple[float, float] = spec((0.0, 0.0), doc="lower-left corner of the swept area")
    sweep_max_xy_m: tuple[float, float] = spec((100.0, 100.0), doc="upper-right corner of the swept area")
    sweep_lane_spacing_m: float | None = spec(None, gt=0, doc="distance between sweep lanes (m); empty: 2 d_c")
    sweep_inset_m: float | None = spec(None, ge=0, doc="sweep inset from the area's border (m); empty: d_c")
    sweep_passes: int | None = spec(
        None,
        ge=1,
        doc="lawn-mower passes after which the nest stops where the "
        "last one ends (1: vertical lanes only, 2: then horizontal); "
        "empty: sweep again until the run ends",
    )
    pause_distance_m: float = spec(0.1, ge=0, doc="d_n: pause while anything is this close to the front")
    radius_m: float = spec(0.176, gt=0, doc="nest body radius (m)")
    volume: float = spec(1.0, ge=0, le=1, doc="speaker volume (0..1)")


@dataclass(frozen=True)
class WallConfig:
    kind: str = spec("none", choices=("none", "circle", "rectangle"), doc="simulated wall shape")
    center_xy_m: tuple[float, float] = spec((0.0, 0.0), doc="circle centre (m)")
    radius_m: float = spec(14.0, gt=0, doc="circle radius (m)")
    min_xy_m: tuple[float, float] = spec((-1.5, -3.2), doc="rectangle lower-left corner (m)")
    max_xy_m: tuple[float, float] = spec((1.5, 3.2), doc="rectangle upper-right corner (m)")

    def wall(self):
        from robot_runtime.model.walls import Wall

        return Wall(self.kind, self.center_xy_m, self.radius_m, self.min_xy_m, self.max_xy_m)


@dataclass(frozen=True)
class WorldConfig:
    walls: WallConfig = field(default_factory=WallConfig)
    start_distance_m: tuple[float, float] = spec(
        (0.5, 3.0), doc="explorer starts uniformly this far from the nest (m), random heading"
    )
    start_pose: tuple[float, float, float] | None = spec(
        None, doc="fixed start [x_m, y_m, heading_deg] instead of a random one"
    )
    nest_is_obstacle: bool = spec(True, doc="the nest's body triggers the explorer's bumper")

    def validate(self) -> None:
        lo, hi = self.start_distance_m
        if not 0 <= lo <= hi:
            raise ConfigError(
                f"start_distance_m {list(self.start_distance_m)} must be [min, max] with 0 <= min <= max",
                key="world.start_distance_m",
            )


@dataclass(frozen=True)
class RunConfig:
    duration_s: float = spec(600.0, gt=0, le=MAX_DURATION_S, doc="run length (s); --duration overrides")
    clock: str = spec("sim", choices=("sim", "wall"), doc="sim: as fast as possible; wall: real time")
    seed: int = spec(0, ge=0, doc="seed of every random stream of the run; --seed overrides")


@dataclass(frozen=True)
class BackendChoice:
    """A backend name and its validated settings object (``None`` when it has no settings).

    The settings are an instance of the backend's own settings dataclass (``registry.config_class``),
    which only that backend's ``from_config`` knows how to read.
    """

    name: str
    settings: object | None = None


@dataclass(frozen=True)
class BackendsConfig:
    microphone: BackendChoice = field(default_factory=lambda: BackendChoice("sim"))
    speaker: BackendChoice = field(default_factory=lambda: BackendChoice("sim"))
    base: BackendChoice = field(default_factory=lambda: BackendChoice("sim"))


@dataclass(frozen=True)
class RobotSections:
    """The sections a simulation of the robot needs, and the values derived from them (each once).

    ``RuntimeConfig`` (one robot) and the swarm's ``SwarmConfig`` both extend this, so A_th, d_c
    and the nest's speed have one name and one meaning everywhere.
    """

    robot: RobotConfig = field(default_factory=RobotConfig)
    control: ControlConfig = field(default_factory=lambda: ControlConfig(work_area_radius_m=10.0))
    sound_model: SoundModel = field(default_factory=SoundModel)
    nest: NestConfig = field(default_factory=NestConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    @property
    def threshold_level(self) -> float:
        """A_th: given directly, or the mean level at d_c."""
        if self.control.threshold_level is not None:
            return self.control.threshold_level
        radius = self.control.work_area_radius_m
        assert radius is not None  # ControlConfig.validate: exactly one of the two is given
        return self.sound_model.threshold(radius)

    @property
    def work_area_radius_m(self) -> float:
        """d_c: given directly, or the distance at which the mean level falls to A_th."""
        if self.control.work_area_radius_m is not None:
            return self.control.work_area_radius_m
        level = self.control.threshold_level
        assert level is not None  # ControlConfig.validate: exactly one of the two is given
        return float(self.sound_model.distance(level))

    @property
    def nest_moving(self) -> bool:
        return self.nest.motion != "stationary" and self.nest.speed_fraction > 0

    @property
    def nest_speed_m_s(self) -> float:
        """The speed the nest actually moves at (v_n * v_r): 0 for a nest that does not move."""
        return self.nest.speed_fraction * self.robot.speed_m_s if self.nest_moving else 0.0

    @property
    def dt_s(self) -> float:
        return self.control.dt_s

    @property
    def duration_s(self) -> float | None:
        """The run's length: each configuration that extends this defines it."""
        raise NotImplementedError

    def nest_path(self) -> NestPath:
        """The nest's path for the run's length (a sweep covers it): ``duration_s``, which the runtime's
        and the swarm's configurations each define (``run.duration_s``, ``swarm.duration_s``)."""
        return nest_path(self.nest, self.work_area_radius_m, self.robot.speed_m_s, self.duration_s)

    def controller_params(self) -> ControllerParams:
        c = self.control
        return ControllerParams(
            speed_m_s=self.robot.speed_m_s,
            threshold_level=self.threshold_level,
            dt_s=c.dt_s,
            block_size=c.block_size,
            p_base=c.base_turn_probability,
            multiplier_m=c.multiplier_M,
            divisor_d=c.divisor_D,
            turn_mode=c.turn_mode,
            turn_rate_rad_s=c.turn_rate_rad_s,
            turn_mean_rad=math.radians(c.turn_angle_mean_deg),
            turn_std_rad=math.radians(c.turn_angle_std_deg),
        )


@dataclass(frozen=True)
class RuntimeConfig(RobotSections):
    """One robot's configuration: the shared sections plus its backends and run settings."""

    backends: BackendsConfig = field(default_factory=BackendsConfig)
    run: RunConfig = field(default_factory=RunConfig)
    source: str | None = None

    @property
    def duration_s(self) -> float:
        """The run's length (``run.duration_s``)."""
        return self.run.duration_s


# The sections built by ``build`` from their dataclass (``config-keys`` lists them); ``sound_model``
# also takes ``include:`` and ``backends`` is validated per backend, so both have their own readers.
_SECTIONS = {
    "robot": RobotConfig,
    "control": ControlConfig,
    "sound_model": SoundModel,
    "nest": NestConfig,
    "world": WorldConfig,
    "run": RunConfig,
}
SECTION_NAMES = (*_SECTIONS, "backends")
SOUND_MODEL_KEYS = tuple(f.name for f in dataclasses.fields(SoundModel))


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"control.multiplier_M=6"`` -> (["control", "multiplier_M"], 6); the value is YAML."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. --set control.multiplier_M=6")
    value = parse_yaml(raw, f"--set {text!r}") if raw.strip() else None
    return key.strip().split("."), value


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """``data`` with every ``--set`` applied (a copy). Backend switches go first, so that
    ``--set backends.base.backend=sim --set backends.base.X=...`` keeps X while the file's settings
    of the old backend, which the new one would reject as unknown keys, are dropped (one note each)."""
    data = copy.deepcopy(data)
    parsed = [(text, *parse_override(text)) for text in overrides]
    switches = [p for p in parsed if _is_backend_switch(p[1])]
    for text, path, value in switches + [p for p in parsed if not _is_backend_switch(p[1])]:
        node = section_at(data, path, f"--set {text!r}")
        if _is_backend_switch(path):
            _drop_other_backend(node, value, text)
        node[path[-1]] = value
    return data


def section_at(data: dict, path: list[str], where: str) -> dict:
    """The mapping of raw configuration ``data`` that holds the dotted key ``path``, made on the way.

    A missing or empty section becomes a mapping, a role's ``base: kobuki`` shorthand becomes
    ``{backend: kobuki}``; a value that is no mapping is refused (``WHERE: 'part' is not a section``).
    """
    node = data
    for part in path[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if isinstance(child, str) and path[:2] == ["backends", part]:  # ``base: kobuki`` shorthand
            child = node[part] = {"backend": child}
        if not isinstance(child, dict):
            raise ConfigError(f"{where}: {part!r} is not a section")
        node = child
    return node


def set_dotted(data: dict, key: str, value: Any) -> None:
    """Set the dotted ``key`` (``control.multiplier_M``) of raw configuration ``data`` in place, as
    ``--set`` does (experiment axes, variants and the design's candidates)."""
    path = key.split(".")
    section_at(data, path, f"cannot set {key!r}")[path[-1]] = value


def _is_backend_switch(path: list[str]) -> bool:
    return len(path) == 3 and path[0] == "backends" and path[2] == "backend"


def _drop_other_backend(section: dict, new_name: Any, text: str) -> None:
    old_name = section.get("backend")
    dropped = [k for k in section if k != "backend"]
    if old_name is None or old_name == new_name or not dropped:
        return
    for k in dropped:
        del section[k]
    log.warning(
        "--set %s: the %s backend's settings from the file (%s) do not apply to %s and were dropped",
        text,
        old_name,
        ", ".join(dropped),
        new_name,
    )


def blame_overrides(err: ConfigError, overrides: list[str] | None) -> ConfigError:
    """``err`` with the command line named as its source when a ``--set`` gave the bad key.

    An error at a key a ``--set`` set (or inside it) is the command line's; an error at a section
    that holds a ``--set`` key (``control``: give exactly one of d_c and A_th) is the file's and the
    command line's together. Any other error stays the file's.
    """
    key = err.key
    if not key or not overrides:
        return err
    detail = str(err).removeprefix(f"{err.source}: ") if err.source else str(err)
    for text in reversed(overrides):
        set_key = text.partition("=")[0].strip()
        if key == set_key or key.startswith((f"{set_key}.", f"{set_key}[")):
            source = f"command line (--set {text})"
        elif set_key.startswith(f"{key}."):
            source = f"{err.source or 'the configuration'} with --set {text}"
        else:
            continue
        blamed = ConfigError(detail, source=source)
        blamed.key = key
        return blamed
    return err


def _sections_mapping(data: Any, source: str | None) -> dict:
    """The file's top level: a mapping of sections (an empty file is an empty mapping)."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"the file must hold a mapping of sections, got {type(data).__name__}", source=source)
    return data


def read_config_data(path: str | Path, overrides: list[str] | None = None) -> dict:
    """A configuration file's sections as plain data, ``--set`` overrides applied (not yet validated)."""
    path = Path(path)
    data = _sections_mapping(read_yaml(path, "configuration file"), str(path))
    return apply_overrides(data, overrides) if overrides else data


def read_sound_model_file(path: str | Path) -> tuple[SoundModel, dict]:
    """A sound-model file (``calibrate fit`` writes them): the model and its ``fit`` record ({} if none).

    The four model keys are required (a silent default would be the paper's hardware, not yours);
    ``fit`` is provenance the runtime ignores. Errors name this file, whoever asked for it.
    """
    source = str(path)
    data = read_yaml(path, "sound-model file")
    keys = ", ".join(SOUND_MODEL_KEYS)
    if not isinstance(data, dict):
        got = "an empty file" if data is None else f"a {type(data).__name__}"
        raise ConfigError(f"expected a mapping with the keys {keys}, got {got}", source=source)
    fit = data.get("fit") or {}
    if not isinstance(fit, dict):
        raise ConfigError(f"expected a mapping, got {fit!r}", source=source, key="fit")
    values = {k: v for k, v in data.items() if k != "fit"}
    model = build(SoundModel, values, source=source)
    missing = [k for k in SOUND_MODEL_KEYS if k not in values]
    if missing:
        raise ConfigError(
            f"required key(s) missing: {', '.join(missing)} (a sound-model file needs all "
            f"of {keys}; write one with 'robot-runtime calibrate fit')",
            source=source,
        )
    return model, fit


def read_sound_model(data: Any, source: str | None, base_dir: Path) -> SoundModel:
    """The ``sound_model`` section (inline keys and/or ``include: FILE``), validated."""
    if data is None:
        return SoundModel()
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping of settings, got {data!r}", source=source, key="sound_model")
    data = dict(data)
    include = data.pop("include", None)
    merged: dict = {}
    if include is not None:
        if not isinstance(include, str):
            raise ConfigError(f"{include!r} is not a file name", source=source, key="sound_model.include")
        merged = to_dict(read_sound_model_file((base_dir / include).resolve())[0])
    merged.update(data)  # keys given beside include override the fitted ones
    return build(SoundModel, merged, source=source, prefix="sound_model")


def _backends(data: Any, source: str | None) -> BackendsConfig:
    if data is None:
        return BackendsConfig()
    if not isinstance(data, dict):
        raise ConfigError(f"expected a mapping of roles, got {data!r}", source=source, key="backends")
    roles = ("microphone", "speaker", "base")
    choices = {}
    for role, section in data.items():
        key = f"backends.{role}"
        if role not in roles:
            hint = did_you_mean(role, roles, otherwise=f"roles are {', '.join(roles)}")
            raise ConfigError(f"unknown role{hint}", source=source, key=key)
        if isinstance(section, str):
            section = {"backend": section}
        if not isinstance(section, dict) or "backend" not in section:
            raise ConfigError(f"expected {{backend: NAME, ...}}, got {section!r}", source=source, key=key)
        section = dict(section)
        name = section.pop("backend")
        if not isinstance(name, str):
            raise ConfigError(f"{name!r} is not a backend name", source=source, key=f"{key}.backend")
        cls = registry.config_class(role, name, source=source, key=f"{key}.backend")
        if cls is None:
            if section:
                raise ConfigError(
                    f"backend {name!r} takes no settings, got {', '.join(section)}", source=source, key=key
                )
            settings = None
        else:
            settings = build(cls, section, source=source, prefix=key)
        choices[role] = BackendChoice(name, settings)
    return BackendsConfig(**choices)


def _with_default_work_area(control: Any) -> Any:
    """The raw ``control`` section, given d_c = 10 m (the paper's simulated value) if it has no d_c or A_th."""
    if control is None or (
        isinstance(control, dict) and "work_area_radius_m" not in control and "threshold_level" not in control
    ):
        return {**(control or {}), "work_area_radius_m": 10.0}
    return control


def parse(
    data: Any,
    *,
    source: str | None = None,
    base_dir: Path | None = None,
    extra_sections: Mapping[str, type] | None = None,
) -> tuple[RuntimeConfig, dict[str, Any]]:
    """Validate parsed YAML into a ``RuntimeConfig`` and the caller's ``extra_sections``.

    ``extra_sections`` maps more section names to their dataclasses (the swarm's ``swarm``); they
    are built like every other section and returned by name. ``base_dir`` is where
    ``sound_model.include`` is looked up (the config file's directory; default: the working directory).
    """
    extra = dict(extra_sections or {})
    data = _sections_mapping(data, source)
    known = (*SECTION_NAMES, *extra)
    for key in data:
        if key not in known:
            hint = did_you_mean(key, known, otherwise=f"sections are {', '.join(known)}")
            raise ConfigError(f"unknown section{hint}", source=source, key=str(key))
    data = {**data, "control": _with_default_work_area(data.get("control"))}
    parts = {
        name: build(cls, data.get(name), source=source, prefix=name)
        for name, cls in _SECTIONS.items()
        if name != "sound_model"
    }
    extras = {name: build(cls, data.get(name), source=source, prefix=name) for name, cls in extra.items()}
    sound_model = read_sound_model(data.get("sound_model"), source, base_dir or Path.cwd())
    cfg = RuntimeConfig(
        sound_model=sound_model, backends=_backends(data.get("backends"), source), source=source, **parts
    )
    consistency.check_runtime(cfg, cfg.source)
    return cfg, extras


def from_mapping(data: Any, *, source: str = "<config>", base_dir: Path | None = None) -> RuntimeConfig:
    """Validate already-parsed YAML data into a ``RuntimeConfig``."""
    cfg = parse(data, source=source, base_dir=base_dir)[0]
    # One step at least for any run (the swarm checks its own duration); the explorer also needs
    # a block mean, which ``cli.run`` asks for.
    consistency.check_duration(cfg.run.duration_s, cfg.control, cfg.source, "run.duration_s", blocks=False)
    return cfg


def load(path: str | Path | None = None, overrides: list[str] | None = None) -> RuntimeConfig:
    """Read, override and validate a configuration file: a path, or the name of a shipped one
    (``sim``, ``turtlebot2``, ``nest``, ``kobuki-emulator``); default the shipped ``sim.yaml``."""
    path = resources.config_path(path)
    if not path.exists():
        raise ConfigError(
            f"configuration file not found: {path} (the shipped ones are "
            f"{', '.join(resources.CONFIG_NAMES)}: give --config NAME, or write an editable "
            "copy with robot-runtime config init NAME)"
        )
    try:
        return from_mapping(read_config_data(path, overrides), source=str(path), base_dir=path.resolve().parent)
    except ConfigError as err:
        raise blame_overrides(err, overrides) from None
