"""Reading plain YAML mappings into frozen dataclasses, with validation that teaches.

Every configuration section is a frozen dataclass whose fields carry their unit in the name
(``speed_m_s``) and their allowed range in ``field(metadata=...)``. ``build()`` turns a mapping
into such a dataclass and raises ``ConfigError`` with one line that names the file, the dotted
key, the value and what is allowed. Unknown keys are errors, with a "did you mean" when a known
key is close. This module is shared by the runtime config, the backend configs and the
experiment files, so the policy is written once.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import operator
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from robot_runtime.core.errors import ConfigError


def spec(
    default: Any = dataclasses.MISSING,
    *,
    doc: str = "",
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: tuple[Any, ...] | None = None,
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field with documentation and validation metadata."""
    meta = {"doc": doc, "ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def loader_set(default: Any, *, recorded: bool = True) -> Any:
    """A field the loader fills in (where a file came from, what it gave), never a key of the file.

    ``build`` and ``describe`` skip it, so a file cannot set it and no key table lists it; the
    loader passes it with ``dataclasses.replace``. ``recorded=False`` also leaves it out of
    ``to_dict`` (what provenance and a study's identity record) and of the ``repr``.
    """
    return dataclasses.field(
        default=default, compare=False, kw_only=True, repr=recorded, metadata={"loader_set": True, "recorded": recorded}
    )


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    return getattr(tp, "__name__", str(tp))


def did_you_mean(name: Any, known: Iterable[Any], *, otherwise: str = "", brackets: bool = False) -> str:
    """The hint after an unknown ``name``: ``; did you mean 'x'?`` when a ``known`` name is close
    (``brackets``: `` (did you mean 'x'?)``), else ``; `` + ``otherwise`` (nothing when that is empty).

    The one close-match rule of every message about an unknown key, section, role, choice or backend.
    """
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1)
    if close:
        return f" (did you mean {close[0]!r}?)" if brackets else f"; did you mean {close[0]!r}?"
    return f"; {otherwise}" if otherwise else ""


def _fail(msg: str, source: str | None, key: str) -> typing.NoReturn:
    raise ConfigError(msg, source=source, key=key)


def _coerce(value: Any, tp: Any, source: str | None, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        if len(non_none) == 1:  # "X or nothing": say what is wrong with the X
            return _coerce(value, non_none[0], source, key)
        errors = []
        for alt in non_none:
            try:
                return _coerce(value, alt, source, key)
            except ConfigError as err:
                errors.append(err)
        allowed = " or ".join(_type_name(a) for a in non_none)
        _fail(f"{value!r} is not {allowed}", source, key)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            _fail(f"expected a mapping of settings, got {value!r}", source, key)
        return build(tp, value, source=source, prefix=key)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            _fail(f"expected a list, got {value!r}", source, key)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], source, f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            _fail(f"expected a list of {len(args)} values, got {len(value)}: {value!r}", source, key)
        return tuple(_coerce(v, a, source, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            _fail(f"expected a mapping, got {value!r}", source, key)
        return dict(value)
    if tp is bool:
        if isinstance(value, bool):
            return value
        _fail(f"{value!r} is not true or false", source, key)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(f"{value!r} is not a number", source, key)
        if not math.isfinite(value):
            _fail(f"{value!r} is not a finite number", source, key)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            _fail(f"{value!r} is not an integer", source, key)
        return int(value)
    if tp is str:
        if not isinstance(value, str):
            _fail(f"{value!r} is not a string", source, key)
        return value
    if tp is Any:
        return value
    return value


def _check_range(value: Any, meta: Mapping[str, Any], source: str | None, key: str) -> None:
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        hint = did_you_mean(value, choices, brackets=True)
        _fail(f"{value!r} is not allowed: choose one of {', '.join(map(str, choices))}{hint}", source, key)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        for bound, op, word in (
            ("ge", operator.ge, ">="),
            ("gt", operator.gt, ">"),
            ("le", operator.le, "<="),
            ("lt", operator.lt, "<"),
        ):
            limit = meta.get(bound)
            if limit is not None and not op(value, limit):
                _fail(f"{value!r} is out of range: must be {word} {limit}", source, key)


def build(cls: type, data: dict[str, Any] | None, *, source: str | None = None, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from ``data``; raise ``ConfigError`` naming the bad key."""
    data = {} if data is None else data
    if not isinstance(data, dict):
        _fail(f"expected a mapping of settings, got {data!r}", source, prefix or "(top level)")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and not f.metadata.get("loader_set")}
    for name in data:
        if name not in fields:
            key = f"{prefix}.{name}" if prefix else str(name)
            _fail(f"unknown key{did_you_mean(name, fields, otherwise='known keys: ' + ', '.join(fields))}", source, key)
    kwargs = {}
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name in data:
            value = _coerce(data[name], hints[name], source, key)
            _check_range(value, dict(f.metadata), source, key)
            kwargs[name] = value
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            _fail("required key is missing", source, key)
    try:
        obj = cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as err:
        _fail(str(err), source, prefix or cls.__name__)
    check = getattr(obj, "validate", None)
    if check is not None:
        try:
            check()
        except ConfigError as err:
            if err.source is None:  # name the file, keep the key (the command line may be blamed for it)
                detail = str(err).removeprefix(f"{err.key}: ") if err.key else str(err)
                raise ConfigError(detail, source=source, key=err.key) from None
            raise
    return obj


class KeyInfo(typing.NamedTuple):
    """One documented key: its dotted name, its default value (``REQUIRED`` if it has none), its doc."""

    key: str
    default: Any
    doc: str


class _Required:
    def __repr__(self) -> str:
        return "(required)"


#: The default of a key that has none.
REQUIRED = _Required()


def describe(cls_or_obj: Any, prefix: str = "") -> list[KeyInfo]:
    """Every leaf key of a settings dataclass, with its true default and its documentation.

    Given an instance, its values are the defaults. A nested section's default is the object its
    field's default factory makes, so a default that differs from the nested class's own (the d_c
    of 10 m that ``RobotSections`` gives ``control``) is the one shown.
    """
    obj = None if isinstance(cls_or_obj, type) else cls_or_obj
    cls = type(obj) if obj is not None else cls_or_obj
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if not f.init or f.metadata.get("loader_set"):
            continue
        key = f"{prefix}.{f.name}" if prefix else f.name
        if obj is not None:
            default = getattr(obj, f.name)
        elif f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = REQUIRED
        if dataclasses.is_dataclass(hints[f.name]):
            rows.extend(describe(hints[f.name] if default is REQUIRED else default, key))
            continue
        rows.append(KeyInfo(key, default, f.metadata.get("doc", "")))
    return rows


def to_dict(obj: Any) -> Any:
    """A dataclass as plain YAML-friendly data (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {
            f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.metadata.get("recorded", True)
        }
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj
