"""docs/architecture.md draws the layers that the ``layers`` contract in pyproject.toml enforces.

The contract is what ``lint-imports`` checks; the page is what a reader trusts. A layer added,
removed, moved or split on one side only must fail here rather than leave the page wrong.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
MODULE = re.compile(r"robot_runtime\.\w+")
FOLDER = re.compile(r"│ (drivers|calibration)/")  # the diagram names the two linked folders by folder


def contract_layers() -> list[frozenset[str]]:
    """The ``layers`` contract, bottom to top; each layer the set of its (sibling) modules."""
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    (layers,) = [c["layers"] for c in contracts["contracts"] if c["type"] == "layers"]
    return [frozenset(part.strip() for part in layer.split("|")) for layer in reversed(layers)]


def table_layers() -> list[frozenset[str]]:
    """The first column of the layer table, row by row (bottom to top)."""
    lines = DOC.splitlines()
    start = lines.index("| layer | may import | holds |") + 2  # after the header and its rule
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append(frozenset(MODULE.findall(line.split("|")[1])))
    return rows


def diagram_layers() -> list[frozenset[str]]:
    """The bands of the box diagram, top to bottom reversed (bottom to top)."""
    block = DOC.split("```")[1]
    bands: list[set[str]] = []
    for line in block.splitlines():
        if line.lstrip().startswith(("┌", "├")):
            bands.append(set())
        elif line.lstrip().startswith("│"):
            bands[-1] |= set(MODULE.findall(line))
            bands[-1] |= {f"robot_runtime.{name}" for name in FOLDER.findall(line)}
    return [frozenset(band) for band in reversed(bands)]


def test_the_layer_table_is_the_layers_contract():
    assert table_layers() == contract_layers()


def test_the_layer_diagram_is_the_layers_contract():
    assert diagram_layers() == contract_layers()
