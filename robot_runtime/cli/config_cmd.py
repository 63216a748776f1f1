"""``robot-runtime config init`` (editable copies of the shipped files) and ``config-keys`` (every key).

- ``config init [NAME] [DIR] [--force]``: copy a shipped configuration (``sim``, ``turtlebot2``,
  ``nest``, ``kobuki-emulator``), the udev rule (``udev``), the experiment files
  (``experiments``), the example scripts and notebook (``examples``) or all of them into DIR
  (default: here), refusing to overwrite a file unless ``--force``; nothing is written when any
  target is in the way.
- ``config-keys`` (also ``config keys``): every key a configuration file takes, the ``swarm``
  section and each backend's own keys included, with the default a run really uses.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from robot_runtime.cli.shared_options import add_json, print_json
from robot_runtime.core import resources
from robot_runtime.core.errors import InputError
from robot_runtime.core.provenance import json_safe
from robot_runtime.core.schema import REQUIRED, KeyInfo

INIT_CHOICES = (*resources.CONFIG_NAMES, "udev", "experiments", "examples", "all")

INIT_EPILOG = """\
examples:
  robot-runtime config init turtlebot2            writes ./turtlebot2.yaml to edit
  robot-runtime run --config turtlebot2.yaml
  robot-runtime config init udev /tmp && sudo cp /tmp/99-kobuki.rules /etc/udev/rules.d/
  robot-runtime config init experiments .         then: robot-runtime reproduce experiments/heatmap.yaml
  robot-runtime config init examples .            then: python examples/swarm_study.py
"""


def register(sub) -> None:
    p = sub.add_parser(
        "config",
        help="write editable copies of the shipped configs; list every key",
        description="The shipped configuration files and the keys they take.",
    )
    cfg = p.add_subparsers(dest="config_command", metavar="STEP")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    init = cfg.add_parser(
        "init",
        help="copy a shipped config, the udev rule or the experiments here to edit",
        description="Write editable copies of the files the package ships.",
        epilog=INIT_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    init.add_argument(
        "name",
        nargs="?",
        default="sim",
        choices=INIT_CHOICES,
        help="what to copy (default sim): " + ", ".join(INIT_CHOICES),
    )
    init.add_argument("dir", nargs="?", default=".", metavar="DIR", help="where to write (default: here)")
    init.add_argument("--force", action="store_true", help="overwrite files that exist")
    add_json(init, "the files written")
    init.set_defaults(func=cmd_init)

    for parent, name in ((cfg, "keys"), (sub, "config-keys")):
        k = parent.add_parser(name, help="list every configuration key with its default and meaning")
        add_json(k, "the keys")
        k.set_defaults(func=cmd_keys)


def init_files(name: str) -> list[tuple[Path, Path]]:
    """(shipped file, path relative to DIR) pairs that ``config init NAME`` writes."""
    configs = [(resources.shipped_file(f"{n}.yaml"), Path(f"{n}.yaml")) for n in resources.CONFIG_NAMES]
    udev = [(resources.shipped_file(resources.UDEV_RULE), Path(resources.UDEV_RULE))]
    experiments = [
        (resources.shipped_file("experiments", f"{n}.yaml"), Path("experiments", f"{n}.yaml"))
        for n in resources.EXPERIMENT_NAMES
    ]
    examples = [(resources.shipped_example(n), Path("examples", n)) for n in resources.EXAMPLE_FILES]
    if name == "all":
        return configs + udev + experiments + examples
    if name == "examples":
        return examples
    if name == "udev":
        return udev
    if name == "experiments":
        return experiments
    return [(resources.shipped_file(f"{name}.yaml"), Path(f"{name}.yaml"))]


def cmd_init(args) -> int:
    target = Path(args.dir)
    if target.exists() and not target.is_dir():
        raise InputError(f"config init: {target} is a file; give a directory to write into")
    files = [(src, target / rel) for src, rel in init_files(args.name)]
    in_the_way = [dst for _, dst in files if dst.exists()]
    if in_the_way and not args.force:
        verb = "exists" if len(in_the_way) == 1 else "exist"
        raise InputError(
            f"config init: {', '.join(map(str, in_the_way))} already {verb}; "
            "edit it, remove it, or give --force to overwrite"
        )
    written = []
    try:
        for src, dst in files:
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            written.append(dst)
    except OSError as err:
        raise InputError(f"config init: cannot write {err.filename}: {err.strerror}") from None
    if args.json:
        print_json({"written": written})
        return 0
    for dst in written:
        print(f"wrote {dst}")
    first = written[0]
    if first.suffix == ".yaml" and first.parent.name not in ("experiments", "examples"):
        print(f"edit it, then: robot-runtime run --config {first}", file=sys.stderr)
    return 0


def all_keys() -> list[dict]:
    """Every configuration key: {key, default, doc} plus ``backend`` for a backend's own keys."""
    from robot_runtime.app.config import RobotSections, RunConfig
    from robot_runtime.core.schema import describe
    from robot_runtime.drivers import registry
    from robot_runtime.swarm.config import SwarmSection

    rows: list[dict] = []

    def add(infos: list[KeyInfo], **extra) -> None:
        rows.extend({"key": i.key, "default": i.default, "doc": i.doc, **extra} for i in infos)

    add(describe(RobotSections()))
    rows.insert(
        next(i for i, r in enumerate(rows) if r["key"].startswith("nest.")),
        {
            "key": "sound_model.include",
            "default": None,
            "doc": "a fitted sound-model file (from calibrate fit), relative to the config file; "
            "keys given beside it override the file's",
        },
    )
    for role, backends in registry.BACKENDS.items():
        rows.append(
            {
                "key": f"backends.{role}.backend",
                "default": "sim",
                "doc": "; ".join(f"{name}: {e.summary}" for name, e in backends.items()),
            }
        )
        for name in backends:
            cls = registry.config_class(role, name)
            if cls is not None:
                add(describe(cls, f"backends.{role}"), backend=name)
    add(describe(RunConfig, "run"))
    add(describe(SwarmSection, "swarm"))
    return rows


def _text(value) -> str:
    if value is REQUIRED:
        return repr(value)
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_text(v) for v in value) + "]"
    return str(value)


def cmd_keys(args) -> int:
    rows = all_keys()
    if args.json:
        print_json([{**r, "default": None if r["default"] is REQUIRED else json_safe(r["default"])} for r in rows])
        return 0
    keys = [f"{r['key']} ({r['backend']})" if "backend" in r else r["key"] for r in rows]
    width = max(map(len, keys))
    for key, r in zip(keys, rows, strict=True):
        print(f"{key:<{width}}  {_text(r['default']):<18} {r['doc']}")
    return 0
