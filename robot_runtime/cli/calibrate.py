"""``robot-runtime calibrate record|fit|threshold``: the paper's sound-model calibration as commands.

- ``record``: drive the explorer straight at the nest's speaker and log (time, distance, level) to
  one CSV per run (``robot_runtime.calibration.recorder``).
- ``fit``: fit A(d) = A0 exp(-alpha d) + Ae and the relative noise sigma to those CSVs, write the
  sound-model YAML and optionally the calibration figure.
- ``threshold``: print A(d_c), the activation threshold to put in the robot's config.

Unusable data or options raise ``CalibrationError`` (an ``InputError``): the CLI prints one message
and exits with status 2. ``record`` drives through the control loop: a stop signal ends it with
status 130 (wheels stopped, the rows so far kept), a run that ends early on a fault with status 1.
``fit`` needs the ``calibration`` extra (checked first). Each step takes ``--json`` for its
result as JSON on stdout.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from dataclasses import replace
from pathlib import Path

from robot_runtime.calibration.errors import CalibrationError
from robot_runtime.cli import checks, logs
from robot_runtime.cli.run import EXIT_INTERRUPTED
from robot_runtime.cli.shared_options import add_deprecated, add_json, add_overrides, print_json
from robot_runtime.core import extras
from robot_runtime.core.errors import ConfigError

log = logging.getLogger("robot_runtime.cli")

#: A distance option in metres: finite and positive.
DISTANCE = checks.number(0.0, 1e6, lo_open=True)

#: The paper's design rule for a stationary nest: d_c = d_w - 4 keeps 95 % of robots within d_w.
DW_MARGIN_M = 4.0

EPILOG = """\
examples:
  robot-runtime calibrate record --config turtlebot2 --start-distance 15 --speed 0.1 \\
      --reps 5 --out walkin/
  robot-runtime calibrate fit walkin/*.csv --out sound_model.yaml --plot fit.png
  robot-runtime calibrate threshold --model sound_model.yaml --dw 14
"""


def register(sub) -> None:
    parser = sub.add_parser(
        "calibrate",
        help="record walk-ins, fit the sound model, compute the activation threshold",
        description="Calibrate the nest's sound model on your hardware (the paper's walk-in procedure).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    cal = parser.add_subparsers(dest="calibrate_command", metavar="STEP")
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])

    rec = cal.add_parser(
        "record",
        help="drive straight at the speaker, logging distance and level",
        description="Drive the explorer straight at the nest's speaker while logging "
        "one row per control step (time, distance, raw level) to one CSV "
        "per run.",
    )
    rec.add_argument(
        "--config", metavar="FILE|NAME", help="runtime config, a file or a shipped one by name (default: sim)"
    )
    rec.add_argument(
        "--start-distance",
        type=DISTANCE,
        default=15.0,
        metavar="M",
        help="distance from the speaker at the start of each run (default 15 m)",
    )
    rec.add_argument(
        "--min-distance", type=DISTANCE, default=0.3, metavar="M", help="stop this close to the speaker (default 0.3 m)"
    )
    rec.add_argument(
        "--speed",
        type=checks.number(0.0, 10.0, lo_open=True),
        default=0.1,
        metavar="M_S",
        help="driving speed (default 0.1 m/s, the paper's)",
    )
    rec.add_argument("--reps", type=checks.integer(1, 1000), default=5, help="number of walk-in runs (default 5)")
    add_deprecated(rec, "--runs", "--reps")
    rec.add_argument("--out", required=True, metavar="DIR", help="directory for the run CSVs")
    rec.add_argument(
        "--yes", action="store_true", help="do not wait for the operator between runs: drive back to the start instead"
    )
    rec.add_argument("--seed", type=checks.seed, default=None, help="random seed (simulated devices)")
    add_overrides(rec)
    add_json(rec, "the session's runs")
    rec.set_defaults(func=_record)

    fit = cal.add_parser(
        "fit",
        help="fit A0, alpha, Ae and sigma to walk-in CSVs",
        description="Fit A(d) = A0 exp(-alpha d) + Ae by bounded non-linear least "
        "squares and measure the relative noise in 1 m segments.",
    )
    fit.add_argument("files", nargs="*", metavar="CSV", help="walk-in CSV files (or directories of them)")
    fit.add_argument("--out", required=True, metavar="YAML", help="sound-model file to write")
    fit.add_argument("--plot", metavar="PNG", help="also write the calibration figure")
    fit.add_argument("--force", action="store_true", help="overwrite existing --out / --plot files")
    fit.add_argument(
        "--loss",
        choices=("linear", "soft_l1", "huber"),
        default="linear",
        help="robust loss against outliers (default linear: plain least squares)",
    )
    fit.add_argument(
        "--weighting",
        choices=("relative", "none"),
        default="relative",
        help="relative: weight samples by 1/A(d), right for multiplicative noise (default); "
        "none: the paper's unweighted fit",
    )
    fit.add_argument(
        "--initial", metavar="A0=..,alpha_per_m=..,Ae=..", help="starting values (default: found from the data)"
    )
    fit.add_argument(
        "--segment", type=DISTANCE, default=1.0, metavar="M", help="segment length of the noise analysis (default 1 m)"
    )
    fit.add_argument(
        "--min-span",
        type=checks.number(0.0, 1e6),
        default=5.0,
        metavar="M",
        help="smallest distance range accepted (default 5 m)",
    )
    fit.add_argument("--min-samples", type=checks.integer(1), default=30, help="fewest samples accepted (default 30)")
    fit.add_argument(
        "--max-evaluations",
        type=checks.integer(1, 10_000_000),
        default=2000,
        metavar="N",
        help="model evaluations allowed per fit pass (default 2000)",
    )
    add_json(fit, "the fitted model, its intervals and the noise")
    fit.set_defaults(func=_fit)

    thr = cal.add_parser(
        "threshold",
        help="print the activation threshold A(d_c) for a sound model",
        description="Print A_th = A(d_c) for the robot's config.",
    )
    thr.add_argument("--model", required=True, metavar="YAML", help="sound-model file from `calibrate fit`")
    group = thr.add_mutually_exclusive_group(required=True)
    group.add_argument("--dc", type=checks.number(), metavar="M", help="work-area radius d_c")
    group.add_argument(
        "--dw",
        type=checks.number(),
        metavar="M",
        help="radius d_w that should hold 95 %% of the swarm (stationary nest: d_c = d_w - 4)",
    )
    add_json(thr, "the threshold")
    thr.set_defaults(func=_threshold)


def _expand(files) -> list[Path]:
    out: list[Path] = []
    for f in files:
        p = Path(f)
        if p.is_dir():
            found = sorted(p.glob("*.csv"))
            if not found:
                raise CalibrationError(f"{p}: directory holds no .csv walk-in files")
            out.extend(found)
        else:
            out.append(p)
    return out


def _fit(args) -> int:
    import numpy as np

    from robot_runtime.calibration.fit import FitOptions, fit_sound_model, parse_initial
    from robot_runtime.calibration.model_file import fit_section, write_sound_model
    from robot_runtime.calibration.noise import analyse_noise
    from robot_runtime.calibration.walkin_csv import read_walkins
    from robot_runtime.core import provenance
    from robot_runtime.model.sound_model import SoundModel

    extras.require("calibration", "calibrate fit", ("scipy", "matplotlib") if args.plot else ("scipy",))
    paths = _expand(args.files)
    if args.plot:
        _check_figure_format(args.plot)
    # Before the fit, not after it: writable, neither one of the walk-ins nor the other, locked.
    checks.outputs(
        {"--out": args.out, "--plot": args.plot}, force=args.force, inputs={f"the walk-in file {p}": p for p in paths}
    )
    runs = read_walkins(paths)
    _check_one_microphone(runs)
    empty = [r.path for r in runs if len(r) == 0]
    for path in empty:
        log.warning("%s holds no samples", path)
    for run in runs:
        if len(run) and "stopped" not in run.metadata:
            log.warning(
                "%s has no '# stopped:' line at its end: the recording was cut short (killed?); "
                "it is fitted as far as it goes",
                run.path,
            )
    distance = np.concatenate([r.distance_m for r in runs])
    level = np.concatenate([r.level for r in runs])
    options = FitOptions(
        loss=args.loss,
        weighting=args.weighting,
        initial=parse_initial(args.initial) if args.initial else None,
        min_samples=args.min_samples,
        min_span_m=args.min_span,
        max_evaluations=args.max_evaluations,
    )
    result = fit_sound_model(distance, level, options)
    noise = analyse_noise([(r.distance_m, r.level) for r in runs if len(r)], segment_m=args.segment)
    if not args.json:
        print(format_fit(result, noise, len(runs) - len(empty)))
    model = SoundModel(A0=result.A0.value, alpha_per_m=result.alpha_per_m.value, Ae=result.Ae.value, sigma=noise.sigma)
    section = fit_section(result, noise, [str(p) for p in paths])
    section["provenance"] = provenance.collect(config={"options": vars(options), "sources": [str(p) for p in paths]})
    written = [checks.written(lambda: write_sound_model(args.out, model, section), args.out, args.out)]
    if args.plot:
        from robot_runtime.calibration.plot import plot_calibration

        written.append(checks.written(lambda: plot_calibration(args.plot, runs, result, noise), args.plot, args.plot))
    if args.json:
        print_json({"model": model, "fit": section, "written": written})
    else:
        print("\n".join(f"wrote {w}" for w in written))
    return 0


def _check_one_microphone(runs) -> None:
    """Levels are on the scale of the microphone and its gain: walk-ins recorded with different
    microphone settings cannot be fitted as one model (one line, before the fit)."""
    seen: dict[str, str] = {}
    for run in runs:
        mic = run.metadata.get("microphone")
        if mic is not None:
            seen.setdefault(mic, run.path)
    if len(seen) > 1:
        (a, pa), (b, pb) = list(seen.items())[:2]
        raise CalibrationError(
            f"the walk-ins were recorded with different microphones, so their levels are on "
            f"different scales: {pa} with {a!r}, {pb} with {b!r}; fit each microphone's "
            "runs on their own"
        )


def _check_figure_format(path) -> None:
    """``--plot`` must end in a format matplotlib writes (checked before the fit)."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise ConfigError(
            f"{str(path)!r} does not end in an image format matplotlib writes "
            f"({', '.join('.' + f for f in sorted(formats))})",
            key="--plot",
        )


def format_fit(result, noise, n_runs: int) -> str:
    pct = int(round(100 * result.confidence))
    lines = [
        f"fitted {n_runs} run(s), {result.n_samples} samples, {result.distance_min_m:.2f} to "
        f"{result.distance_max_m:.2f} m (weighting {result.weighting}, loss {result.loss})",
        f"  {'parameter':<12} {'value':>12} {'std error':>11}   {pct} % interval",
    ]
    for e in result.estimates:
        lines.append(f"  {e.name:<12} {e.value:>12.6g} {e.stderr:>11.3g}   [{e.ci_low:.6g}, {e.ci_high:.6g}]")
    lines.append(
        f"  R^2 {result.r_squared:.4f}, residual RMS {result.residual_rms:.4g} "
        f"({100 * result.relative_rms:.1f} % of the level)"
    )
    if noise is not None:
        lines.append(
            f"noise: sigma = {noise.sigma:.4g} from {len(noise.segments)} segments of "
            f"{noise.segment_m:g} m (mean of segments {noise.sigma_mean:.4g}, {pct} % interval "
            f"[{noise.sigma_ci_low:.4g}, {noise.sigma_ci_high:.4g}])"
        )
        lines.append(f"  ratio constant with distance: {noise.verdict()}")
    return "\n".join(lines)


def _threshold(args) -> int:
    from robot_runtime.calibration.model_file import load_sound_model

    model = load_sound_model(args.model)
    if args.dw is not None:
        dc = args.dw - DW_MARGIN_M
        if dc <= 0:
            raise CalibrationError(
                f"--dw {args.dw:g} m is too small for the rule d_c = d_w - {DW_MARGIN_M:g} "
                f"(d_c would be {dc:g} m): give d_w above {DW_MARGIN_M:g} m or choose --dc directly"
            )
        rule = (
            f"d_c = d_w - {DW_MARGIN_M:g} = {dc:g} m (the paper's rule keeps 95 % of the swarm "
            f"within d_w = {args.dw:g} m; it holds for a stationary nest only, a moving nest has "
            "no such rule)"
        )
    else:
        dc = args.dc
        if not dc > 0:
            raise CalibrationError(f"--dc must be a positive distance in metres, got {dc:g}")
        rule = f"d_c = {dc:g} m"
    level = model.threshold(dc)
    excess = level - model.Ae
    spread = model.sigma * level
    weak = excess < spread
    if weak:
        log.warning(
            "at %g m the nest is only %.3g above ambient while one sample scatters by %.3g "
            "(sigma x level): the gradient there is weak, consider a smaller d_c or a louder "
            "speaker",
            dc,
            excess,
            spread,
        )
    if args.json:
        print_json(
            {
                "dc_m": dc,
                "dw_m": args.dw,
                "rule": rule,
                "threshold_level": level,
                "key": THRESHOLD_KEY,
                "weak_gradient": weak,
            }
        )
        return 0
    print(rule)
    print(f"A_th = A({dc:g} m) = {model.A0:.6g} exp(-{model.alpha_per_m:.6g} x {dc:g}) + {model.Ae:.6g} = {level:.6g}")
    print(f"put this in the robot's config: {THRESHOLD_KEY}: {level:.6g}")
    return 0


#: Where the activation threshold lives in the runtime config.
THRESHOLD_KEY = "control.threshold_level"


def _record(args) -> int:
    return record_command(args)


def _describe_backend(choice) -> str:
    from robot_runtime.core.schema import to_dict

    settings = to_dict(choice.settings) if choice.settings is not None else {}
    extra = ", ".join(f"{k}={v}" for k, v in settings.items())
    return f"{choice.name} ({extra})" if extra else choice.name


def _ask_operator(k: int, runs: int, settings, as_json: bool = False) -> bool | None:
    """True: go on; False: the operator stopped; None: no operator (stdin closed)."""
    prompt = (
        f"put the robot back {settings.start_distance_m:g} m from the speaker, facing it, then "
        f"press Enter for run {k + 1} of {runs} (q then Enter stops): "
    )
    try:
        if as_json:  # stdout holds the JSON document only
            print(prompt, end="", file=sys.stderr, flush=True)
            prompt = ""
        answer = input(prompt)
    except EOFError:
        print("\nno operator input (stdin closed): stopping; use --yes to continue unattended", file=sys.stderr)
        return None
    return answer.strip().lower() not in ("q", "quit", "n", "no", "stop")


def record_command(args) -> int:
    """``calibrate record``: the exit status is 0 only if every run asked for was recorded (or the
    operator chose to stop), 130 after a stop signal, 1 when a run or a drive-back failed."""
    from robot_runtime.app import config as config_mod
    from robot_runtime.app.robot import open_robot, opened
    from robot_runtime.app.signals import StopSignals
    from robot_runtime.calibration.recorder import WalkinRecorder, WalkinSettings
    from robot_runtime.core import provenance

    out = Path(args.out)
    checks.output_dir(out, "--out")  # before any device is opened
    existing = sorted(out.glob("walkin_*.csv")) if out.is_dir() else []
    if existing:
        raise CalibrationError(
            f"{out} already holds walk-in files ({existing[0].name}, ...): give a new "
            "--out directory or move them away, so sessions do not mix"
        )
    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"run.seed={args.seed}")
    with logs.held():  # what loading says is stamped like the rest of a wall-clock session's lines
        cfg = config_mod.load(args.config, overrides)
        if cfg.run.clock == "wall":
            logs.wall_clock()
    nx, ny = cfg.nest.start_xy_m
    # A simulated world puts the explorer on the +x side of the nest, facing it. Real backends
    # never read world settings, so this changes nothing on hardware.
    cfg = replace(cfg, world=replace(cfg.world, start_pose=(nx + args.start_distance, ny, 180.0)))
    settings = WalkinSettings(
        start_distance_m=args.start_distance,
        min_distance_m=args.min_distance,
        speed_m_s=args.speed,
        dt_s=cfg.control.dt_s,
        stale_sample_s=cfg.control.stale_sample_s,
    )
    settings.validate()
    # How the file was made, in the file itself (a CSV travels without a sidecar): the facts of the
    # one provenance record every output carries, one header line each.
    made = provenance.collect(seed=cfg.run.seed)
    commit = made["git"]
    header = {
        "date": made["started_utc"],
        "software": f"{made['package']} {made['version']}"
        + (f" (git {commit['commit'][:12]}{', dirty' if commit.get('dirty') else ''})" if commit else ""),
        "command": shlex.join(made["command"]),
        "config": provenance.portable_source(cfg.source),  # never this machine's paths
        "base": _describe_backend(cfg.backends.base),
        "microphone": _describe_backend(cfg.backends.microphone),
        "start_distance_m": settings.start_distance_m,
        "min_distance_m": settings.min_distance_m,
        "speed_m_s": settings.speed_m_s,
        "dt_s": settings.dt_s,
        "seed": cfg.run.seed,
    }
    if cfg.backends.microphone.name == "sim":
        m = cfg.sound_model
        header["simulated_sound_model"] = f"A0={m.A0}, alpha_per_m={m.alpha_per_m}, Ae={m.Ae}, sigma={m.sigma}"
    outcomes: list = []  # (path, RunOutcome) per finished run
    # Outside the loops nothing moves, so a stop signal there (at the prompt, while the devices
    # open) ends the session at once; inside a loop the loop's own handling takes over.
    with StopSignals(), open_robot(cfg, ("base", "microphone")) as robot:
        base = opened(robot.base, "base")
        if settings.speed_m_s > base.limits.max_speed_m_s:
            raise CalibrationError(
                f"--speed {settings.speed_m_s:g} m/s is above the base's limit of {base.limits.max_speed_m_s:g} m/s"
            )
        recorder = WalkinRecorder(base, opened(robot.microphone, "microphone"), robot.clock, settings)
        status = _record_session(args, recorder, settings, header, out, outcomes)
    if args.json:
        print_json(
            {
                "status": status,
                "runs": [
                    {
                        "path": path,
                        "rows": o.rows,
                        "duration_s": o.duration_s,
                        "final_distance_m": o.final_distance_m,
                        "stopped": o.reason,
                        "fault": o.fault,
                    }
                    for path, o in outcomes
                ],
            }
        )
    elif outcomes:
        print(f"next: robot-runtime calibrate fit {out}/*.csv --out sound_model.yaml --plot fit.png")
    return status


def _record_session(args, recorder, settings, header: dict, out: Path, outcomes: list) -> int:
    """The walk-ins of one session; the exit status (130 after a stop signal, 1 if a run failed)."""
    from robot_runtime.calibration.recorder import INTERRUPTED
    from robot_runtime.calibration.walkin_csv import WalkinWriter

    for k in range(args.reps):
        if k > 0:
            try:
                if args.yes:
                    # back to the first run's start, so small arrival errors do not add up
                    back = recorder.drive_back(outcomes[0][1].start_pose)
                    if back == INTERRUPTED:
                        return EXIT_INTERRUPTED
                    if back != "start":
                        print(f"driving back stopped early ({back}): stopping", file=sys.stderr)
                        return 1
                else:
                    go_on = _ask_operator(k, args.reps, settings, args.json)
                    if not go_on:
                        return 0 if go_on is False else 1
            except KeyboardInterrupt:
                return EXIT_INTERRUPTED
        path = out / f"walkin_{k + 1:02d}.csv"
        with WalkinWriter(path, {**header, "run": f"{k + 1} of {args.reps}"}) as writer:
            try:
                outcome = recorder.record_run(writer)
            except KeyboardInterrupt:  # a second stop signal: the rows so far stay, marked
                writer.close(stopped=INTERRUPTED)
                raise
            writer.close(stopped=outcome.reason, final_distance_m=f"{outcome.final_distance_m:.4f}")
        outcomes.append((path, outcome))
        print(
            f"run {k + 1}: {outcome.rows} rows, {settings.start_distance_m:g} -> "
            f"{outcome.final_distance_m:.2f} m in {outcome.duration_s:.1f} s, stopped: "
            f"{outcome.reason} -> {path}",
            file=sys.stderr if args.json else sys.stdout,
        )
        if outcome.reason == INTERRUPTED:
            return EXIT_INTERRUPTED
        if outcome.fault:
            print(f"run {k + 1} ended early: {outcome.fault}; stopping the session", file=sys.stderr)
            return 1
    return 0
