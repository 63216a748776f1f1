"""Run the fidelity study of docs/fidelity.md and write its tables and figures.

The study file (default ``configs/experiments/fidelity/study.yaml``, read by
``robot_runtime.swarm.fidelity``) lists the open modelling choices one at a time, a grid of
combinations and the moving-nest sensitivity. This script runs every sweep with the compiled
kernel and writes ``fidelity.json`` (every table and score), ``fidelity.md`` (the tables) and
``fidelity-*.png`` into ``--out``. On a 2-core machine the whole study takes about 25 minutes.

``--joint`` runs the joint study instead: every candidate set-up of the study file's ``joint``
list scored against the containment, stationary-search and moving-search tables at once. Each
candidate's result is written to ``OUT/joint/LABEL.json`` as soon as it completes, and a re-run
skips candidates whose file is there (same keys, runs and seed), so an interrupted study resumes.
``--mechanism`` records moving-nest runs of the current and the best candidate and draws how the
robots keep or lose the nest.

Run from the repository root: ``python scripts/fidelity_study.py [--out results/fidelity]
[--reps N] [--moving-reps N] [--skip-moving] [--skip-grid] [--joint [--mechanism]]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robot_runtime.swarm import distributed, engine, experiments, fidelity  # noqa: E402


def run(exp, reps: int, seed: int) -> dict:
    cells = experiments.cells(exp)
    results = distributed.run_sweep([c.config for c in cells], seed, reps)
    return experiments.summarise(exp, results, cells)


def scored_runs(study, exps: dict, variant, reps: int) -> dict:
    out = {}
    for name in study.scored:
        if name in variant.skip:
            continue
        summary = run(fidelity.variant_experiment(exps[name], study.plain, variant), reps, study.seed)
        out[name] = {"summary": summary, "score": fidelity.score(summary, exps[name].paper)}
    return out


def _fmt(v, digits=2) -> str:
    return "" if v is None else f"{v:.{digits}f}"


def one_at_a_time_table(study, rows: dict) -> list[str]:
    fit, cont = study.fit, [n for n in study.scored if n != study.fit][0]
    lines = [
        f"| choice | variant | {fit}: mean abs diff | largest | {cont}: mean abs diff | largest | "
        "Unbounded at 1000 s | d_c = 10 at 200 s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in rows.items():
        if fit not in r:
            continue
        s = r[fit]["summary"]
        cases = list(s["case"])
        unb = s["mean"][cases.index("Unbounded")][-1] if "Unbounded" in cases else None
        dc10 = s["mean"][cases.index("d_c = 10")][0] if "d_c = 10" in cases else None
        c = r.get(cont, {}).get("score", {})
        lines.append(
            f"| {r['group']} | {label} | {_fmt(r[fit]['score']['mean_abs'])} | "
            f"{_fmt(r[fit]['score']['max_abs'])} | {_fmt(c.get('mean_abs'), 3)} | {_fmt(c.get('max_abs'))} | "
            f"{_fmt(unb, 1)} | {_fmt(dc10, 1)} |"
        )
    return lines


def search_table(summary: dict, paper: dict) -> list[str]:
    times = summary["t_s"]
    lines = ["| case | " + " | ".join(f"{t:g} s" for t in times) + " |", "|---|" + "---|" * len(times)]
    for case, row in zip(summary["case"], summary["mean"], strict=True):
        ref = paper.get(case)
        cells = [
            f"{m:.1f}" + ("" if ref is None else f" / {p:.1f} / {m - p:+.1f}")
            for m, p in zip(row, ref or row, strict=True)
        ]
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return lines


def containment_table(summary: dict, paper: dict) -> list[str]:
    diff = fidelity.differences(summary, paper)
    lines = [
        "| d_r \\ d_c | " + " | ".join(f"{c:g}" for c in summary["dc"]) + " |",
        "|---|" + "---|" * len(summary["dc"]),
    ]
    for i, dr in enumerate(summary["dr"]):
        cells = [
            "" if summary["mean"][i][j] is None else f"{summary['mean'][i][j]:.2f} ({diff[i, j]:+.2f})"
            for j in range(len(summary["dc"]))
        ]
        lines.append(f"| {dr:g} | " + " | ".join(cells) + " |")
    return lines


def grid_table(study, grid: dict) -> list[str]:
    keys = list(study.grid)
    cont = [n for n in study.scored if n != study.fit][0]
    lines = [
        "| " + " | ".join(fidelity._short(k) for k in keys) + f" | {study.fit}: mean abs diff | largest | "
        f"{cont}: mean abs diff | largest |",
        "|---" * (len(keys) + 4) + "|",
    ]
    for r in grid.values():
        vals = [str(r["set"][k]) for k in keys]
        f, c = r[study.fit]["score"], r[cont]["score"]
        lines.append(
            "| " + " | ".join(vals) + f" | {_fmt(f['mean_abs'])} | {_fmt(f['max_abs'])} | "
            f"{_fmt(c['mean_abs'], 3)} | {_fmt(c['max_abs'])} |"
        )
    return lines


def moving_table(moving: dict) -> list[str]:
    if not moving:
        return []
    plain = moving["plain"]["final"]
    cases = list(plain)
    lines = ["| choice | variant | " + " | ".join(cases) + " |", "|---|---|" + "---|" * len(cases)]
    for label, r in moving.items():
        cells = [
            f"{r['final'][c]:.1f}" + ("" if label == "plain" else f" ({r['final'][c] - plain[c]:+.1f})") for c in cases
        ]
        lines.append(f"| {r['group']} | {moving_label(label, r)} | " + " | ".join(cells) + " |")
    return lines


def moving_label(label: str, r: dict) -> str:
    """A moving-nest row's variant: a combination shows the keys it ran with (a square drops the radial ones)."""
    if r["group"] != "best combination":
        return label
    return describe(r["set"])


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path, rect=None, **options) -> Path:
    """Lay ``fig`` out (inside ``rect``), write it to ``path`` at 100 dpi and close it."""
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=100, **options)
    plt.close(fig)
    return path


def plot_one_at_a_time(study, rows: dict, path: Path) -> Path:
    plt = _pyplot()
    cont = [n for n in study.scored if n != study.fit][0]
    labels = [f"{r['group']}: {label}" for label, r in rows.items() if study.fit in r]
    fit_mad = [r[study.fit]["score"]["mean_abs"] for r in rows.values() if study.fit in r]
    cont_max = [r[cont]["score"]["max_abs"] for r in rows.values() if study.fit in r]
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.32 * len(labels) + 1.5), sharey=True)
    y = np.arange(len(labels))
    axes[0].barh(y, fit_mad, color="tab:blue")
    axes[0].set_xlabel(f"{study.fit}: mean |ours - paper| (targets)")
    axes[1].barh(y, cont_max, color="tab:orange")
    axes[1].axvline(study.containment_limit, color="k", ls="--", lw=1, label=f"limit {study.containment_limit}")
    axes[1].set_xlabel(f"{cont}: largest |ours - paper| (robots)")
    axes[1].legend(fontsize=8)
    axes[0].set_yticks(y, labels, fontsize=8)
    axes[0].invert_yaxis()
    for ax in axes:
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle("One open choice at a time (everything else plain)", fontsize=10)
    return _save(plt, fig, path)


def plot_grid(study, grid: dict, path: Path) -> Path | None:
    keys = list(study.grid)
    if len(keys) != 2:
        return None
    plt = _pyplot()
    cont = [n for n in study.scored if n != study.fit][0]
    xs, series = study.grid[keys[0]], study.grid[keys[1]]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    cont_curves = {}
    for v in series:
        rs = [r for r in grid.values() if r["set"][keys[1]] == v]
        label = f"{fidelity._short(keys[1])} = {v}"
        axes[0].plot(xs, [r[study.fit]["score"]["mean_abs"] for r in rs], "o-", label=label)
        axes[0].plot(xs, [r[study.fit]["score"]["max_abs"] for r in rs], "x:", color=axes[0].lines[-1].get_color())
        cont_curves[label] = tuple(r[cont]["score"]["max_abs"] for r in rs)
    if len(set(cont_curves.values())) == 1:
        # The series key does not reach this experiment (targets do not change containment): one line, said so.
        axes[1].plot(
            xs,
            next(iter(cont_curves.values())),
            "o-",
            color="k",
            label=f"every {fidelity._short(keys[1])} (no effect here)",
        )
    else:
        for label, curve in cont_curves.items():
            axes[1].plot(xs, curve, "o-", label=label)
    axes[0].axhline(3.0, color="k", ls="--", lw=1)
    axes[0].set_title(f"{study.fit}: mean (o) and largest (x) |diff|", fontsize=9)
    axes[0].set_ylabel("targets")
    axes[1].axhline(study.containment_limit, color="k", ls="--", lw=1)
    axes[1].set_title(f"{cont}: largest |diff|", fontsize=9)
    axes[1].set_ylabel("robots")
    for ax in axes:
        ax.set_xlabel(fidelity._short(keys[0]))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"Combinations with {', '.join(f'{fidelity._short(k)} = {v}' for k, v in study.grid_fixed.items())}",
        fontsize=10,
    )
    return _save(plt, fig, path)


def plot_search_fit(summaries: dict[str, dict], paper: dict, path: Path, reps: int, seed: int) -> Path:
    plt = _pyplot()
    first = next(iter(summaries.values()))
    cases = first["case"]
    fig, axes = plt.subplots(1, len(cases), figsize=(2.6 * len(cases), 3.8), sharey=True)
    styles = ["--", "-", ":", "-."]
    if len(summaries) > len(styles):
        raise ValueError(f"{len(summaries)} curves per panel, styles for {len(styles)}: add styles")
    for ax, case in zip(axes, cases, strict=True):
        for (label, s), ls in zip(summaries.items(), styles, strict=False):  # more styles than curves (checked above)
            k = list(s["case"]).index(case)
            ax.plot(s["curve"]["t_s"], s["curve"]["mean"][k], ls, label=label)
        if case in paper:
            ax.plot(first["t_s"], paper[case], "ks", ms=4, label="paper")
        ax.set_title(str(case), fontsize=9)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("targets found")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8)
    fig.suptitle(
        f"Targets found around a stationary nest: mean of {reps} runs per curve (seed {seed}) "
        "against the paper's table",
        fontsize=10,
    )
    return _save(plt, fig, path, rect=(0, 0.13, 1, 1))


def plot_moving(moving: dict, path: Path, reps: int) -> Path:
    plt = _pyplot()
    plain = moving["plain"]["final"]
    cases = list(plain)
    labels = [f"{r['group']}: {moving_label(label, r)}" for label, r in moving.items() if label != "plain"]
    diffs = np.array([[r["final"][c] - plain[c] for c in cases] for label, r in moving.items() if label != "plain"])
    fig, ax = plt.subplots(figsize=(9, 0.3 * len(labels) + 1.8))
    im = ax.imshow(diffs, aspect="auto", cmap="RdBu", vmin=-np.abs(diffs).max(), vmax=np.abs(diffs).max())
    ax.set_xticks(range(len(cases)), cases, fontsize=8, rotation=30, ha="right")
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    for i in range(diffs.shape[0]):
        for j in range(diffs.shape[1]):
            dark = abs(diffs[i, j]) > 0.6 * np.abs(diffs).max()  # white on the darkest cells, to stay legible
            ax.text(
                j, i, f"{diffs[i, j]:+.1f}", ha="center", va="center", fontsize=6, color="white" if dark else "black"
            )
    fig.colorbar(im, ax=ax, label="targets found at the end minus plain")
    ax.set_title(f"Moving-nest search: change of targets found by the last time ({reps} runs per cell)", fontsize=10)
    return _save(plt, fig, path, bbox_inches="tight")  # the colour bar's label is the widest part


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(fidelity.STUDY_FILE))
    ap.add_argument("--out", default="results/fidelity")
    ap.add_argument("--reps", type=int, default=None, help="runs per configuration of the scored experiments")
    ap.add_argument("--moving-reps", type=int, default=None)
    ap.add_argument("--skip-moving", action="store_true")
    ap.add_argument("--skip-grid", action="store_true")
    ap.add_argument(
        "--from-json",
        default=None,
        metavar="FILE",
        help="rewrite the tables and figures from a fidelity.json instead of running",
    )
    ap.add_argument("--joint", action="store_true", help="run the joint study (every table at once) instead")
    ap.add_argument(
        "--only",
        action="append",
        default=None,
        metavar="LABEL",
        help="with --joint: run only this candidate (repeatable); the tables show every finished one",
    )
    ap.add_argument(
        "--mechanism",
        action="store_true",
        help="with --joint: record moving-nest runs of the first and the best candidate and draw them",
    )
    ap.add_argument("--mechanism-reps", type=int, default=10, help="recorded runs per v_n and set-up")
    args = ap.parse_args()
    study = fidelity.load_study(args.study)
    if args.joint:
        return joint_main(study, args)
    reps = args.reps or study.reps
    moving_reps = args.moving_reps or study.moving_reps
    names = [*study.scored, *([study.moving] if study.moving else [])]
    exps = {n: experiments.load_experiment(n) for n in names}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        write_outputs(
            study,
            exps,
            out,
            data["reps"],
            data["moving_reps"],
            data["one_at_a_time"],
            data["grid"],
            data["best"],
            data["moving"],
        )
        return 0

    rows: dict = {}
    for v in study.variants:
        if all(n in v.skip for n in study.scored):
            continue
        rows[v.label] = {"group": v.group, "set": v.set, **scored_runs(study, exps, v, reps)}
        s = rows[v.label].get(study.fit, {}).get("score", {})
        print(
            f"[{time.perf_counter() - t0:6.0f} s] {v.group}: {v.label}: {study.fit} mean abs diff "
            f"{_fmt(s.get('mean_abs'))}, largest {_fmt(s.get('max_abs'))}",
            flush=True,
        )
    grid: dict = {}
    chosen = None
    if not args.skip_grid and study.grid:
        for v in fidelity.grid_variants(study):
            grid[v.label] = {"group": v.group, "set": v.set, **scored_runs(study, exps, v, reps)}
            s = grid[v.label][study.fit]["score"]
            print(
                f"[{time.perf_counter() - t0:6.0f} s] {v.label}: mean abs diff {s['mean_abs']:.2f}, "
                f"largest {s['max_abs']:.2f}",
                flush=True,
            )
        cont = [n for n in study.scored if n != study.fit][0]
        scores = {label: {n: r[n]["score"] for n in study.scored} for label, r in grid.items()}
        chosen = fidelity.best(scores, study.fit, cont, study.containment_limit)
    moving: dict = {}
    if study.moving and not args.skip_moving:
        candidates = [v for v in study.variants if study.moving not in v.skip]
        if chosen is not None:
            candidates.append(
                fidelity.for_moving(study, fidelity.Variant("best combination", chosen, grid[chosen]["set"]))
            )
        for v in candidates:
            summary = run(fidelity.variant_experiment(exps[study.moving], study.plain, v), moving_reps, study.seed)
            moving[v.label] = {"group": v.group, "set": v.set, "final": fidelity.final_counts(summary)}
            print(f"[{time.perf_counter() - t0:6.0f} s] moving: {v.label}: {moving[v.label]['final']}", flush=True)

    write_outputs(study, exps, out, reps, moving_reps, rows, grid, chosen, moving)
    print(f"best combination: {chosen}")
    print(f"finished in {time.perf_counter() - t0:.0f} s")
    return 0


_PHRASES = {
    "swarm.targets.placement": "{} targets",
    "swarm.targets.radius_exponent": "p = {}",
    "robot.motion.heading_noise_rad_per_sqrt_s": "heading noise {} rad/sqrt(s)",
    "sound_model.sigma": "sigma = {}",
}


def describe(keys: dict) -> str:
    """Keys a variant sets, in a few words for a legend or a table: every key, in words where known."""
    return ", ".join(_PHRASES.get(k, fidelity._short(k) + " = {}").format(v) for k, v in keys.items())


def write_outputs(study, exps, out: Path, reps, moving_reps, rows, grid, chosen, moving) -> None:
    paper = exps[study.fit].paper
    md = [
        f"# Fidelity study ({reps} runs per configuration, seed {study.seed}; moving nest {moving_reps} runs)",
        "",
        "## One open choice at a time",
        "",
        *one_at_a_time_table(study, rows),
        "",
    ]
    figures = [plot_one_at_a_time(study, rows, out / "fidelity-one-at-a-time.png")]
    if grid:
        md += ["## Combinations", "", *grid_table(study, grid), "", f"Best combination: {chosen}", ""]
        fig = plot_grid(study, grid, out / "fidelity-grid.png")
        figures += [fig] if fig else []
    fit_summaries = {"plain": rows["plain"][study.fit]["summary"]}
    for label, r in rows.items():
        if r["group"] == "placement":
            fit_summaries[label] = r[study.fit]["summary"]
    if chosen is not None:
        fit_summaries[f"best combination ({describe(grid[chosen]['set'])})"] = grid[chosen][study.fit]["summary"]
        cont = [n for n in study.scored if n != study.fit][0]
        md += [
            f"## {study.fit} with the best combination (ours / paper / difference)",
            "",
            *search_table(grid[chosen][study.fit]["summary"], paper),
            "",
            f"## {cont} with the best combination (difference from the paper)",
            "",
            *containment_table(grid[chosen][cont]["summary"], exps[cont].paper),
            "",
        ]
    md += [
        f"## {study.fit}, plain (ours / paper / difference)",
        "",
        *search_table(rows["plain"][study.fit]["summary"], paper),
        "",
    ]
    figures.append(plot_search_fit(fit_summaries, paper, out / "fidelity-search-fit.png", reps, study.seed))
    if moving:
        md += [
            "## Moving-nest search: targets found by the last time (change from plain)",
            "",
            *moving_table(moving),
            "",
        ]
        figures.append(plot_moving(moving, out / "fidelity-moving.png", moving_reps))
    md += [f"![{p.stem}]({p.name})" for p in figures]
    (out / "fidelity.md").write_text("\n".join(md) + "\n")
    (out / "fidelity.json").write_text(
        json.dumps(
            {
                "reps": reps,
                "moving_reps": moving_reps,
                "seed": study.seed,
                "one_at_a_time": rows,
                "grid": grid,
                "best": chosen,
                "moving": moving,
            },
            indent=1,
        )
    )
    print(f"wrote {out / 'fidelity.md'}, {out / 'fidelity.json'} and {len(figures)} figures")


# ---------------------------------------------------------------------------------------------
# The joint study: whole set-ups, every table at once.


def _runs_key(study, exps: dict, name: str, cand) -> str:
    """What a candidate runs in one experiment: its cells' configurations, without the keys that
    cannot change them (``fidelity.run_identity``)."""
    v = fidelity.for_moving(study, cand) if name == study.moving else cand
    cells = experiments.cells(fidelity.variant_experiment(exps[name], study.plain, v))
    return repr([fidelity.run_identity(c.config) for c in cells])


def joint_candidate(study, exps: dict, cand, reps: int, cache: dict) -> dict:
    """One candidate's summaries and scores on every joint table, and its verdict on the limits.

    ``cache`` maps (experiment, configurations) to a finished candidate's summary: a candidate whose
    keys do not reach an experiment (the sweep's lanes in the stationary ones) reuses those runs,
    which are the very runs it would make (same configurations, seed and repetitions).
    """
    out = {}
    for name in study.joint_scored:
        key = (name, _runs_key(study, exps, name, cand))
        if key in cache:
            summary, reused = cache[key]
        else:
            v = fidelity.for_moving(study, cand) if name == study.moving else cand
            summary, reused = run(fidelity.variant_experiment(exps[name], study.plain, v), reps, study.seed), None
            cache[key] = (summary, cand.label)
        out[name] = {
            "summary": summary,
            "score": fidelity.score(summary, exps[name].paper),
            **({"same_runs_as": reused} if reused else {}),
        }
    verdict = fidelity.verdict({n: r["score"] for n, r in out.items()}, study.limits)
    return {
        "label": cand.label,
        "group": cand.group,
        "set": cand.set,
        "reps": reps,
        "seed": study.seed,
        "results": out,
        "verdict": verdict,
    }


def _same_run(done: dict, cand, reps: int, seed: int) -> bool:
    return done.get("set") == cand.set and done.get("reps") == reps and done.get("seed") == seed


def joint_main(study, args) -> int:
    reps = args.reps or study.joint_reps
    names = list(dict.fromkeys([*study.joint_scored, study.moving] if study.moving else study.joint_scored))
    exps = {n: experiments.load_experiment(n) for n in names}
    out = Path(args.out)
    folder = out / "joint"
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    wanted = [c for c in study.joint if args.only is None or c.label in args.only]
    if args.only and len(wanted) != len(set(args.only)):
        known = [c.label for c in study.joint]
        print(f"error: --only names a candidate the study does not list (it has {known})", file=sys.stderr)
        return 2
    done: dict = {}
    cache: dict = {}
    for cand in study.joint:
        path = folder / f"{fidelity.slug(cand.label)}.json"
        if path.exists():
            old = json.loads(path.read_text())
            if _same_run(old, cand, reps, study.seed):
                done[cand.label] = old
                for name, r in old["results"].items():
                    cache.setdefault((name, _runs_key(study, exps, name, cand)), (r["summary"], cand.label))
                continue
            if cand in wanted:
                # Never replace an earlier result silently: it was made with other keys, runs or seed.
                print(
                    f"error: {path} holds {cand.label!r} with other keys, runs or seed; use another --out",
                    file=sys.stderr,
                )
                return 2
        if cand not in wanted:
            continue
        result = joint_candidate(study, exps, cand, reps, cache)
        path.write_text(json.dumps(result, indent=1))
        done[cand.label] = result
        scores = ", ".join(
            f"{n}: {r['score']['mean_abs']:.2f} / {r['score']['max_abs']:.2f}" for n, r in result["results"].items()
        )
        print(
            f"[{time.perf_counter() - t0:6.0f} s] {cand.label}: {scores}; worst/limit {result['verdict']['worst']:.2f}",
            flush=True,
        )
    ordered = {c.label: done[c.label] for c in study.joint if c.label in done}
    chosen = fidelity.best_joint({label: r["verdict"] for label, r in ordered.items()})
    mech = None
    if args.mechanism and chosen is not None:
        first = study.joint[0]
        setups = {first.label: first} | {chosen: next(c for c in study.joint if c.label == chosen)}
        mech = mechanism_runs(study, exps[study.moving], setups, args.mechanism_reps)
        (out / "joint-mechanism.json").write_text(json.dumps(mech, indent=1))
    elif (out / "joint-mechanism.json").exists():
        mech = json.loads((out / "joint-mechanism.json").read_text())
    write_joint(study, exps, out, reps, ordered, chosen, mech)
    print(f"best worst case: {chosen}")
    print(f"finished in {time.perf_counter() - t0:.0f} s")
    return 0


def mechanism_runs(study, exp, setups: dict, reps: int) -> dict:
    """Recorded moving-nest runs (one frame per second) of each set-up, per v_n cell, summarised."""
    out: dict = {}
    for label, cand in setups.items():
        e = fidelity.variant_experiment(exp, study.plain, fidelity.for_moving(study, cand))
        per_case = {}
        for cell in experiments.cells(e):
            if not cell.config.nest_moving:
                continue
            within, final, lost_at = [], [], []
            for rep in range(reps):
                rec = engine.record_run(cell.config, study.seed, cell.index, rep, every_n_steps=40)
                m = fidelity.mechanism(rec.times_s, rec.robots_xy, rec.nest_xy, cell.config.work_area_radius_m)
                within.append(m["within"])
                final += m["final_distance"].tolist()
                lost_at += m["lost_at_s"].tolist()
            # Frames are 1 s apart; the figure shows 100 s means (the count itself jumps every second).
            mean = np.mean(within, axis=0)
            bins = len(mean) // 100
            t_s = rec.times_s[: bins * 100].reshape(bins, 100).mean(axis=1)
            per_case[str(cell.labels[0])] = {
                "t_s": t_s.tolist(),
                "within": mean[: bins * 100].reshape(bins, 100).mean(axis=1).round(3).tolist(),
                "final_distance_m": np.round(final, 2).tolist(),
                "lost_at_s": lost_at,
                "runs": reps,
                "robots": cell.config.swarm.robots,
            }
        out[label] = per_case
    return {"seed": study.seed, "reps": reps, "d_c_m": float(exp.base["control"]["work_area_radius_m"]), "setups": out}


def joint_table(study, done: dict) -> list[str]:
    heads = " | ".join(f"{n}: mean / largest" for n in study.joint_scored)
    lines = [
        f"| group | candidate | {heads} | worst / limit | meets |",
        "|---|---|" + "---|" * (len(study.joint_scored) + 2),
    ]
    for label, r in done.items():
        cells = []
        for n in study.joint_scored:
            sc = r["results"][n]["score"]
            digits = 3 if n == "containment" else 2
            cells.append(f"{_fmt(sc['mean_abs'], digits)} / {_fmt(sc['max_abs'])}")
        v = r["verdict"]
        lines.append(
            f"| {r['group']} | {label} | " + " | ".join(cells) + f" | {v['worst']:.2f} | "
            f"{'yes' if v['meets'] else 'no: ' + ', '.join(n for n, x in v['ratio'].items() if x > 1)} |"
        )
    return lines


def limits_line(study) -> str:
    parts = [f"{n}: " + ", ".join(f"{k} {v:g}" for k, v in lim.items()) for n, lim in study.limits.items()]
    return "Limits (largest and mean |ours - paper| per table): " + "; ".join(parts) + "."


def plot_joint(study, done: dict, path: Path, reps: int) -> Path:
    plt = _pyplot()
    labels = list(done)
    tables = list(study.limits)
    fig, ax = plt.subplots(figsize=(9, 0.42 * len(labels) * len(tables) / 2 + 1.8))
    y = np.arange(len(labels))
    h = 0.8 / len(tables)
    for k, n in enumerate(tables):
        ax.barh(y + (k - (len(tables) - 1) / 2) * h, [done[lab]["verdict"]["ratio"][n] for lab in labels], h, label=n)
    ax.axvline(1.0, color="k", ls="--", lw=1, label="on the limit")
    ax.set_yticks(y, labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("largest (or mean) |ours - paper| divided by its limit (below 1: within)")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(
        f"Joint study: each candidate on all three tables ({reps} runs per cell, seed {study.seed})", fontsize=10
    )
    return _save(plt, fig, path)


def _mechanism_figure(mech: dict, rows: int, height: float, sharey):
    """(pyplot, figure, axes, set-ups, cases) of a mechanism figure: one column per case."""
    plt = _pyplot()
    setups = list(mech["setups"])
    cases = list(mech["setups"][setups[0]])
    fig, axes = plt.subplots(rows, len(cases), figsize=(3.2 * len(cases), height), sharey=sharey)
    return plt, fig, axes, setups, cases


def _save_mechanism_figure(
    plt, fig, legend_ax, ncol: int, title: str, fontsize: float, bottom: float, path: Path
) -> Path:
    """The legend of ``legend_ax`` below the panels, the title above them, the file written."""
    handles, labels = legend_ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8)
    fig.suptitle(title, fontsize=fontsize)
    return _save(plt, fig, path, rect=(0, bottom, 1, 1))


def plot_mechanism_within(mech: dict, path: Path) -> Path:
    plt, fig, axes, setups, cases = _mechanism_figure(mech, 1, 3.6, True)
    for ax, case in zip(np.atleast_1d(axes), cases, strict=True):
        for label, ls in zip(setups, ["-", "--"], strict=False):  # one set-up when the chosen one is the first
            c = mech["setups"][label][case]
            ax.plot(np.array(c["t_s"]), c["within"], ls, label=label)
        ax.set_title(case, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylim(0, None)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel(f"robots within d_c = {mech['d_c_m']:g} m of the nest")
    return _save_mechanism_figure(
        plt,
        fig,
        np.atleast_1d(axes)[0],
        2,
        f"Robots that keep up with the sweeping nest (100 s means over "
        f"{mech['reps']} recorded runs, seed {mech['seed']}, 10 robots)",
        10,
        0.1,
        path,
    )


def plot_mechanism_lost(mech: dict, path: Path) -> Path:
    from matplotlib.ticker import NullFormatter

    plt, fig, axes, setups, cases = _mechanism_figure(mech, 2, 6.4, "row")
    axes = np.atleast_2d(axes)
    t_max = max(max(c["t_s"]) for s in mech["setups"].values() for c in s.values())
    edges = np.linspace(0, 1000 * np.ceil(t_max / 1000), 11)
    for j, case in enumerate(cases):
        counts = []
        for label, color in zip(setups, ["tab:blue", "tab:orange"], strict=False):  # one or two set-ups
            c = mech["setups"][label][case]
            per_run = 1.0 / c["runs"]
            lost = np.array(c["lost_at_s"])
            axes[0, j].hist(
                lost, bins=edges, weights=np.full(lost.size, per_run), histtype="step", lw=1.5, color=color, label=label
            )
            counts.append(f"{lost.size * per_run:.1f}")
            d = np.sort(c["final_distance_m"])
            axes[1, j].plot(d, np.arange(1, d.size + 1) / d.size, color=color, label=label)
        axes[0, j].set_title(f"{case}: {' / '.join(counts)} lost per run", fontsize=9)
        axes[0, j].set_xlabel("last time within d_c + 4 m (s)")
        axes[1, j].axvline(mech["d_c_m"] + 4, color="k", ls=":", lw=1, label="d_c + 4 m")
        axes[1, j].set_xscale("log")
        axes[1, j].xaxis.set_minor_formatter(NullFormatter())
        axes[1, j].set_xlabel("distance from the nest at the end (m)")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("lost robots per run")
    axes[1, 0].set_ylabel("fraction of robots (cumulative)")
    return _save_mechanism_figure(
        plt,
        fig,
        axes[1, 0],
        3,
        f"When robots lose the sweeping nest for good (top: further than d_c + 4 m at the "
        f"end, by the last time they were nearer) and how far they end up (bottom); {mech['reps']} recorded "
        "runs per set-up and case",
        9,
        0.06,
        path,
    )
    return path


def write_joint(study, exps, out: Path, reps: int, done: dict, chosen, mech) -> None:
    md = [
        f"# Joint fidelity study ({reps} runs per cell, seed {study.seed})",
        "",
        limits_line(study),
        "",
        *joint_table(study, done),
        "",
    ]
    figures = [plot_joint(study, done, out / "fidelity-joint.png", reps)] if done else []
    if chosen is not None:
        first = next(iter(done))
        md += [f"Best worst case: {chosen} ({done[chosen]['verdict']['worst']:.2f} of its limit).", ""]
        # Every candidate's moving-nest table (the one the joint study is about); the others for the
        # first candidate and the best.
        for label in done:
            if study.moving in study.joint_scored and label not in (first, chosen):
                md += [
                    f"## {study.moving}, {label} (ours / paper / difference)",
                    "",
                    *search_table(done[label]["results"][study.moving]["summary"], exps[study.moving].paper),
                    "",
                ]
        for label in dict.fromkeys([first, chosen]):
            for n in study.joint_scored:
                s = done[label]["results"][n]["summary"]
                table = containment_table(s, exps[n].paper) if n == "containment" else search_table(s, exps[n].paper)
                md += [
                    f"## {n}, {label} ("
                    + ("difference from the paper" if n == "containment" else "ours / paper / difference")
                    + ")",
                    "",
                    *table,
                    "",
                ]
    if mech:
        figures += [
            plot_mechanism_within(mech, out / "fidelity-mechanism-within.png"),
            plot_mechanism_lost(mech, out / "fidelity-mechanism-lost.png"),
        ]
        md += [
            "## How the robots lose the sweeping nest",
            "",
            "| set-up | case | robots within d_c, mean over "
            "the run | lost robots per run (further than d_c + 4 m at the end) | median last time near (s) |",
            "|---|---|---|---|---|",
        ]
        for label, per_case in mech["setups"].items():
            for case, c in per_case.items():
                lost = np.array(c["lost_at_s"])
                med = f"{np.median(lost):.0f}" if lost.size else ""
                md.append(f"| {label} | {case} | {np.mean(c['within']):.2f} | {lost.size / c['runs']:.2f} | {med} |")
        md.append("")
    md += [f"![{p.stem}]({p.name})" for p in figures]
    (out / "joint.md").write_text("\n".join(md) + "\n")
    (out / "joint.json").write_text(
        json.dumps(
            {
                "reps": reps,
                "seed": study.seed,
                "limits": study.limits,
                "candidates": {
                    k: {kk: v[kk] for kk in ("group", "set", "verdict")}
                    | {"scores": {n: r["score"] for n, r in v["results"].items()}}
                    for k, v in done.items()
                },
                "best": chosen,
            },
            indent=1,
        )
    )
    print(f"wrote {out / 'joint.md'}, {out / 'joint.json'} and {len(figures)} figures")


if __name__ == "__main__":
    sys.exit(main())
