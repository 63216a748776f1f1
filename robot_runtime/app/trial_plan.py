"""A trial series' plan and manifest: pure data, no device, no clock.

A plan is a list of trials (index, condition, repetition, seed) over named conditions, each a
set of configuration keys applied to the robot's own configuration: ``chemotaxis`` (the
configuration as it is) and ``random-walk`` (chemotaxis off: M = D = 1, so every step turns with
the base probability P_b whatever the sound does) are built in; a plan file adds more (a moving
nest, another M). The order is ``fixed`` (repetition by repetition, conditions in the given order)
or ``random`` (shuffled by the series' seed); each trial has its own seed (series seed + index).

The manifest is one row per attempt of a trial (``MANIFEST_COLUMNS``); a trial is finished when
one of its attempts is ``done``. ``identity`` is what two runs of the same command share: a
folder whose plan differs in it belongs to another series and is refused.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass

import numpy as np

from robot_runtime.core.errors import ConfigError

#: The built-in conditions (name -> configuration keys).
BUILTIN_CONDITIONS: dict[str, dict] = {
    "chemotaxis": {},
    "random-walk": {"control.multiplier_M": 1, "control.divisor_D": 1},
}
ORDERS = ("random", "fixed")

#: A trial attempt's status in the manifest.
RUNNING, DONE, STOPPED, FAULT = "running", "done", "stopped", "fault"

MANIFEST_COLUMNS = (
    "trial",
    "condition",
    "rep",
    "seed",
    "attempt",
    "log",
    "start_utc",
    "end_utc",
    "timeline_start_s",
    "status",
    "stop_reason",
    "steps",
)


@dataclass(frozen=True)
class Trial:
    index: int  # 1-based, in run order
    condition: str
    rep: int  # 1-based repetition of its condition
    seed: int

    @property
    def name(self) -> str:
        return f"trial-{self.index:03d}-{self.condition}"


@dataclass(frozen=True)
class Plan:
    robot: str
    conditions: dict[str, dict]  # name -> keys, in the order given
    reps: int
    order: str
    seed: int
    duration_s: float
    start_pose: tuple[float, float, float] | None  # where the operator puts the robot (from the nest)
    trials: tuple[Trial, ...]

    def overrides(self, trial: Trial) -> list[str]:
        """The ``--set`` overrides of one trial: its condition's keys, its seed and the duration."""
        keys = [f"{k}={json.dumps(v)}" for k, v in self.conditions[trial.condition].items()]
        return [*keys, f"run.seed={trial.seed}", f"run.duration_s={self.duration_s!r}"]

    def to_dict(self) -> dict:
        out = asdict(self)
        out["trials"] = [asdict(t) for t in self.trials]
        return out


def conditions_from(plan_file: dict | None, names: list[str], source: str | None = None) -> dict[str, dict]:
    """The chosen conditions' keys: the plan file's ``conditions`` beside the built-in ones."""
    defined = dict(BUILTIN_CONDITIONS)
    extra = (plan_file or {}).get("conditions") or {}
    if not isinstance(extra, dict) or not all(isinstance(v, dict) for v in extra.values()):
        raise ConfigError(
            "conditions must map each name to a mapping of configuration keys (e.g. moving-nest: {nest.motion: line})",
            source=source,
            key="conditions",
        )
    defined.update({str(k): dict(v) for k, v in extra.items()})
    chosen = names or list(extra) or ["chemotaxis", "random-walk"]
    unknown = [n for n in chosen if n not in defined]
    if unknown:
        raise ConfigError(
            f"unknown condition {unknown[0]!r}: the conditions are {', '.join(defined)} (a plan file defines more)",
            source=source,
            key="--condition",
        )
    if len(set(chosen)) != len(chosen):
        raise ConfigError("a condition is named twice", key="--condition")
    return {n: defined[n] for n in chosen}


def make_plan(
    robot: str,
    conditions: dict[str, dict],
    reps: int,
    order: str,
    seed: int,
    duration_s: float,
    start_pose: tuple[float, float, float] | None = None,
) -> Plan:
    """Every trial in run order, each with its own seed."""
    names = [c for _ in range(reps) for c in conditions]
    if order == "random":
        names = [names[i] for i in np.random.default_rng(seed).permutation(len(names))]
    # Repetitions are counted in run order, so "rep 1" of a condition is its first trial.
    trials = tuple(Trial(i, c, names[:i].count(c), seed + i) for i, c in enumerate(names, start=1))
    return Plan(
        robot,
        conditions,
        reps,
        order,
        seed,
        float(duration_s),
        None if start_pose is None else (start_pose[0], start_pose[1], start_pose[2]),
        trials,
    )


def identity(plan: dict, config: dict) -> dict:
    """What must agree between a folder's series and the command continuing it (no device paths)."""

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k not in ("port", "device", "seed", "duration_s")}
        return value

    return {
        "plan": {
            k: plan[k] for k in ("robot", "conditions", "reps", "order", "seed", "duration_s", "start_pose", "trials")
        },
        "config": strip(config),
    }


def differences(a, b, path: str = "") -> list[str]:
    """The dotted keys where two plain-data trees differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            out += differences(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
        return out
    if isinstance(a, list | tuple) and isinstance(b, list | tuple) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in differences(x, y, f"{path}[{i}]")]
    return (
        []
        if a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
        else [path or "(top)"]
    )


def manifest_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, MANIFEST_COLUMNS, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: row.get(k, "") for k in MANIFEST_COLUMNS})
    return buf.getvalue()


def parse_manifest(text: str) -> list[dict]:
    rows = list(csv.DictReader(io.StringIO(text)))
    for row in rows:
        for key in ("trial", "rep", "seed", "attempt", "steps"):
            row[key] = int(row[key]) if row.get(key) not in (None, "") else 0
        row["timeline_start_s"] = float(row["timeline_start_s"]) if row.get("timeline_start_s") else math.nan
    return rows


def finished(rows: list[dict]) -> set[int]:
    """The trials with a ``done`` attempt: never run again, never overwritten."""
    return {r["trial"] for r in rows if r["status"] == DONE}


def attempts(rows: list[dict], trial: int) -> int:
    return sum(1 for r in rows if r["trial"] == trial)
