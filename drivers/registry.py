"""Backend registry: configuration names -> driver classes, imported only when chosen.

A backend is registered as ``"module:Class"`` strings, never as an imported class, so choosing
``sim`` never imports ``serial`` or ``sounddevice``. Each backend may also name a light config
dataclass (``"module:ConfigClass"``, a module that imports no hardware library) so backend keys
are validated when the configuration is loaded, before any device is touched.

A backend class implements ``from_config(config, context, **inputs) -> instance``; ``context``
is the frozen ``BackendContext`` every backend shares (the clock, the random streams, the control
period, the simulated world or None). ``inputs`` are what the assembly decided for one role: a
microphone gets ``explorer``, where the explorer is in a simulated sound field (a hardware
microphone ignores it).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Literal, overload

from robot_runtime.core import extras
from robot_runtime.core.errors import BackendNotFoundError, MissingDependencyError
from robot_runtime.core.schema import did_you_mean
from robot_runtime.drivers.context import BackendContext, PoseSource
from robot_runtime.drivers.roles import Base, Device, Microphone, Speaker

#: The class every backend of a role derives from.
ROLE_CLASSES: dict[str, type[Device]] = {"microphone": Microphone, "speaker": Speaker, "base": Base}


@dataclass(frozen=True)
class BackendEntry:
    target: str  # "package.module:Class"
    config: str | None = None  # "package.module:ConfigDataclass" (must not import hardware libs)
    summary: str = ""
    extra: str | None = None  # the package extra that provides ``needs`` (core.extras)
    needs: tuple[str, ...] = ()  # import names of the third-party libraries the backend uses


_PKG = "robot_runtime.drivers"

BACKENDS: dict[str, dict[str, BackendEntry]] = {
    "microphone": {
        "sim": BackendEntry(
            f"{_PKG}.sim.microphone:SimMicrophone",
            f"{_PKG}.sim.config:SimMicrophoneConfig",
            "samples the simulated sound field at the robot's position",
        ),
        "sounddevice": BackendEntry(
            f"{_PKG}.audio.microphone:SoundDeviceMicrophone",
            f"{_PKG}.audio.config:MicrophoneConfig",
            "RMS level of a real microphone through PortAudio",
            "robot",
            ("sounddevice",),
        ),
    },
    "speaker": {
        "sim": BackendEntry(
            f"{_PKG}.sim.speaker:SimSpeaker",
            f"{_PKG}.sim.config:SimSpeakerConfig",
            "its volume scales the simulated sound field",
        ),
        "sounddevice": BackendEntry(
            f"{_PKG}.audio.speaker:SoundDeviceSpeaker",
            f"{_PKG}.audio.config:SpeakerConfig",
            "white noise on a real output through PortAudio",
            "robot",
            ("sounddevice",),
        ),
    },
    "base": {
        "sim": BackendEntry(
            f"{_PKG}.sim.base:SimBase",
            f"{_PKG}.sim.config:SimBaseConfig",
            "unicycle kinematics with a bumper at the simulated walls",
        ),
        "kobuki": BackendEntry(
            f"{_PKG}.kobuki.driver:KobukiBase",
            f"{_PKG}.kobuki.config:KobukiConfig",
            "a TurtleBot2 Kobuki base over its USB serial link",
            "robot",
            ("serial",),
        ),
    },
}


def _import(target: str, what: str, extra: str | None) -> Any:
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        # Only a missing third-party library earns an install hint, not a broken module of ours.
        ours = (err.name or "").split(".")[0] == "robot_runtime"
        hint = f"; {extras.install_command(extra)}" if extra and not ours else ""
        raise MissingDependencyError(f"cannot load the {what} ({err}){hint}") from err
    return getattr(module, attr)


def entry(role: str, name: str, *, source: str | None = None, key: str | None = None) -> BackendEntry:
    known = BACKENDS.get(role, {})
    if name not in known:
        raise BackendNotFoundError(
            f"unknown {role} backend {name!r}{did_you_mean(name, known, brackets=True)}; "
            f"choose one of {', '.join(sorted(known))}",
            source=source,
            key=key,
        )
    return known[name]


def config_class(role: str, name: str, *, source: str | None = None, key: str | None = None) -> type | None:
    e = entry(role, name, source=source, key=key)
    if e.config is None:
        return None
    cls: type = _import(e.config, f"{role} backend {name!r} settings", e.extra)
    return cls


@overload
def backend_class(role: Literal["microphone"], name: str) -> type[Microphone]: ...
@overload
def backend_class(role: Literal["speaker"], name: str) -> type[Speaker]: ...
@overload
def backend_class(role: Literal["base"], name: str) -> type[Base]: ...
@overload
def backend_class(role: str, name: str) -> type[Device]: ...
def backend_class(role: str, name: str) -> type[Device]:
    e = entry(role, name)
    cls: type[Device] = _import(e.target, f"{role} backend {name!r}", e.extra)
    return cls


def require(role: str, name: str) -> None:
    """Raise ``MissingDependencyError`` naming the extra when the backend's libraries are not installed.

    Checked without importing anything, so a command can fail before it touches a device.
    """
    e = entry(role, name)
    if e.extra is not None:
        extras.require(e.extra, f"the {role} backend {name!r}", e.needs)


@overload
def create(
    role: Literal["microphone"],
    name: str,
    config: object,
    context: BackendContext,
    *,
    explorer: PoseSource | None = None,
) -> Microphone: ...
@overload
def create(role: Literal["speaker"], name: str, config: object, context: BackendContext) -> Speaker: ...
@overload
def create(role: Literal["base"], name: str, config: object, context: BackendContext) -> Base: ...
def create(role: str, name: str, config: object, context: BackendContext, **inputs: Any) -> Device:
    """Import the chosen backend and build it from its validated config, the context and ``inputs``."""
    cls = backend_class(role, name)
    if not issubclass(cls, ROLE_CLASSES[role]):  # a registration error of ours, not the user's
        raise TypeError(f"{BACKENDS[role][name].target} is not a {ROLE_CLASSES[role].__name__}")
    if issubclass(cls, Microphone):
        return cls.from_config(config, context, **inputs)
    assert issubclass(cls, (Speaker, Base))  # the three roles of ROLE_CLASSES
    return cls.from_config(config, context, **inputs)
