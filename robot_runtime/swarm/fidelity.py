"""The fidelity study: how the paper's tables move under each modelling choice the paper leaves open.

A study file (``configs/experiments/fidelity/study.yaml``, read by ``load_study``) names the
experiments to score against the paper, a ``plain`` mapping of dotted keys that resets every
open choice to its physically plain value (area-uniform targets, no motion noise), variants that
change one choice at a time on top of it, a ``grid`` of combinations searched for the best fit
of the stationary-search table, and the moving-nest experiment whose sensitivity is reported
without fitting. The joint study (``joint``) scores whole set-ups against every table at once
(``joint_scored``, ``limits``): ``verdict`` says which limits a candidate meets and its worst case
(the largest difference over its limit, per table), ``best_joint`` keeps the candidate with the
best worst case, and ``mechanism`` summarises recorded moving-nest runs (robots within d_c of the
nest against time, distances of the robots that lost it). ``variant_experiment`` makes an
experiment with a variant's keys set in its base; ``score`` is the mean and largest absolute
difference of a summary from the paper's table; ``best`` picks the combination. Running the
sweeps and writing tables and figures is the caller's (``scripts/fidelity_study.py``).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_runtime.app import config as runtime_config
from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build, loader_set, spec
from robot_runtime.core.yaml_io import read_yaml
from robot_runtime.swarm import experiments

STUDY_FILE = experiments.EXPERIMENTS_DIR / "fidelity" / "study.yaml"


@dataclass(frozen=True)
class Variant:
    group: str = spec(doc="the open choice this variant changes (placement, heading noise, ...)")
    label: str = spec(doc="row label in the tables")
    set: dict = spec(default_factory=dict, doc="dotted keys set in every cell's base configuration")
    skip: tuple[str, ...] = spec(default_factory=tuple, doc="experiments this variant does not apply to")


@dataclass(frozen=True)
class Study:
    scored: tuple[str, ...] = spec(
        ("search-stationary", "containment"), doc="experiments scored against the paper's tables"
    )
    fit: str = spec("search-stationary", doc="the experiment whose table the combination is fitted to")
    moving: str | None = spec("search-moving", doc="experiment reported for sensitivity only (no fit)")
    reps: int = spec(60, ge=2, doc="repetitions per configuration of the scored experiments")
    moving_reps: int = spec(10, ge=2, doc="repetitions per configuration of the moving-nest experiment")
    seed: int = spec(1, ge=0, doc="master seed")
    containment_limit: float = spec(
        0.75,
        gt=0,
        doc="a combination may differ from the paper's containment table by at most this many robots in any cell",
    )
    plain: dict = spec(default_factory=dict, doc="dotted keys that reset every open choice to its plain value")
    variants: tuple[Variant, ...] = spec(default_factory=tuple, doc="one choice at a time")
    grid: dict = spec(default_factory=dict, doc="dotted key -> values; every combination is a candidate")
    grid_fixed: dict = spec(default_factory=dict, doc="dotted keys set in every candidate of the grid")
    moving_drops: tuple[str, ...] = spec(
        ("swarm.targets.placement", "swarm.targets.radius_exponent"),
        doc="keys of a combination that do not apply to the moving-nest experiment (its square has no radius)",
    )
    joint_scored: tuple[str, ...] = spec(
        ("containment", "search-stationary", "search-moving"), doc="experiments every joint candidate is scored against"
    )
    joint_reps: int = spec(30, ge=2, doc="repetitions per configuration of the joint study")
    limits: dict = spec(
        default_factory=dict,
        doc="experiment -> {max: largest |diff|, mean: mean |diff|}, the limits a set-up must meet in that table",
    )
    joint: tuple[Variant, ...] = spec(default_factory=tuple, doc="whole set-ups scored on every table")
    source: str | None = loader_set(None)  # the file it was read from

    def validate(self) -> None:
        if self.fit not in self.scored:
            raise ConfigError(f"fit {self.fit!r} must be one of the scored experiments {list(self.scored)}")
        for key, values in self.grid.items():
            if not isinstance(values, list) or not values:
                raise ConfigError(f"grid {key!r} needs a non-empty list of values")
        for name, lim in self.limits.items():
            if name not in self.joint_scored:
                raise ConfigError(f"limits {name!r} is not one of joint_scored {list(self.joint_scored)}")
            if (
                not isinstance(lim, dict)
                or not lim
                or set(lim) - {"max", "mean"}
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in lim.values())
            ):
                raise ConfigError(f"limits {name!r} needs positive numbers under max and/or mean, got {lim!r}")
        labels = [v.label for v in self.joint]
        if len(set(labels)) != len(labels):
            raise ConfigError("joint candidates need distinct labels")


def load_study(path: str | Path = STUDY_FILE) -> Study:
    study = build(Study, read_yaml(path, "study file"), source=str(path))
    return dataclasses.replace(study, source=str(path))


def grid_variants(study: Study) -> list[Variant]:
    """One variant per combination of the grid's values, ``grid_fixed`` set in each."""
    keys = list(study.grid)
    out = []
    for combo in itertools.product(*(study.grid[k] for k in keys)):
        label = ", ".join(f"{_short(k)} = {v}" for k, v in zip(keys, combo, strict=True))
        out.append(Variant("combination", label, {**study.grid_fixed, **dict(zip(keys, combo, strict=True))}))
    return out


def for_moving(study: Study, variant: Variant) -> Variant:
    """A combination as the moving-nest experiment takes it: without the ``moving_drops`` keys."""
    return dataclasses.replace(variant, set={k: v for k, v in variant.set.items() if k not in study.moving_drops})


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def variant_experiment(exp: experiments.Experiment, plain: dict, variant: Variant) -> experiments.Experiment:
    """``exp`` with the plain keys, then the variant's keys, set in its base (validated like a file)."""
    base = copy.deepcopy(exp.base)
    for key, value in {**plain, **variant.set}.items():
        runtime_config.set_dotted(base, key, value)
    return dataclasses.replace(exp, base=base)  # the file's source and window_given carried over


def _table(values) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in values], float)


def differences(summary: dict, paper: dict) -> np.ndarray:
    """Ours minus the paper's, cell by cell (NaN where the paper has no value).

    A search summary is compared row by row with the paper's rows by case label; a containment
    summary with the paper's ``mean`` matrix.
    """
    if "case" in summary:
        rows = []
        for case, row in zip(summary["case"], summary["mean"], strict=True):
            ref = paper.get(case)
            rows.append([np.nan] * len(row) if ref is None else [m - p for m, p in zip(row, ref, strict=True)])
        return _table(rows)
    return _table(summary["mean"]) - _table(paper["mean"])


def score(summary: dict, paper: dict) -> dict:
    """Mean and largest absolute difference from the paper over the cells it gives, and their count."""
    d = np.abs(differences(summary, paper))
    n = int(np.isfinite(d).sum())
    if n == 0:
        return {"mean_abs": None, "max_abs": None, "cells": 0}
    return {"mean_abs": float(np.nanmean(d)), "max_abs": float(np.nanmax(d)), "cells": n}


def best(scores: dict[str, dict[str, dict]], fit: str, containment: str, limit: float) -> str | None:
    """The label whose ``fit`` table is closest to the paper (mean absolute difference) among the
    labels whose ``containment`` table stays within ``limit`` in every cell; None if none does."""
    ok = [
        label
        for label, s in scores.items()
        if s[containment]["max_abs"] is not None
        and s[containment]["max_abs"] <= limit
        and s[fit]["mean_abs"] is not None
    ]
    return min(ok, key=lambda label: scores[label][fit]["mean_abs"]) if ok else None


def final_counts(summary: dict) -> dict[str, float]:
    """A search summary's targets found by the last time, per case (the moving-nest sensitivity)."""
    return {str(case): float(row[-1]) for case, row in zip(summary["case"], summary["mean"], strict=True)}


def verdict(scores: dict[str, dict], limits: dict[str, dict]) -> dict:
    """Which limits a candidate's scores meet, and how close it comes.

    ``ratio[table]`` is the largest of (score / limit) over that table's limits (1 is on the
    limit); ``worst`` the largest ratio over all tables, ``meets`` whether every one is at most 1.
    A table without scores counts as missed (ratio infinite).
    """
    ratio = {}
    for name, lim in limits.items():
        s = scores.get(name) or {}
        parts = [(s.get(f"{k}_abs") if s.get(f"{k}_abs") is not None else np.inf) / v for k, v in lim.items()]
        ratio[name] = float(max(parts))
    worst = max(ratio.values()) if ratio else np.inf
    return {"ratio": ratio, "worst": float(worst), "meets": bool(worst <= 1.0)}


def best_joint(verdicts: dict[str, dict]) -> str | None:
    """The candidate with the best (smallest) worst case over the tables; None without candidates."""
    return min(verdicts, key=lambda label: verdicts[label]["worst"]) if verdicts else None


def slug(label: str) -> str:
    """A file name for a candidate's label (letters, digits and dashes)."""
    out = "".join(c if c.isalnum() else "-" for c in label.lower())
    return "-".join(part for part in out.split("-") if part) or "candidate"


def mechanism(
    times_s: np.ndarray,
    robots_xy: np.ndarray,
    nest_xy: np.ndarray,
    work_area_radius_m: float,
    lost_margin_m: float = 4.0,
) -> dict:
    """How a recorded run keeps or loses the nest.

    ``robots_xy`` (F, N, 2) and ``nest_xy`` (F, 2) are frames at ``times_s``. Returns the number of
    robots within d_c of the nest per frame (``within``), the robots' distances from the nest in
    the last frame (``final_distance``) and, per robot that ends further than d_c + ``lost_margin_m``
    (lost), the last time it was within that distance (``lost_at_s``; 0 if never).
    """
    d = np.hypot(*(np.asarray(robots_xy, float) - np.asarray(nest_xy, float)[:, None, :]).transpose(2, 0, 1))
    far = d > work_area_radius_m + lost_margin_m
    lost = np.flatnonzero(far[-1])
    last_near = []
    for i in lost:
        near = np.flatnonzero(~far[:, i])
        last_near.append(float(times_s[near[-1]]) if near.size else 0.0)
    return {"within": (d < work_area_radius_m).sum(axis=1), "final_distance": d[-1], "lost_at_s": np.array(last_near)}


def run_identity(cfg):
    """A configuration with the keys that cannot change its runs reset: the sweep's keys where the
    nest does not sweep, the target placement where there are no targets. Two candidates whose
    cells have equal identities make the very same runs (same seed and repetitions)."""
    if cfg.nest.motion != "sweep":
        cfg = dataclasses.replace(
            cfg, nest=dataclasses.replace(cfg.nest, sweep_lane_spacing_m=None, sweep_inset_m=None, sweep_passes=None)
        )
    if cfg.swarm.targets.count == 0:
        targets = dataclasses.replace(cfg.swarm.targets, placement="uniform-area", radius_exponent=None)
        cfg = dataclasses.replace(cfg, swarm=dataclasses.replace(cfg.swarm, targets=targets))
    return cfg
