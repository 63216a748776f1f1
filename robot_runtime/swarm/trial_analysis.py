"""A trial series analysed: the explorer's distance from the nest against time, beside simulation.

``load_series`` reads a series folder (one subfolder per explorer, each with its ``plan.json`` and
``manifest.csv``; several explorers of one series are analysed together, each robot's trial one
sample). Every ``done`` trial gives a distance series from the best source it has, said on every
table and figure: an imported tracker (``TRIAL.track.csv``), else the logged world pose (the
simulated world, or the operator's start pose + odometry) against the logged nest, else against a
nest robot's log in the folder (``nest --log``, joined on UTC time). Trials that stopped, failed or
have no known distance are left out with a note, never averaged in silently.

The distance is sampled at the start of every block (``control.block_size`` steps), exactly as the
swarm simulator's per-block ``mean_distance`` series, so the two curves are the same measure.
``simulate`` runs the hardware-arena experiment (``swarm.study``) with the robot's own
configuration applied and one case per condition; ``curves`` gives mean and 95 % band per condition.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import experiments

TRACKER = "tracker"
#: The experiment simulated beside the trials.
SIM_EXPERIMENT = "hardware-arena"


@dataclass
class TrialSeries:
    robot: str
    condition: str
    trial: int
    rep: int
    t_s: np.ndarray  # block start times
    distance_m: np.ndarray
    source: str
    nest_from_start_m: np.ndarray | None = None  # the nest's distance from where it started, per block


@dataclass
class Series:
    folder: Path
    plans: dict[str, dict]  # robot -> plan.json
    trials: list[TrialSeries] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def plan(self) -> dict:
        return next(iter(self.plans.values()))

    @property
    def conditions(self) -> dict[str, dict]:
        return self.plan["conditions"]


def read_columns(path: Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Numeric columns of a step log (or a track file) as arrays."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = [n for n in names if n not in (reader.fieldnames or [])]
        if missing:
            raise ConfigError(f"{path} has no column {missing[0]!r}: not a step log of this version")
        cols: dict[str, list] = {n: [] for n in names}
        for row in reader:
            for n in names:
                cols[n].append(float(row[n]) if row[n] not in ("", "nan") else math.nan)
    return {n: np.asarray(v, float) for n, v in cols.items()}


def nest_logs(folder: Path) -> list[dict[str, np.ndarray]]:
    """Every nest robot's step log in the series folder (its meta says role nest), by UTC time."""
    logs = []
    for meta_path in sorted(folder.rglob("*.meta.json")):
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if (meta.get("run") or {}).get("role") != "nest":
            continue
        cols = read_columns(meta_path.with_name(meta["file"]), ("utc_s", "x_m", "y_m"))
        if np.isfinite(cols["utc_s"]).any():
            logs.append(cols)
    return logs


def _nest_from_logs(logs, utc_s: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    for log in logs:
        t = log["utc_s"]
        if t[0] <= utc_s[0] and utc_s[-1] <= t[-1]:
            return np.interp(utc_s, t, log["x_m"]), np.interp(utc_s, t, log["y_m"])
    return None


def trial_distance(folder: Path, row: dict, block: int, logs) -> tuple[np.ndarray, np.ndarray, str, np.ndarray] | str:
    """(block times, distances, source, the nest's distance from its start) of one trial, or why it
    has none."""
    log = folder / row["log"]
    track = log.with_name(log.stem + ".track.csv")
    if track.exists():
        cols = read_columns(track, ("time_s", "distance_m", "nest_x_m", "nest_y_m"))
        return (
            cols["time_s"][::block],
            cols["distance_m"][::block],
            TRACKER,
            _from_start(cols["nest_x_m"], cols["nest_y_m"])[::block],
        )
    cols = read_columns(log, ("time_s", "utc_s", "x_m", "y_m", "nest_x_m", "nest_y_m"))
    meta = json.loads(log.with_suffix(".meta.json").read_text(encoding="utf-8"))
    frame = meta.get("frame") or {}
    if frame.get("name") != "world":
        return "poses in the odometry frame (no start pose) and no tracker"
    source = frame.get("source", "world frame")
    nx, ny = cols["nest_x_m"], cols["nest_y_m"]
    if not np.isfinite(nx).all():
        joined = _nest_from_logs(logs, cols["utc_s"]) if np.isfinite(cols["utc_s"]).all() else None
        if joined is None:
            return "the nest's position is unknown (no nest log covering the trial, no tracker)"
        nx, ny = joined
        source += " (nest from its log)"
    d = np.hypot(cols["x_m"] - nx, cols["y_m"] - ny)
    return cols["time_s"][::block], d[::block], source, _from_start(nx, ny)[::block]


def _from_start(nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
    ok = np.isfinite(nx)
    if not ok.any():
        return np.full_like(nx, np.nan)
    k = int(np.argmax(ok))
    return np.hypot(nx - nx[k], ny - ny[k])


def load_series(folder: str | Path) -> Series:
    """Every explorer's done trials in ``folder``; refuses a folder that is no trial series."""
    from robot_runtime.app import trial_plan as tp

    folder = Path(folder)
    plans = {}
    for plan_path in sorted(folder.glob("*/plan.json")):
        plans[plan_path.parent.name] = json.loads(plan_path.read_text(encoding="utf-8"))
    if not plans:
        raise ConfigError(f"{folder} holds no trial series (no ROBOT/plan.json): give the --out of trials run")
    first = next(iter(plans.values()))
    for robot, plan in plans.items():
        if plan["conditions"] != first["conditions"] or plan["duration_s"] != first["duration_s"]:
            raise ConfigError(
                f"{folder}: robot {robot!r} ran another plan (conditions or duration) than "
                f"{next(iter(plans))!r}: analyse them apart"
            )
    series = Series(folder, plans)
    logs = nest_logs(folder)
    for robot, plan in plans.items():
        sub = folder / robot
        block = int(plan["config"]["control"]["block_size"])
        rows = tp.parse_manifest((sub / "manifest.csv").read_text(encoding="utf-8"))
        for row in rows:
            name = f"{robot} trial {row['trial']} ({row['condition']}, attempt {row['attempt']})"
            if row["status"] != tp.DONE:
                what = {"fault": "ended on a fault", "stopped": "was stopped", "running": "was cut off"}.get(
                    row["status"], row["status"]
                )
                series.notes.append(f"{name} {what} ({row['stop_reason'] or 'no reason'}): left out")
                continue
            got = trial_distance(sub, row, block, logs)
            if isinstance(got, str):
                series.notes.append(f"{name}: {got}: left out")
                continue
            t, d, source, nest = got
            series.trials.append(TrialSeries(robot, row["condition"], row["trial"], row["rep"], t, d, source, nest))
    return series


def curves(trials: list[TrialSeries], order: list[str] | None = None) -> list[dict]:
    """One row per condition x block time: mean, 95 % CI half-width (Student's t), n, sources
    (conditions in ``order``, the plan's, when given)."""
    rows = []
    present = {t.condition for t in trials}
    for condition in [c for c in (order or dict.fromkeys(t.condition for t in trials)) if c in present]:
        group = [t for t in trials if t.condition == condition]
        n_blocks = min(len(t.distance_m) for t in group)
        samples = np.stack([t.distance_m[:n_blocks] for t in group])
        mean, ci = experiments.mean_ci(samples)
        sources = "; ".join(sorted({t.source for t in group}))
        for k in range(n_blocks):
            rows.append(
                {
                    "source": "trials",
                    "condition": condition,
                    "t_s": float(group[0].t_s[k]),
                    "mean_m": float(mean[k]),
                    "ci95_m": float(ci[k]),
                    "n": len(group),
                    "distance_source": sources,
                }
            )
    return rows


#: Length of one segment of a moving nest's journey (m) and the least journey that makes a nest "moving".
SEGMENT_M = 1.0


def segment_rows(trials: list[TrialSeries], order: list[str]) -> list[dict]:
    """The paper's moving-nest panel: the explorer's mean distance while the nest was in each
    ``SEGMENT_M`` of its journey (its distance from its start), mean and 95 % CI over the trials."""
    rows = []
    for condition in order:
        group = [
            (t, nest)
            for t in trials
            if t.condition == condition
            and (nest := t.nest_from_start_m) is not None
            and np.nanmax(nest, initial=0.0) >= 2 * SEGMENT_M
        ]
        if not group:
            continue
        n_seg = int(max(np.nanmax(nest) for _, nest in group) // SEGMENT_M) + 1
        per = np.full((len(group), n_seg), np.nan)
        for i, (t, nest) in enumerate(group):
            seg = np.floor(nest / SEGMENT_M)
            for k in range(n_seg):
                inside = seg == k
                if inside.any():
                    per[i, k] = t.distance_m[inside].mean()
        sources = "; ".join(sorted({t.source for t, _ in group}))
        for k in range(n_seg):
            have = per[np.isfinite(per[:, k]), k]
            if not have.size:
                continue
            mean, ci = experiments.mean_ci(have)
            rows.append(
                {
                    "source": "trials",
                    "condition": condition,
                    "segment_start_m": k * SEGMENT_M,
                    "segment_end_m": (k + 1) * SEGMENT_M,
                    "mean_m": float(mean),
                    "ci95_m": float(ci),
                    "n": int(have.size),
                    "distance_source": sources,
                }
            )
    return rows


def sim_segment_rows(sim) -> list[dict]:
    """The same panel for the simulated moving-nest cases: the nest's journey at each block taken as its
    nominal speed (v_n v_r t, up to the end of its path; the simulator keeps per-block distances, not
    the nest's pauses), said in ``distance_source``."""
    rows = []
    for cell, res in zip(sim.cells, sim.run_results, strict=True):
        cfg = cell.config
        if not cfg.nest_moving:
            continue
        dt = cfg.control.dt_s * cfg.control.block_size
        t = np.arange(res.mean_distance.shape[1]) * dt
        journey = np.minimum(cfg.nest_speed_m_s * t, cfg.nest.line_length_m)
        seg = np.floor(journey / SEGMENT_M)
        for k in range(int(seg.max()) + 1):
            inside = seg == k
            if not inside.any():
                continue
            mean, ci = experiments.mean_ci(res.mean_distance[:, inside].mean(axis=1))
            rows.append(
                {
                    "source": "simulation",
                    "condition": str(cell.labels[0]),
                    "segment_start_m": k * SEGMENT_M,
                    "segment_end_m": (k + 1) * SEGMENT_M,
                    "mean_m": float(mean),
                    "ci95_m": float(ci),
                    "n": int(res.mean_distance.shape[0]),
                    "distance_source": "simulated truth; nest journey at its nominal speed",
                }
            )
    return rows


def sim_experiment(plan: dict, conditions: dict[str, dict], reps: int) -> dict:
    """The hardware-arena experiment with the robot's own configuration applied, one case per condition."""
    from robot_runtime.core import resources
    from robot_runtime.core.yaml_io import read_yaml

    exp = read_yaml(resources.experiment_path(SIM_EXPERIMENT), "experiment file")
    cfg = plan["config"]
    base = exp["base"]
    base["robot"] = {
        **base.get("robot", {}),
        "speed_m_s": cfg["robot"]["speed_m_s"],
        "radius_m": cfg["robot"]["radius_m"],
    }
    base["control"] = {k: v for k, v in cfg["control"].items() if k != "stale_sample_s"}
    base["sound_model"] = cfg["sound_model"]
    base["swarm"] = {**base.get("swarm", {}), "duration_s": plan["duration_s"]}
    if plan.get("start_pose") is not None:
        x, y, h = plan["start_pose"]
        base["world"] = {**base.get("world", {}), "start_pose": [x, y, h]}
    exp["axes"] = [
        {"name": "case", "values": [{"value": name, "set": dict(keys)} for name, keys in conditions.items()]}
    ]
    exp["reps"] = reps
    if "window_s" in exp:  # the shipped window (100 s) cannot be longer than a short series' trials
        exp["window_s"] = min(float(exp["window_s"]), float(plan["duration_s"]))
    exp["title"] = f"{exp['title']}, with the robot's configuration ({cfg.get('robot', {}).get('name', '')})"
    exp.pop("paper", None)
    exp.pop("snapshot_cell", None)
    return exp


def simulate(plan: dict, conditions: dict[str, dict], reps: int, seed: int):
    """The simulated set-up as a ``Study`` (one cell per condition)."""
    from robot_runtime.swarm import study

    exp, cells = study.prepare(sim_experiment(plan, conditions, reps))
    return study.simulate(exp, cells, seed, reps)


def sim_curves(sim) -> list[dict]:
    """The study's per-block ``mean_distance`` series as the same rows as ``curves``."""
    rows = []
    for cell, res in zip(sim.cells, sim.run_results, strict=True):
        dt = cell.config.control.dt_s * cell.config.control.block_size
        mean, ci = experiments.mean_ci(res.mean_distance)
        for k in range(res.mean_distance.shape[1]):
            rows.append(
                {
                    "source": "simulation",
                    "condition": str(cell.labels[0]),
                    "t_s": k * dt,
                    "mean_m": float(mean[k]),
                    "ci95_m": float(ci[k]),
                    "n": int(res.mean_distance.shape[0]),
                    "distance_source": "simulated truth",
                }
            )
    return rows


def trial_rows(trials: list[TrialSeries], window_s: float) -> list[dict]:
    """One row per trial: its mean distance over the trial and over the first and last ``window_s``."""
    out = []
    for t in trials:
        first, last = t.distance_m[t.t_s < window_s], t.distance_m[t.t_s >= t.t_s[-1] - window_s + 1e-9]
        out.append(
            {
                "robot": t.robot,
                "trial": t.trial,
                "condition": t.condition,
                "rep": t.rep,
                "mean_distance_m": float(t.distance_m.mean()),
                "first_window_m": float(first.mean()),
                "last_window_m": float(last.mean()),
                "window_s": window_s,
                "distance_source": t.source,
            }
        )
    return out
