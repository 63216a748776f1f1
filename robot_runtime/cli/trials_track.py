"""``robot-runtime trials import-track FOLDER FILE``: a tracker's poses added to every trial.

Reads the tracker's CSV (through the one file reader: size limit, no devices), takes the columns
the options or a ``--layout`` file name (``app.tracking.TrackLayout``; presets ``--preset``),
aligns the tracker's clock with the series (``--offset``, or estimated from the start of motion
with the residual reported) and writes, per trial with tracker data, ``TRIAL.track.csv`` beside
its step log (tracked pose, the nest, the distance, the odometry placed at the tracked start and its
drift) and ``tracking.json`` in the robot's folder. Every check comes first (one line, exit 2):
unknown columns, a robot id that matches no row, no overlap in time, no nest position; nothing is
written then. Existing track files need ``--force``.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from robot_runtime.cli import checks
from robot_runtime.cli.shared_options import add_json, print_json
from robot_runtime.cli.trials import series_parser
from robot_runtime.core.errors import ConfigError

#: A tracker export can be long (an hour of motion capture at 120 Hz is about 30 MB).
MAX_TRACK_BYTES = 1 << 30

TRACK_COLUMNS = (
    "time_s",
    "timeline_s",
    "track_x_m",
    "track_y_m",
    "track_heading_rad",
    "nest_x_m",
    "nest_y_m",
    "distance_m",
    "odom_in_track_x_m",
    "odom_in_track_y_m",
    "drift_m",
)


def register(sub) -> None:
    p = series_parser(
        sub,
        "import-track",
        "add an external tracker's poses to a trial series",
        "Align a tracker's CSV (overhead camera, motion capture) with the trials and add the tracked "
        "poses, the distance from the nest and the odometry's drift.",
    )
    p.add_argument("file", metavar="FILE", help="the tracker's CSV export")
    p.add_argument("--robot", metavar="NAME", help="the explorer's folder in FOLDER (default: the only one)")
    p.add_argument("--robot-id", required=True, metavar="ID", help="the explorer's id in the tracker file")
    p.add_argument("--nest-id", metavar="ID", help="the nest's id in the tracker file (a tracked nest)")
    p.add_argument(
        "--nest",
        type=_xy,
        metavar="X,Y",
        help="the stationary nest's position in the tracker's frame, in the file's length unit",
    )
    p.add_argument(
        "--preset",
        choices=("plain", "mocap-mm", "camera-m"),
        default="plain",
        help="a common layout (docs/trials.md); the options below override it",
    )
    p.add_argument(
        "--layout",
        metavar="FILE.yaml",
        help="a mapping file: time, robot_id, x, y, heading, length_unit, time_unit, heading_unit",
    )
    for key in ("time", "id", "x", "y", "heading"):
        p.add_argument(f"--{key}-col", metavar="NAME", help=f"the {key} column")
    p.add_argument("--length-unit", choices=("m", "cm", "mm"))
    p.add_argument("--time-unit", choices=("s", "ms", "us", "ns"))
    p.add_argument("--heading-unit", choices=("rad", "deg"))
    p.add_argument(
        "--offset",
        type=checks.number(),
        metavar="SECONDS",
        help="series timeline - tracker time (default: estimated from the start of motion)",
    )
    p.add_argument("--force", action="store_true", help="replace earlier track files")
    add_json(p, "the alignment report (tracking.json)")
    p.set_defaults(func=cmd_import)


def _xy(text: str):
    import argparse

    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y (finite numbers)")
    return x, y


def layout_from(args):
    from robot_runtime.app.tracking import PRESETS, TrackLayout

    layout = PRESETS[args.preset]
    if args.layout:
        from robot_runtime.core.yaml_io import read_yaml

        data = read_yaml(args.layout, "tracker layout file")
        fields = set(TrackLayout.__dataclass_fields__)
        if not isinstance(data, dict) or set(data) - fields:
            bad = sorted(set(data) - fields)[0] if isinstance(data, dict) else "(not a mapping)"
            raise ConfigError(
                f"unknown layout key {bad!r}: the keys are {', '.join(sorted(fields))}", source=args.layout
            )
        layout = replace(layout, **{k: str(v) for k, v in data.items()})
    given = {
        "time": args.time_col,
        "robot_id": args.id_col,
        "x": args.x_col,
        "y": args.y_col,
        "heading": args.heading_col,
        "length_unit": args.length_unit,
        "time_unit": args.time_unit,
        "heading_unit": args.heading_unit,
    }
    return replace(layout, **{k: v for k, v in given.items() if v is not None})


def _trials(sub: Path) -> list[dict]:
    """Each done trial's step times on the series timeline and its odometry."""
    from robot_runtime.app import trial_plan as tp
    from robot_runtime.swarm.trial_analysis import read_columns

    rows = tp.parse_manifest((sub / "manifest.csv").read_text(encoding="utf-8"))
    out = []
    for row in rows:
        if row["status"] != tp.DONE:
            continue
        cols = read_columns(sub / row["log"], ("time_s", "utc_s", "odom_x_m", "odom_y_m", "odom_heading_rad"))
        timeline = cols["utc_s"] if np.isfinite(cols["utc_s"]).all() else row["timeline_start_s"] + cols["time_s"]
        out.append(
            {
                "row": row,
                "time_s": cols["time_s"],
                "timeline": timeline,
                "ox": cols["odom_x_m"],
                "oy": cols["odom_y_m"],
                "oh": cols["odom_heading_rad"],
            }
        )
    return out


def cmd_import(args) -> int:
    from robot_runtime.app import tracking
    from robot_runtime.core import provenance

    layout = layout_from(args)
    tracks = _read_tracks(args, layout)
    robot, sub = _series_robot(args)
    _check_ids(args, tracks)
    track = tracks[str(args.robot_id)]
    trials = _trials(sub)
    if not trials:
        raise ConfigError(f"{sub} has no done trial to add a track to", key="FOLDER")
    estimates: list[float]
    if args.offset is not None:
        offset, estimates = args.offset, []
    else:
        offset, estimates = tracking.estimate_offset(track, trials)
    aligned = _aligned_trials(track, trials, offset, robot)
    existing = [tr["row"]["log"] for tr, _ in aligned if _track_path(sub, tr["row"]).exists()]
    if existing and not args.force:
        raise ConfigError(
            f"{sub} already holds tracks ({existing[0]}, ...): give --force to replace them", key="--force"
        )
    nest = tracks[str(args.nest_id)] if args.nest_id is not None else None
    prov = provenance.collect(
        config={
            "layout": layout.__dict__,
            "file": Path(args.file).name,
            "robot": robot,
            "robot_id": args.robot_id,
            "offset_s": offset,
        }
    )
    per_trial = [
        _write_track(sub, tr, got, nest, offset, tracking.LENGTH_UNITS[layout.length_unit], args, prov)
        for tr, got in aligned
    ]
    # The typical disagreement of the trials' estimates (a median: one trial that starts with a turn
    # in place gives a late onset and must not make the whole series look misaligned).
    residual = float(np.median(np.abs(np.array(estimates) - offset))) if estimates else None
    report = {
        "file": Path(args.file).name,
        "robot": robot,
        "robot_id": args.robot_id,
        "offset_s": offset,
        "offset_source": "stated" if args.offset is not None else "start of motion",
        "offset_estimates_s": estimates,
        "offset_residual_mad_s": residual,
        "trials": per_trial,
        "left_out": [tr["row"]["trial"] for tr in trials if all(tr is not a for a, _ in aligned)],
    }
    provenance.write_json(sub / "tracking.json", report, prov)
    if args.json:
        print_json(report)
        return 0
    _print_import(report, args, len(estimates))
    return 0


def _read_tracks(args, layout) -> dict:
    """The tracker file's tracks by id, its columns checked against the layout."""
    from robot_runtime.app import tracking
    from robot_runtime.core.files import read_limited

    text = read_limited(args.file, "tracker file", max_bytes=MAX_TRACK_BYTES).decode("utf-8", errors="replace")
    reader = csv.DictReader(io.StringIO(text))
    layout.check(list(reader.fieldnames or []), str(args.file))
    return tracking.tracks_from_rows(list(reader), layout, str(args.file))


def _series_robot(args) -> tuple[str, Path]:
    """(robot, its trial series folder): the one series of FOLDER, or the one ``--robot`` names."""
    folder = Path(args.folder)
    robots = sorted(p.parent.name for p in folder.glob("*/plan.json")) if folder.is_dir() else []
    if not robots:
        raise ConfigError(f"{folder} holds no trial series (no ROBOT/plan.json)", key="FOLDER")
    robot = args.robot or (robots[0] if len(robots) == 1 else None)
    if robot not in robots:
        raise ConfigError(
            f"give --robot, one of {', '.join(robots)}"
            if robot is None
            else f"no robot {robot!r} in {folder} (robots: {', '.join(robots)})",
            key="--robot",
        )
    return robot, folder / robot


def _check_ids(args, tracks) -> None:
    """Exactly one way to give the nest, and every id given is one of the tracker file's."""
    if (args.nest is None) == (args.nest_id is None):
        raise ConfigError(
            "give the nest's position in the tracker's frame: --nest X,Y (stationary) or --nest-id ID (tracked)",
            key="--nest",
        )
    for key, what in ((args.robot_id, "--robot-id"), (args.nest_id, "--nest-id")):
        if key is not None and str(key) not in tracks:
            raise ConfigError(
                f"robot id {key} matches no row of {args.file} (ids: {', '.join(sorted(tracks)[:10])})", key=what
            )


def _aligned_trials(track, trials, offset, robot) -> list[tuple]:
    """(trial, its aligned track) of the trials the track covers more than half of; none is an error."""
    from robot_runtime.app import tracking

    aligned = []
    for tr in trials:
        got = tracking.align_trial(track, tr["timeline"], offset)
        if got is not None and np.isfinite(got["x"]).mean() > 0.5:
            aligned.append((tr, got))
    if not aligned:
        raise ConfigError(
            f"the tracker file has no time in common with the trials of {robot} (offset "
            f"{offset:.3f} s): check --offset or the file",
            key="FILE",
        )
    return aligned


def _write_track(sub, tr, got, nest, offset, length, args, prov) -> dict:
    """Write one trial's track table (and its sidecar); return the trial's line of the report."""
    from robot_runtime.app import tracking
    from robot_runtime.core import provenance

    if nest is not None:
        n = tracking.align_trial(nest, tr["timeline"], offset)
        # A nest track that misses the whole trial leaves the nest unknown there (as at its gaps).
        nx = n["x"] if n is not None else np.full_like(got["x"], np.nan)
        ny = n["y"] if n is not None else np.full_like(got["x"], np.nan)
    else:
        nx = np.full_like(got["x"], args.nest[0] * length)
        ny = np.full_like(got["x"], args.nest[1] * length)
    d = np.hypot(got["x"] - nx, got["y"] - ny)
    ox, oy = tracking.odometry_in_track(got, tr["time_s"], tr["ox"], tr["oy"])
    drift = np.hypot(ox - got["x"], oy - got["y"])
    path = _track_path(sub, tr["row"])
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(TRACK_COLUMNS)
        for k in range(len(d)):
            w.writerow(
                [
                    repr(float(v))
                    for v in (
                        tr["time_s"][k],
                        tr["timeline"][k],
                        got["x"][k],
                        got["y"][k],
                        got["heading"][k],
                        nx[k],
                        ny[k],
                        d[k],
                        ox[k],
                        oy[k],
                        drift[k],
                    )
                ]
            )
    provenance.write_sidecar(
        path,
        prov,
        description="tracked poses at the trial's steps (tracker frame, m)",
        columns=list(TRACK_COLUMNS),
        rows=len(d),
    )
    finite = drift[np.isfinite(drift)]
    return {
        "trial": tr["row"]["trial"],
        "condition": tr["row"]["condition"],
        "track": path.name,
        "coverage": float(np.isfinite(got["x"]).mean()),
        "drift_final_m": float(finite[-1]) if finite.size else None,
        "drift_max_m": float(finite.max()) if finite.size else None,
    }


def _print_import(report, args, n_estimates) -> None:
    offset, residual = report["offset_s"], report["offset_residual_mad_s"]
    how = "stated" if args.offset is not None else f"from the start of motion in {n_estimates} trials"
    spread = "" if residual is None else f", residual {residual:.3f} s (median absolute deviation)"
    print(f"clock offset {offset:+.3f} s ({how}{spread})")
    for t in report["trials"]:
        if t["drift_final_m"] is None:  # no time at which both the tracker and the odometry had a pose
            drift = "odometry drift unknown (no pose in common with the tracker)"
        else:
            drift = f"odometry drift {t['drift_final_m']:.3f} m at the end, {t['drift_max_m']:.3f} m at most"
        print(f"  trial {t['trial']} ({t['condition']}): {t['coverage']:.0%} tracked, {drift} -> {t['track']}")
    for k in report["left_out"]:
        print(f"  trial {k}: no tracker data in its time: not tracked")


def _track_path(sub: Path, row: dict) -> Path:
    return sub / (Path(row["log"]).stem + ".track.csv")
