"""``reproduce``, ``swarm`` and ``design``: the swarm simulator's commands.

- ``reproduce NAME|all|FILE``: run the paper's experiments (``configs/experiments``) or your own
  experiment file; per experiment, into ``OUT/NAME/seed-S/``: the tidy tables, the JSON summary
  with its provenance, the figures (``--format png|pdf|svg``, ``--dpi``) and the markdown.
- ``swarm --config FILE [--set key=value ...]``: one ad-hoc configuration, printed as a table
  (``--out DIR``: ``swarm.json`` and the tidy tables). FILE is a swarm file or a robot runtime
  config (``configs/sim.yaml``): the same sections and keys, plus ``swarm`` (robot count, contact,
  engine, d_r values, duration, targets); ``backends`` is ignored, ``run.duration_s`` and
  ``run.seed`` are used when ``swarm.duration_s`` / ``--seed`` are not given.
- ``design --dw METRES [--vn SPEED] [--config FILE] [--set key=value ...]``: the d_c, M and D that
  keep >= 95 % of the robots within d_w, found by simulation, beside the paper's rule d_c = d_w - 4
  (``--out DIR``: ``design.json``); for the robot of FILE (its sound model, speed, turn mode, motion
  noise, robot count), the paper's robot without one; it prints the set-up it assumed.

Everything is checked before the first run: the experiment files, whether each report can lay
out its axes, and that no result folder would be overwritten (``--force`` replaces one).

Every finished chunk of runs is kept in the output folder as it completes (``swarm.checkpoint``;
``swarm`` and ``design`` only with ``--out``). SIGINT and SIGTERM stop the work, keep what is
finished, print one line saying how much is done and how to continue, and exit with 130 / 143;
the same command on the same folder (or with ``--resume``, which insists on something to resume)
runs only what is missing, with the numbers of an uninterrupted run. A folder of another study,
configuration, seed or version, a damaged chunk or an edited manifest: one line, exit 2. All
three take ``--workers N`` (local Dask cluster) or ``--scheduler ADDRESS``; the default runs
in-process. The same seed gives the same numbers either way. All three need the ``swarm`` extra,
Dask the ``cluster`` extra, ``swarm --record`` the ``telemetry`` extra: checked before any run.
All three take ``--json``. Progress as every long command shows it (``cli.progress``). Numeric options
are ranged (``cli.checks``), the scheduler must answer and a sweep's memory estimate must fit in
this machine before the first run; a write that fails afterwards exits with status 1.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import os
import signal
import sys
import time
from pathlib import Path

from robot_runtime.app.config import MAX_DURATION_S
from robot_runtime.cli import checks, progress
from robot_runtime.cli.shared_options import add_deprecated, add_json, add_overrides, print_json
from robot_runtime.core import extras
from robot_runtime.core.errors import ConfigError

log = logging.getLogger("robot_runtime.cli")

EXAMPLES = """\
examples:
  robot-runtime reproduce containment --reps 30 --out results      -> results/containment/seed-1/
  robot-runtime reproduce all --workers 2 --format pdf
  robot-runtime reproduce my-study.yaml --seed 7 --force
  robot-runtime swarm --config configs/sim.yaml --set control.multiplier_M=6 --set swarm.robots=20
  robot-runtime design --dw 14 --vn 0.125
  robot-runtime design --dw 6 --config my-robot.yaml --set swarm.robots=5
"""


def _add_scale_out(p: argparse.ArgumentParser, seed_help: str = "master seed (default 1)") -> None:
    p.add_argument("--seed", type=checks.seed, default=None, help=seed_help)
    p.add_argument(
        "--workers",
        type=checks.integer(0, checks.MAX_WORKERS),
        default=0,
        help="run on a local Dask cluster of N worker processes",
    )
    p.add_argument("--scheduler", default=None, help="run on the Dask scheduler at ADDRESS (tcp://host:8786)")
    p.add_argument("--chunk-reps", type=checks.integer(1), default=30, help="repetitions per Dask task (default 30)")
    add_json(p)


def _check_scale_out(args) -> None:
    """Before any work: the scheduler answers (a typo costs a second, not a traceback after 10 s)."""
    checks.scheduler(args.scheduler, args.workers)


def _require(args) -> None:
    """The extras this command needs, before any work: the swarm's, and Dask's when asked for."""
    extras.require("swarm", args.command)
    checks.numba_threads()
    if args.workers or args.scheduler:
        extras.require("cluster", f"{args.command} --workers/--scheduler")


def _add_output(p: argparse.ArgumentParser, figures: bool = False) -> None:
    p.add_argument("--force", action="store_true", help="replace results already in the output folder")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted study in the output folder (running the same command "
        "again does too; --resume refuses a folder with nothing to resume)",
    )
    if figures:
        p.add_argument(
            "--format",
            default="png",
            choices=("png", "pdf", "svg"),
            dest="fig_format",
            help="figure file format (default png)",
        )
        p.add_argument(
            "--dpi", type=checks.integer(10, 2400), default=200, help="figure resolution in dots per inch (default 200)"
        )


def _parser(sub, name: str, help: str, config_help: str | None = None):
    """One of this module's commands, with the shared examples; ``config_help``: it takes ``--config``."""
    p = sub.add_parser(name, help=help, epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    if config_help is not None:
        p.add_argument("--config", default=None, metavar="FILE|NAME", help=config_help)
    return p


def register(sub) -> None:
    p = _parser(sub, "reproduce", "run the paper's simulation experiments and write reports")
    p.add_argument(
        "name",
        help="containment, heatmap, search-stationary, search-moving, hardware-arena, "
        "all, or the path of an experiment file",
    )
    p.add_argument(
        "--reps",
        type=checks.integer(2),
        default=None,
        help="repetitions per configuration (default: the file's, 30; at least 2 for an interval)",
    )
    p.add_argument(
        "--out",
        default="results",
        help="output directory (default results/); each experiment writes into OUT/NAME/seed-S/",
    )
    _add_output(p, figures=True)
    _add_scale_out(p)
    p.set_defaults(func=_interruptible(cmd_reproduce))

    p = _parser(
        sub,
        "swarm",
        "simulate one swarm configuration",
        "swarm or robot runtime configuration YAML, or a shipped config by name (sim, ...) "
        "(default: built-in defaults, 1500 s)",
    )
    add_overrides(p, "swarm.robots=20")
    p.add_argument("--reps", type=checks.integer(1), default=30, help="repetitions (default 30)")
    p.add_argument("--out", default=None, help="also write swarm.json and the tidy tables into this folder")
    _add_output(p)
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE.rrd",
        help="replay one run and save its trajectory as a rerun recording (as run --record)",
    )
    p.add_argument(
        "--record-run",
        type=checks.integer(0),
        default=0,
        metavar="I",
        help="which repetition --record replays (default 0)",
    )
    add_deprecated(p, "--telemetry-record", "--record")
    add_deprecated(p, "--telemetry-run", "--record-run")
    _add_scale_out(p, "master seed (default: the file's run.seed, else 1)")
    p.set_defaults(func=_interruptible(cmd_swarm))

    p = _parser(
        sub,
        "design",
        "recommend d_c, M and D for a wanted containment radius d_w",
        "design for this robot: a runtime or swarm configuration (its sound model, speed, "
        "turn mode, motion noise, robots); default: the paper's robot",
    )
    add_overrides(p, "robot.speed_m_s=0.3")
    p.add_argument(
        "--dw",
        type=checks.number(1.0, 1000.0, lo_open=True),
        required=True,
        help="radius (m) that must hold >= 95 %% of the robots",
    )
    p.add_argument(
        "--vn", type=checks.number(0.0, 1.0), default=0.0, help="nest speed as a fraction of v_r (default 0)"
    )
    p.add_argument("--reps", type=checks.integer(2, 100_000), default=10, help="repetitions per candidate (default 10)")
    p.add_argument(
        "--duration",
        type=checks.number(0.0, MAX_DURATION_S, lo_open=True),
        default=1500.0,
        help="run length for a stationary nest (s)",
    )
    p.add_argument(
        "--fraction", type=checks.number(0.0, 1.0), default=0.95, help="wanted fraction within d_w (default 0.95)"
    )
    p.add_argument("--out", default=None, help="also write design.json (every candidate, provenance) here")
    _add_output(p)
    _add_scale_out(p)
    p.set_defaults(func=_interruptible(cmd_design))


def _interruptible(handler):
    """Run a study command so that SIGINT / SIGTERM end it with one line and 128 + the signal's number.

    The handler appends each study's checkpoint to ``args.stores`` as it claims its folder, so
    the line can say how much is kept and where.
    """
    from robot_runtime.app.signals import SignalAbort, StopSignals

    @functools.wraps(handler)
    def run(args) -> int:
        args.stores = []
        if not log.isEnabledFor(logging.INFO):
            # Dask's own lines (and its workers', which inherit the environment) would bury ours
            # on stderr; -v shows them. Its errors too: a failed task is reported by the command in
            # one line, and a stop leaves workers logging lost heartbeats while the cluster closes.
            # Read when dask is first imported, so set it now.
            os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
        with StopSignals():  # no callback: a stop signal raises SignalAbort at once
            try:
                return handler(args)
            except SignalAbort as err:
                print(interruption_line(err.signal_name, args.stores, args.command), file=sys.stderr, flush=True)
                return 128 + signal.Signals[err.signal_name].value

    return run


def interruption_line(signal_name: str, stores: list, command: str) -> str:
    """``stopped by SIGTERM: 12 of 40 runs done, kept in DIR; ...`` (one line)."""
    if not stores:
        return f"robot-runtime: {command} stopped by {signal_name} before any run was kept" + (
            "" if command == "reproduce" else " (pass --out DIR to keep finished runs)"
        )
    done = sum(s.done_runs for s in stores)
    total = sum(s.total_runs for s in stores)
    folders = ", ".join(str(s.folder.parent) for s in stores if s.done_runs)
    share = f"{done} of {total}" if total else f"{done}"
    if not folders:
        return (
            f"robot-runtime: {command} stopped by {signal_name} before any run finished (0 of {total}); "
            "run the same command again to start"
        )
    return (
        f"robot-runtime: {command} stopped by {signal_name}: {share} runs done, kept in {folders}; "
        "run the same command again (or add --resume) to continue"
    )


def _check_memory(cfg, reps: int, args, *, what: str, record_every: int = 40) -> None:
    """Refuse a sweep that cannot fit in this machine's memory, with the estimate (``swarm.budget``)."""
    from robot_runtime.swarm.budget import memory_estimate_bytes

    parallel = args.workers if args.workers and not args.scheduler else 1
    need = memory_estimate_bytes(cfg, reps, args.chunk_reps, parallel_chunks=parallel, record_every=record_every)
    checks.memory(
        need,
        f"{what}: {reps} runs of {cfg.swarm.robots} robots for {cfg.n_steps} steps",
        "use fewer robots, repetitions or steps (or a smaller --chunk-reps)",
    )


def cmd_reproduce(args) -> int:
    _require(args)
    args.seed = 1 if args.seed is None else args.seed
    # Everything that can be wrong is found before the first run: files, layouts, result folders.
    plans = _plan_reproduce(args)
    stores = _claim_result_folders(plans, args)
    plans, stores = _drop_finished(plans, stores)
    args.stores.extend(stores)
    for store in stores:
        if store.done_runs:
            log.info("%s: resuming, %d of %d runs already done", store.folder.parent, store.done_runs, store.total_runs)
    start_all = time.perf_counter()
    done, failures = _run_plans(plans, stores, args)
    total_s = time.perf_counter() - start_all
    if args.json:
        print_json({"experiments": done, "seed": args.seed, "total_s": total_s, "failures": failures})
    else:
        print(f"total {total_s:.1f} s")
    for failure in failures:
        print(f"robot-runtime: report failed: {failure}", file=sys.stderr)
    return 1 if failures else 0


def _plan_reproduce(args) -> list[tuple]:
    """(experiment, cells, reps, result folder) of every experiment asked for, each checked (memory, folder names)."""
    from robot_runtime.swarm import experiments, results, study

    names = list(experiments.EXPERIMENT_NAMES) if args.name == "all" else [args.name]
    plans = []
    for name in names:
        exp, cl = study.prepare(name)
        reps = args.reps or exp.reps
        for c in cl:  # the largest cell decides; the cells of a sweep run one after another
            _check_memory(c.config, reps, args, what=f"{exp.name}")
        folder = results.result_dir(args.out, exp.name, args.seed)
        plans.append((exp, cl, reps, folder))
    _check_scale_out(args)
    seen = [p[3] for p in plans]
    for exp, _, _, folder in plans:
        if seen.count(folder) > 1:
            raise ConfigError(f"two experiments are named {exp.name!r}: they would share {folder}")
    return plans


def _claim_result_folders(plans, args) -> list:
    """Claim every plan's result folder (each checked before the first is touched): their stores."""
    from robot_runtime.swarm import study

    stores = []
    several = len(plans) > 1
    for exp, cl, reps, folder in plans:
        ident = study.identity(exp, cl, args.seed, reps, args.chunk_reps)
        stores.append(
            study.claim(
                folder,
                exp.name,
                ident,
                len(cl) * reps,
                force=args.force,
                resume=args.resume and not several,
                finished_ok=several,
            )
        )
    if several and all(s.finished for s in stores):
        raise ConfigError(
            f"{args.out} already holds the finished results of every experiment of seed {args.seed}; "
            "pass --force to replace them, or choose another --out or --seed",
            key="--out",
        )
    if args.resume and several and not any(s.done_runs and not s.finished for s in stores):
        raise ConfigError(f"nothing to resume under {args.out}: no interrupted study of seed {args.seed}")
    return stores


def _drop_finished(plans, stores) -> tuple[list, list]:
    """The plans and stores left to run: what finished before (``reproduce all`` resumed) is kept as it is."""
    for store, (exp, *_rest) in zip(stores, plans, strict=True):
        if store.finished:
            log.warning("%s: already finished in %s, kept", exp.name, store.folder.parent)
    return [p for p, s in zip(plans, stores, strict=True) if not s.finished], [s for s in stores if not s.finished]


def _run_plans(plans, stores, args) -> tuple[list, list]:
    """Simulate and report every plan in turn: (what each wrote, the failures of reports)."""
    from robot_runtime.swarm import distributed

    failures = []
    done = []
    bar = progress.bar(sum(s.total_runs for s in stores), "reproduce", initial=sum(s.done_runs for s in stores))
    try:
        with distributed.Runner(args.workers, args.scheduler) as runner:
            for (exp, cl, reps, folder), store in zip(plans, stores, strict=True):
                entry, failure = _reproduce_one(exp, cl, reps, folder, args, runner, bar, store)
                done.append(entry)
                if failure:
                    failures.append(failure)
    finally:
        bar.close()
    return done, failures


def _reproduce_one(exp, cl, reps, folder, args, runner, bar, store) -> tuple[dict, str | None]:
    """Simulate one experiment and write its files: (what was written, the report's failure or None)."""
    from robot_runtime.swarm import study
    from robot_runtime.swarm.reporting import ReportError

    bar.set_description(exp.name)
    result = study.simulate(
        exp,
        cl,
        args.seed,
        reps,
        runner=runner,
        chunk_reps=args.chunk_reps,
        progress=bar.update,
        store=store,
        figure_format=args.fig_format,
        dpi=args.dpi,
    )
    entry = {
        "experiment": exp.name,
        "configurations": len(cl),
        "reps": reps,
        "elapsed_s": result.wall_time_s,
        "folder": str(folder),
    }
    try:
        paths = checks.written(
            lambda: result.write(folder, fmt=args.fig_format, dpi=args.dpi), f"the {exp.name} report into {folder}"
        )
    except ReportError as err:
        return entry, str(err)
    entry["files"] = [str(p) for p in paths]
    # The report adds the comparison with the paper to NAME.json: show it from there.
    summary = json.loads((folder / f"{exp.name}.json").read_text(encoding="utf-8"))
    entry["max_abs_difference_from_paper"] = summary.get("max_abs_difference_from_paper")
    entry["difference_from_paper"] = summary.get("difference_from_paper")
    lines = [
        f"{exp.name}: {len(cl)} configurations x {reps} runs in {result.wall_time_s:.1f} s -> {folder}/ "
        f"({', '.join(p.name for p in paths if p.suffix in ('.json', '.md', '.csv'))})",
        *("  " + line for line in headline(summary)),
    ]
    for line in lines:
        if args.json:  # stdout holds the JSON document only
            log.info("%s", line)
        else:
            bar.write(line)
    return entry, None


def headline(summary: dict) -> list[str]:
    lines = []
    if summary.get("max_abs_difference_from_paper") is not None:
        worst = summary["max_abs_difference_from_paper"]
        lines.append(f"largest difference from the paper's table: {worst:.2f}")
    for case, diff in (summary.get("difference_from_paper") or {}).items():
        lines.append(f"{case}: difference from the paper {', '.join(f'{d:+.1f}' for d in diff)}")
    return lines


def load_swarm_config(path: str | None, sets: list[str]):
    """(config, seed from ``run.seed`` or None) of a swarm or runtime config file, ``--set`` applied."""
    from robot_runtime.swarm import config as swarm_config

    return swarm_config.load_file(path, sets)


def cmd_swarm(args) -> int:
    from robot_runtime.swarm import study

    _require(args)
    if args.record:
        extras.require("telemetry", "swarm --record")
    cfg, file_seed = load_swarm_config(args.config, args.overrides)
    if args.seed is None:
        args.seed = 1 if file_seed is None else file_seed
    _check_scale_out(args)
    _check_memory(cfg, args.reps, args, what="swarm", record_every=4 if args.record else 0)
    telemetry = None
    if args.record:
        from robot_runtime.telemetry.options import make_options

        if not 0 <= args.record_run < args.reps:
            raise ConfigError(f"--record-run must be between 0 and {args.reps - 1}, got {args.record_run}")
        # checked before the runs; an existing file is kept unless --force, as the results folder is
        telemetry = make_options(record_path=args.record, overwrite=args.force)
    exp, cells = study.single(cfg, source=args.config)
    out = store = None
    if args.out:
        out = Path(args.out)
        store = study.claim(
            out,
            study.SINGLE_NAME,
            study.identity(exp, cells, args.seed, args.reps, args.chunk_reps),
            args.reps,
            force=args.force,
            resume=args.resume,
        )
        args.stores.append(store)
    elif args.resume:
        raise ConfigError("--resume needs --out (the folder of the interrupted study)")
    bar = progress.bar(args.reps, "swarm", initial=store.done_runs if store else 0)
    try:
        result = study.simulate(
            exp,
            cells,
            args.seed,
            args.reps,
            workers=args.workers,
            scheduler=args.scheduler,
            chunk_reps=args.chunk_reps,
            progress=bar.update,
            store=store,
        )
    finally:
        bar.close()
    elapsed = result.wall_time_s
    stats = study.single_statistics(cfg, result.run_results[0])  # the numbers of swarm.json, unrounded for the text
    mean, ci = stats["within"]
    text = [
        f"{args.reps} runs of {cfg.swarm.robots} robots, {stats['duration_s']:g} s, in {elapsed:.2f} s",
        "robots within d_r of the nest (time average):",
    ]
    text += [f"  d_r = {dr:6.2f} m: {m:6.2f} ± {h:.2f}" for dr, m, h in zip(stats["dr"], mean, ci, strict=True)]
    if "found" in stats:
        text.append("targets found:")
        text += [f"  t = {t:8.0f} s: {m:6.2f} ± {h:.2f}" for t, m, h in zip(stats["t_s"], *stats["found"], strict=True)]
    if not args.json:  # shown before the files are written: a full disk does not cost the numbers
        print("\n".join(text), flush=True)
    written = []
    if out is not None:
        paths = checks.written(lambda: result.write(out), f"the results into {out}")
        written = [str(p) for p in paths if p.suffix in (".json", ".csv")]
        if not args.json:
            print(f"wrote {', '.join(written)}", flush=True)
    if telemetry is not None:
        from robot_runtime.swarm import engine
        from robot_runtime.telemetry.swarm import log_swarm_run

        # The replay is that very run of the batch (same seeds); every 4th step is 10 frames/s.
        rec = engine.record_run(cfg, args.seed, 0, args.record_run, every_n_steps=4)
        log_swarm_run(telemetry, **rec.as_kwargs(), provenance={**result.provenance, "replayed_rep": args.record_run})
        if not args.json:
            print(f"run {args.record_run} recorded to {args.record}")
    if args.json:
        summary = {k: v for k, v in result.summary().items() if k in ("within", "found")}  # swarm.json's
        print_json(
            {
                **summary,
                "runs": args.reps,
                "robots": cfg.swarm.robots,
                "simulated_s": stats["duration_s"],
                "seed": args.seed,
                "elapsed_s": elapsed,
                "recording": args.record,
                "written": written,
            }
        )
    return 0


def _design_base(args) -> tuple[dict | None, str | None, Path | None]:
    """The raw sections ``design`` starts every candidate from: FILE's with --set, or the defaults."""
    from robot_runtime.app import config as runtime_config
    from robot_runtime.core import resources

    if args.config is None:
        return (runtime_config.apply_overrides({}, args.overrides) if args.overrides else None), None, None
    path = resources.config_path(args.config)
    try:
        data = runtime_config.read_config_data(path, args.overrides)
    except ConfigError as err:
        raise runtime_config.blame_overrides(err, args.overrides) from None
    return data, str(path), path.resolve().parent


def cmd_design(args) -> int:
    from robot_runtime.core import provenance
    from robot_runtime.core.schema import to_dict
    from robot_runtime.swarm import design

    _require(args)
    args.seed = 1 if args.seed is None else args.seed
    if not 0 < args.fraction < 1:
        raise ConfigError(f"--fraction must be between 0 and 1, got {args.fraction}")
    _check_scale_out(args)
    base, source, base_dir = _design_base(args)
    # The largest candidate (d_c just below d_w), times the candidates evaluated together; a bad
    # key or value of FILE or --set is found here, before any run.
    try:
        cfg = design.design_config(
            args.dw,
            args.vn,
            args.duration,
            args.dw - 0.5,
            10.0,
            1000.0,
            base=base,
            source=source or "design",
            base_dir=base_dir,
        )
    except ConfigError as err:
        from robot_runtime.app.config import blame_overrides

        raise blame_overrides(err, args.overrides) from None
    _check_memory(cfg, args.reps * len(design.DESIGN_CANDIDATES[args.vn > 0]), args, what="design", record_every=0)
    goal = design.goal(
        args.dw, args.vn, reps=args.reps, seed=args.seed, duration_s=args.duration, fraction=args.fraction
    )
    out = store = None
    if args.out:
        from robot_runtime.swarm import checkpoint, study

        out = Path(args.out)
        ident = checkpoint.identity(
            "design", {"goal": goal, "robot": to_dict(cfg)}, seed=args.seed, reps=args.reps, chunk_reps=args.chunk_reps
        )
        # The scan's length depends on its results: no total is known beforehand (0).
        store = study.claim(out, "design", ident, 0, force=args.force, resume=args.resume)
        args.stores.append(store)
    elif args.resume:
        raise ConfigError("--resume needs --out (the folder of the interrupted design)")
    started = provenance.now_utc()
    bar = progress.bar(None, "design", initial=store.done_runs if store else 0)  # the scan's length is not known
    try:
        found = design.recommend_study(
            args.dw,
            args.vn,
            reps=args.reps,
            seed=args.seed,
            duration_s=args.duration,
            fraction=args.fraction,
            workers=args.workers,
            scheduler=args.scheduler,
            chunk_reps=args.chunk_reps,
            store=store,
            progress=bar.update,
            base=base,
            source=source,
            base_dir=base_dir,
        )
    finally:
        bar.close()
    path = None
    if out is not None and store is not None:  # (claimed together)
        record = provenance.collect(
            seed=args.seed,
            reps=args.reps,
            started=started,
            config=found["goal"] | {"grid": found["grid"], "robot": to_dict(cfg)},
        )
        path = out / "design.json"
        checks.written(lambda: provenance.write_json(path, found, record), str(path))
        store.mark_finished()
    if args.json:
        print_json({**found, "written": str(path) if path else None})
    else:
        for line in design.format_recommendation(found):
            print(line)
        if path is not None:
            print(f"wrote {path}")
    return 0
