"""docs/model.md, LICENSE and CITATION.cff agree with the code they describe.

The model page quotes configuration keys, the default sound model and the thresholds it implies;
a renamed key or a changed default must fail here rather than leave the page wrong.
"""

from __future__ import annotations

import re
import tomllib

import pytest
import yaml

import robot_runtime
from robot_runtime.app import config as runtime_config
from robot_runtime.core.schema import describe
from robot_runtime.drivers.audio.config import MicrophoneConfig
from robot_runtime.model.sound_model import SoundModel
from robot_runtime.swarm.config import SwarmSection
from tests.support import ROOT

MODEL_DOC = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
PROSE = " ".join(MODEL_DOC.split())  # line breaks fall anywhere in prose; compare with single spaces


def known_keys() -> set[str]:
    keys = {key for section, cls in runtime_config._SECTIONS.items() for key, _, _ in describe(cls, section)}
    keys |= {key for key, _, _ in describe(SwarmSection, "swarm")}
    keys |= {key for key, _, _ in describe(MicrophoneConfig, "backends.microphone")}
    keys.add("sound_model.include")
    return keys


def table_rows(heading: str) -> list[list[str]]:
    """The cells of the first Markdown table whose header row starts with ``heading``."""
    lines = MODEL_DOC.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {heading}"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return [lines[start].strip("|").split("|"), *rows]


def test_every_configuration_key_the_page_names_exists():
    sections = ("robot", "control", "sound_model", "nest", "world", "swarm", "run", "backends")
    pattern = r"`((?:" + "|".join(sections) + r")\.[a-zA-Z_.]+)`"
    named = set(re.findall(pattern, MODEL_DOC))
    assert len(named) > 20  # the page does name the keys it explains
    unknown = sorted(named - known_keys())
    assert not unknown, f"docs/model.md names keys the configuration does not have: {unknown}"


def test_sound_model_table_is_the_default_model():
    rows = {r[0].strip("` "): r[1] for r in table_rows("key")[1:]}
    model = SoundModel()
    for name in ("A0", "alpha_per_m", "Ae", "sigma"):
        value = float(rows[f"sound_model.{name}"].split()[0])
        assert value == getattr(model, name), name
    assert f"A(0) = {float(model.level(0.0)):.2f}" in PROSE


def test_threshold_table_and_inverse_follow_the_default_model():
    header, values = table_rows("d_c (m)")[0], table_rows("d_c (m)")[1]
    distances = [float(c) for c in header[1:]]
    model = SoundModel()
    for d_c, printed in zip(distances, values[1:], strict=True):
        decimals = len(printed.split(".")[1])
        assert float(printed) == pytest.approx(model.threshold(d_c), abs=0.5 * 10**-decimals), d_c
    assert f"d_c = {float(model.distance(180.0)):.3f} m" in PROSE


def test_controller_defaults_quoted_on_the_page():
    c = runtime_config.ControlConfig(work_area_radius_m=10.0)
    assert c.dt_s == 0.025 and "dt = 0.025 s" in PROSE
    assert f"(n = {c.block_size})" in PROSE
    assert f"`control.base_turn_probability`, {c.base_turn_probability} per step" in PROSE
    assert (
        f"Normal(`control.turn_angle_mean_deg` = {c.turn_angle_mean_deg:g} deg, "
        f"`control.turn_angle_std_deg` = {c.turn_angle_std_deg:g} deg)"
    ) in PROSE
    assert f"| `control.multiplier_M` | {c.multiplier_M:g} |" in PROSE
    assert f"| `control.stale_sample_s` | {c.stale_sample_s:g} s |" in PROSE
    nest = runtime_config.NestConfig()
    assert f"`nest.pause_distance_m` ({nest.pause_distance_m:g} m)" in PROSE
    assert f"| `nest.radius_m` | {nest.radius_m:g} m |" in PROSE
    lo, hi = runtime_config.WorldConfig().start_distance_m
    assert f"| `world.start_distance_m` | {lo:g} to {hi:g} m," in PROSE


def test_citation_file_matches_the_package_and_cites_the_paper():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    assert cff["version"] == robot_runtime.__version__  # the one source of the version (pyproject reads it)
    assert cff["license"] == project["license"]["text"]
    paper = next(r for r in cff["references"] if r["type"] == "conference-paper")
    assert [a["family-names"] for a in paper["authors"]] == ["Obute", "Dogar", "Boyle"]
    assert any(i["value"] == "arXiv:1906.07492" for i in paper["identifiers"])
    assert "arXiv:1906.07492" in MODEL_DOC


def test_licence_is_the_declared_one():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license"]["text"] == "BSD-3-Clause"
    assert text.startswith("BSD 3-Clause License")
    assert "Copyright (c) 2026, The robot-runtime authors" in text
    assert text.count("\n\n") >= 5 and "Neither the name of the copyright holder" in text
