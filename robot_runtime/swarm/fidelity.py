"""The fidelity study: how the paper's tables move under each modelling choice the paper leaves open.

A study file (``configs/experiments/fidelity/study.yaml``, read by ``load_study``) names the
experiments to score against the paper, a ``plain`` mapping of dotted keys that resets every
open choice to its physically plain value (area-uniform targets, no motion noise), variants that
change one choice at a time on top of it, a ``grid`` of combinations searched for the best fit
of the stationary-search table, and the moving-nest experiment whose sensitivity is reported
without fitting. ``variant_experiment`` makes an experiment with a variant's keys set in its
base; ``score`` is the mean and largest absolute difference of a summary from the paper's table;
``best`` picks the combination. Running the sweeps and writing tables and figures is the
caller's (``scripts/fidelity_study.py``).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_runtime.core.errors import ConfigError
from robot_runtime.core.schema import build, spec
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
    scored: tuple[str, ...] = spec(("search-stationary", "containment"),
                                   doc="experiments scored against the paper's tables")
    fit: str = spec("search-stationary", doc="the experiment whose table the combination is fitted to")
    moving: str | None = spec("search-moving", doc="experiment reported for sensitivity only (no fit)")
    reps: int = spec(60, ge=2, doc="repetitions per configuration of the scored experiments")
    moving_reps: int = spec(10, ge=2, doc="repetitions per configuration of the moving-nest experiment")
    seed: int = spec(1, ge=0, doc="master seed")
    containment_limit: float = spec(0.75, gt=0, doc="a combination may differ from the paper's containment "
                                                    "table by at most this many robots in any cell")
    plain: dict = spec(default_factory=dict, doc="dotted keys that reset every open choice to its plain value")
    variants: tuple[Variant, ...] = spec(default_factory=tuple, doc="one choice at a time")
    grid: dict = spec(default_factory=dict, doc="dotted key -> values; every combination is a candidate")
    grid_fixed: dict = spec(default_factory=dict, doc="dotted keys set in every candidate of the grid")
    moving_drops: tuple[str, ...] = spec(("swarm.targets.placement", "swarm.targets.radius_exponent"),
                                         doc="keys of a combination that do not apply to the moving-nest "
                                             "experiment (its square has no radius)")
    source: str | None = field(default=None, compare=False, init=False)

    def validate(self) -> None:
        if self.fit not in self.scored:
            raise ConfigError(f"fit {self.fit!r} must be one of the scored experiments {list(self.scored)}")
        for key, values in self.grid.items():
            if not isinstance(values, list) or not values:
                raise ConfigError(f"grid {key!r} needs a non-empty list of values")


def load_study(path: str | Path = STUDY_FILE) -> Study:
    study = build(Study, read_yaml(path, "study file"), source=str(path))
    object.__setattr__(study, "source", str(path))
    return study


def grid_variants(study: Study) -> list[Variant]:
    """One variant per combination of the grid's values, ``grid_fixed`` set in each."""
    keys = list(study.grid)
    out = []
    for combo in itertools.product(*(study.grid[k] for k in keys)):
        label = ", ".join(f"{_short(k)} = {v}" for k, v in zip(keys, combo))
        out.append(Variant("combination", label, {**study.grid_fixed, **dict(zip(keys, combo))}))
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
        experiments.set_dotted(base, key, value)
    out = dataclasses.replace(exp, base=base)
    object.__setattr__(out, "source", exp.source)
    return out


def _table(values) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in values], float)


def differences(summary: dict, paper: dict) -> np.ndarray:
    """Ours minus the paper's, cell by cell (NaN where the paper has no value).

    A search summary is compared row by row with the paper's rows by case label; a containment
    summary with the paper's ``mean`` matrix.
    """
    if "case" in summary:
        rows = []
        for case, row in zip(summary["case"], summary["mean"]):
            ref = paper.get(case)
            rows.append([np.nan] * len(row) if ref is None else [m - p for m, p in zip(row, ref)])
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
    ok = [label for label, s in scores.items()
          if s[containment]["max_abs"] is not None and s[containment]["max_abs"] <= limit
          and s[fit]["mean_abs"] is not None]
    return min(ok, key=lambda label: scores[label][fit]["mean_abs"]) if ok else None


def final_counts(summary: dict) -> dict[str, float]:
    """A search summary's targets found by the last time, per case (the moving-nest sensitivity)."""
    return {str(case): float(row[-1]) for case, row in zip(summary["case"], summary["mean"])}
