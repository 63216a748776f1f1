"""The project's only YAML reader: files and ``--set`` values in, plain data or one-line errors out.

Every YAML the project reads (runtime and swarm configurations, experiment files, sound-model
files, ``--set KEY=VALUE`` values) goes through ``read_yaml`` or ``parse_yaml``, so a broken file
gets the same ``ConfigError`` line whichever command reads it: the file, then what is wrong
(not found, a folder or a device, too large, not UTF-8, nested too deeply, too many repeated
aliases, or ``invalid YAML: line L, column C: problem``). ``dump_yaml`` writes the files the
project produces (fitted sound models).

Limits, because a configuration is small and hand-written: at most ``files.MAX_TEXT_BYTES``,
``MAX_DEPTH`` levels of nesting (PyYAML recurses once per level and would die deep inside with
a ``RecursionError``), and at most ``MAX_NODES`` values once aliases are expanded (nine aliases
of nine aliases ... is a billion values in a few lines).

Numbers: YAML 1.1 (PyYAML's default) reads ``1e5`` and ``1.0e6`` as strings; here they are
numbers, as in YAML 1.2 and in every other tool that writes floats. The forms the two versions
read differently are refused with their line: ``010`` (octal 8 in 1.1), ``1:00`` (base 60),
``0b101``, ``1_000``, and the 1.1 booleans ``yes``/``no``/``on``/``off``. A key given twice in one
mapping is refused with its name (PyYAML would silently keep the last value).
"""

from __future__ import annotations

import re
from collections.abc import Hashable
from pathlib import Path
from typing import IO, Any

import yaml

from robot_runtime.core.errors import ConfigError, InputError
from robot_runtime.core.files import read_limited

#: Deepest nesting of mappings and lists accepted.
MAX_DEPTH = 64
#: Most values (scalars, lists, mappings) a document may expand to through its aliases.
MAX_NODES = 200_000

# Exponent forms YAML 1.1 misses: 1e5, 1E-9, 1.0e6, .5e3, 2.e+4 (the dotted, signed ones it knows).
_FLOAT_1_2 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class _Limited(Exception):
    """Raised inside the loader when a limit is hit (turned into a ConfigError outside)."""


class _LimitedLoader(yaml.SafeLoader):
    """``SafeLoader`` that counts nesting depth and the values aliases expand to while composing."""

    def __init__(self, stream: str | bytes | IO[str] | IO[bytes]) -> None:
        super().__init__(stream)
        self._depth = 0
        self._weight: dict[int, int] = {}  # id(node) -> values it stands for, aliases expanded

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Limited(f"is nested more than {MAX_DEPTH} levels deep")
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if id(node) not in self._weight:
            weight = 1
            if isinstance(node, yaml.SequenceNode):
                weight += sum(self._weight.get(id(child), 1) for child in node.value)
            elif isinstance(node, yaml.MappingNode):
                weight += sum(self._weight.get(id(k), 1) + self._weight.get(id(v), 1) for k, v in node.value)
            self._weight[id(node)] = weight
        # An alias returns the anchored node again: counting it again is what expansion costs.
        if self._weight[id(node)] > MAX_NODES:
            raise _Limited(f"expands to more than {MAX_NODES} values through its aliases")
        return node

    # -- YAML 1.2 meanings: what 1.1 (PyYAML) would misread is refused with the key's line --------

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Hashable, Any]:
        """Refuse a key given twice: PyYAML silently keeps the last value."""
        if isinstance(node, yaml.MappingNode):
            seen: dict[object, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    continue  # PyYAML reports an unhashable key itself
                if key in seen:
                    raise _Misread(
                        f"line {key_node.start_mark.line + 1}: the key {key!r} is given twice (first on "
                        f"line {seen[key] + 1}); a YAML reader would silently keep only the last value"
                    )
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        _refuse_1_1_number(node)
        return super().construct_yaml_int(node)

    def construct_yaml_float(self, node: yaml.ScalarNode) -> float:
        _refuse_1_1_number(node)
        return super().construct_yaml_float(node)

    def construct_yaml_bool(self, node: yaml.ScalarNode) -> bool:
        text = node.value
        if text.lower() not in ("true", "false"):
            raise _Misread(
                f"line {node.start_mark.line + 1}: {text!r} is a boolean in YAML 1.1 but a word in "
                "YAML 1.2; write true or false (or quote it to mean the word)"
            )
        return super().construct_yaml_bool(node)


class _Misread(Exception):
    """A form that YAML 1.1 and 1.2 read differently, or a duplicate key (a ConfigError outside)."""


# What YAML 1.1 (PyYAML) reads as numbers but YAML 1.2 does not, or reads differently:
# 010 (octal 8 in 1.1, 10 in 1.2), 1:00 (sexagesimal 60), 0b101, 1_000.
_OCTAL_1_1 = re.compile(r"^[-+]?0[0-9_]+$")
_SEXAGESIMAL = re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?$")


def _refuse_1_1_number(node: yaml.ScalarNode) -> None:
    text = str(node.value)
    where = f"line {node.start_mark.line + 1}: {text!r}"
    if _SEXAGESIMAL.match(text):
        raise _Misread(
            f"{where} is a base-60 number in YAML 1.1 and text in YAML 1.2; write the plain number "
            "(1:00 would be 60), or quote it"
        )
    if _OCTAL_1_1.match(text) and text.lstrip("+-") not in ("0",):
        raise _Misread(
            f"{where} is octal in YAML 1.1 (010 = 8) and decimal in YAML 1.2; write it without the leading zero"
        )
    if text.lower().lstrip("+-").startswith("0b"):
        raise _Misread(f"{where} is binary only in YAML 1.1; write the decimal number")
    if "_" in text:
        raise _Misread(
            f"{where}: digits with underscores are a number in YAML 1.1 but text in YAML 1.2; "
            "write the digits without them"
        )


for _tag, _method in (
    ("tag:yaml.org,2002:int", _LimitedLoader.construct_yaml_int),
    ("tag:yaml.org,2002:float", _LimitedLoader.construct_yaml_float),
    ("tag:yaml.org,2002:bool", _LimitedLoader.construct_yaml_bool),
):
    _LimitedLoader.add_constructor(_tag, _method)
_LimitedLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_1_2, list("-+0123456789."))


def parse_yaml(text: str, source: str) -> Any:
    """The data of YAML ``text``; ``source`` names where it came from in the error message."""
    try:
        return yaml.load(text, Loader=_LimitedLoader)  # noqa: S506 - a SafeLoader subclass
    except _Limited as err:
        raise ConfigError(
            f"refused: the YAML is {err}; a configuration is much simpler than that", source=source
        ) from None
    except _Misread as err:
        raise ConfigError(f"refused: {err}", source=source) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError(f"invalid YAML: {where}{problem}", source=source) from None
    except RecursionError:  # a limit above should stop this first; never a traceback
        raise ConfigError("refused: the YAML is nested too deeply", source=source) from None


def read_yaml(path: str | Path, what: str = "configuration file") -> Any:
    """A YAML file's data, or one ``ConfigError`` line saying why it cannot be read.

    ``what`` names the kind of file in the messages ("sound-model file", "experiment file").
    """
    path = Path(path)
    try:
        raw = read_limited(path, what)
    except InputError as err:
        raise ConfigError(str(err), source=str(path)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise ConfigError(
            f"the {what} is not UTF-8 text (byte 0x{raw[err.start]:02X} on line {line}); save it as UTF-8",
            source=str(path),
        ) from None
    return parse_yaml(text, str(path))


def dump_yaml(data: Any) -> str:
    """``data`` as block-style YAML that keeps the key order (lists of numbers stay on one line)."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
