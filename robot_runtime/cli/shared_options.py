"""Options every command spells the same way, old spellings kept for a release, and ``--json`` output.

- ``add_json(parser)``: ``--json``, the command's result as one JSON document on stdout (other
  messages go to stderr); ``print_json(data)`` writes it through ``core.provenance.json_safe``
  (NaN and infinities become null; dataclasses, numpy numbers and paths plain values).
- ``add_deprecated(parser, old, new)``: ``old`` still works, stores into ``new``'s destination,
  is hidden from ``--help`` and leaves one deprecation note in ``args.deprecation_notes``, which
  ``main`` logs as a warning.
- ``add_overrides(parser)``: ``--set KEY=VALUE`` (repeatable) into ``args.overrides``.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from robot_runtime.core.provenance import json_safe

#: The release after which the old spellings go.
REMOVED_IN = "0.2"


def add_json(parser: argparse.ArgumentParser, what: str = "the summary") -> None:
    parser.add_argument(
        "--json", action="store_true", help=f"print {what} as JSON on stdout (other messages go to stderr)"
    )


def add_overrides(parser: argparse.ArgumentParser, example: str = "control.multiplier_M=6") -> None:
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        dest="overrides",
        help=f"override one setting, e.g. --set {example} (repeatable; robot-runtime config-keys lists the keys)",
    )


class _Deprecated(argparse.Action):
    def __init__(self, option_strings, dest, *, new: str, **kwargs):
        self.new = new
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        # Noted now, logged by main() once logging is set up (so -q silences it too).
        notes = [
            *getattr(namespace, "deprecation_notes", []),
            f"{option_string} is deprecated and goes in release {REMOVED_IN}: use {self.new}",
        ]
        namespace.deprecation_notes = notes
        setattr(namespace, self.dest, values)


def add_deprecated(parser, old: str, new: str, **kwargs) -> None:
    """``old`` as a hidden alias of the option ``new`` (already added to ``parser``, same type)."""
    dest = new.lstrip("-").replace("-", "_")
    for action in parser._actions:  # argparse has no public lookup; the destination must match
        if new in action.option_strings:
            dest = action.dest
            kwargs.setdefault("type", action.type)
            kwargs.setdefault("metavar", action.metavar)
    parser.add_argument(
        old, dest=dest, action=_Deprecated, new=new, help=argparse.SUPPRESS, default=argparse.SUPPRESS, **kwargs
    )


def print_json(data: Any) -> None:
    print(json.dumps(json_safe(data), indent=2, default=str))
