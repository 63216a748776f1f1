"""``robot-runtime trials analyze FOLDER``: the series' figure and tables, beside the simulated set-up.

Reads every explorer's done trials (``swarm.trial_analysis``), simulates the hardware-arena
experiment with the robot's own configuration and one case per condition (or reads an earlier
analysis' ``trials-sim.csv`` with ``--sim``), and writes into ``--out`` (default FOLDER/analysis):
``trials-distance.csv`` (tidy: source, condition, t_s, mean_m, ci95_m, n, distance_source),
``trials-per-trial.csv``, ``trials-sim.csv``, ``trials-analysis.json`` (notes on every trial left
out, sources, provenance) and ``trials-distance.FMT``, tables first. Existing files need ``--force``.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from robot_runtime.cli import checks
from robot_runtime.cli.shared_options import add_json, print_json
from robot_runtime.cli.trials import series_parser
from robot_runtime.core.errors import ConfigError

FILES = ("trials-distance.csv", "trials-per-trial.csv", "trials-sim.csv", "trials-segments.csv", "trials-analysis.json")


def register(sub) -> None:
    p = series_parser(
        sub,
        "analyze",
        "figures and tables of a trial series, beside simulation",
        "The explorer's distance from the nest against time (mean and 95 % band per condition), "
        "beside the same set-up simulated.",
    )
    p.add_argument("--out", metavar="DIR", help="where to write (default FOLDER/analysis)")
    p.add_argument(
        "--sim",
        metavar="TRIALS-SIM.csv",
        help="the simulated curves of an earlier analysis instead of simulating again",
    )
    p.add_argument(
        "--sim-reps",
        type=checks.integer(2, 10000),
        default=30,
        metavar="N",
        help="simulated runs per condition (default 30)",
    )
    p.add_argument("--seed", type=checks.seed, default=1, metavar="N", help="the simulation's seed (default 1)")
    p.add_argument(
        "--window",
        type=checks.number(0, None, lo_open=True),
        default=100.0,
        metavar="SECONDS",
        help="first and last window of the per-trial table (default 100 s, the paper's)",
    )
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png", help="figure format")
    p.add_argument("--dpi", type=checks.integer(20, 1200), default=200, help="figure resolution")
    p.add_argument("--force", action="store_true", help="replace an earlier analysis in --out")
    add_json(p, "what was written and left out")
    p.set_defaults(func=cmd_analyze)


def _read_sim(path: str) -> list[dict]:
    from robot_runtime.core.files import read_limited

    text = read_limited(path, "simulated curves").decode("utf-8", errors="replace")
    rows = list(csv.DictReader(text.splitlines()))
    need = {"source", "condition", "t_s", "mean_m", "ci95_m", "n"}
    if not rows or need - set(rows[0]):
        raise ConfigError(f"{path} is not a trials-sim.csv (needs columns {', '.join(sorted(need))})", key="--sim")
    return [
        {
            **r,
            "t_s": float(r["t_s"]),
            "mean_m": float(r["mean_m"]),
            "ci95_m": float(r["ci95_m"]) if r["ci95_m"] else float("nan"),
            "n": int(r["n"]),
        }
        for r in rows
    ]


def cmd_analyze(args) -> int:
    from robot_runtime.core import provenance
    from robot_runtime.swarm import results, trial_figures
    from robot_runtime.swarm import trial_analysis as ta

    folder = Path(args.folder)
    out = Path(args.out) if args.out else folder / "analysis"
    checks.output_dir(out, "--out")
    existing = [f for f in (*FILES, f"trials-distance.{args.format}") if (out / f).exists()]
    if existing and not args.force:
        raise ConfigError(
            f"{out} already holds an analysis ({existing[0]}, ...): give --force to replace it", key="--out"
        )
    sim_given = _read_sim(args.sim) if args.sim else None
    if not folder.is_dir():
        raise ConfigError(f"{folder} is not a folder", key="FOLDER")
    series = ta.load_series(folder)
    if not series.trials:
        raise ConfigError(f"{folder} has no trial to analyse: {'; '.join(series.notes) or 'no done trial'}")
    say = sys.stderr if args.json else sys.stdout
    for note in series.notes:
        print(f"note: {note}", file=say)
    trial_curves = ta.curves(series.trials, list(series.conditions))
    if sim_given is None:
        print(
            f"simulating the hardware arena with the robot's configuration: {len(series.conditions)} "
            f"conditions x {args.sim_reps} runs ...",
            flush=True,
            file=say,
        )
        sim = ta.simulate(series.plan, series.conditions, args.sim_reps, args.seed)
        sim_rows, sim_prov = ta.sim_curves(sim), sim.provenance
        sim_segments = ta.sim_segment_rows(sim)
    else:
        sim_rows, sim_prov, sim_segments = sim_given, {"from": str(args.sim)}, []
    segments = ta.segment_rows(series.trials, list(series.conditions))
    sources = sorted({t.source for t in series.trials})
    prov = provenance.collect(
        seed=args.seed,
        reps=args.sim_reps,
        config={"series": str(folder), "plans": series.plans, "simulation": sim_prov},
    )
    written = results.write_table(
        out / "trials-distance.csv",
        trial_curves + sim_rows,
        prov,
        parquet=False,
        description="distance from the nest per block time: trials and simulation, "
        "mean and 95 % CI half-width over trials / runs",
    )
    written += results.write_table(
        out / "trials-per-trial.csv",
        ta.trial_rows(series.trials, args.window),
        prov,
        parquet=False,
        description="one row per analysed trial",
    )
    written += results.write_table(
        out / "trials-sim.csv",
        sim_rows,
        prov,
        parquet=False,
        description="the simulated curves (give to --sim to reuse)",
    )
    if segments:
        written += results.write_table(
            out / "trials-segments.csv",
            segments + sim_segments,
            prov,
            parquet=False,
            description="moving nest: the explorer's mean distance per metre of the "
            "nest's journey, trials and simulation",
        )
    doc = {
        "conditions": series.conditions,
        "robots": list(series.plans),
        "distance_sources": sources,
        "trials": len(series.trials),
        "left_out": series.notes,
    }
    provenance.write_json(out / "trials-analysis.json", doc, prov)
    n = {c: sum(1 for t in series.trials if t.condition == c) for c in series.conditions}
    cfg = series.plan["config"]
    dc = series.plan.get("work_area_radius_m") or cfg["control"].get("work_area_radius_m")
    robots = len(series.plans)
    title = (
        f"Explorer's distance from the nest: {robots} robot{'s' if robots > 1 else ''}, "
        + ", ".join(f"{c} {k} trials" for c, k in n.items())
        + f"\nbeside the hardware arena simulated with the robot's configuration ({sim_rows[0]['n']} runs each)"
    )
    try:
        fig = trial_figures.plot_distance(
            trial_curves + sim_rows,
            out / "trials-distance",
            fmt=args.format,
            dpi=args.dpi,
            title=title,
            source_text=", ".join(sources),
            dc_m=dc,
        )
        figs = [fig]
        if segments:
            figs.append(
                trial_figures.plot_segments(
                    segments + sim_segments,
                    out / "trials-segments",
                    fmt=args.format,
                    dpi=args.dpi,
                    title="Moving nest: the explorer's distance by segment of the nest's journey\n"
                    "beside the hardware arena simulated (its journey taken at the nest's nominal speed)",
                    source_text=", ".join(sources),
                )
            )
    except Exception as err:  # the tables are on disk: a failed figure is reported, never loses them
        print(f"robot-runtime: the figure could not be drawn ({err}); the tables are in {out}", file=sys.stderr)
        return 1
    if args.json:
        print_json(
            {
                "written": [str(p) for p in [*written, out / "trials-analysis.json", *figs]],
                "distance_sources": sources,
                "left_out": series.notes,
                "trials": len(series.trials),
            }
        )
        return 0
    for path in [*written, out / "trials-analysis.json", *figs]:
        print(f"  wrote {path}")
    return 0
