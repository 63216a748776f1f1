"""Run the fidelity study of docs/fidelity.md and write its tables and figures.

The study file (default ``configs/experiments/fidelity/study.yaml``, read by
``robot_runtime.swarm.fidelity``) lists the open modelling choices one at a time, a grid of
combinations and the moving-nest sensitivity. This script runs every sweep with the compiled
kernel and writes ``fidelity.json`` (every table and score), ``fidelity.md`` (the tables) and
``fidelity-*.png`` into ``--out``. On a 2-core machine the whole study takes about 25 minutes.

Run from the repository root: ``python scripts/fidelity_study.py [--out results/fidelity]
[--reps N] [--moving-reps N] [--skip-moving] [--skip-grid]``.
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

from robot_runtime.swarm import distributed, experiments, fidelity  # noqa: E402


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
    lines = [f"| choice | variant | {fit}: mean abs diff | largest | {cont}: mean abs diff | largest | "
             "Unbounded at 1000 s | d_c = 10 at 200 s |", "|---|---|---|---|---|---|---|---|"]
    for label, r in rows.items():
        if fit not in r:
            continue
        s = r[fit]["summary"]
        cases = list(s["case"])
        unb = s["mean"][cases.index("Unbounded")][-1] if "Unbounded" in cases else None
        dc10 = s["mean"][cases.index("d_c = 10")][0] if "d_c = 10" in cases else None
        c = r.get(cont, {}).get("score", {})
        lines.append(f"| {r['group']} | {label} | {_fmt(r[fit]['score']['mean_abs'])} | "
                     f"{_fmt(r[fit]['score']['max_abs'])} | {_fmt(c.get('mean_abs'), 3)} | {_fmt(c.get('max_abs'))} | "
                     f"{_fmt(unb, 1)} | {_fmt(dc10, 1)} |")
    return lines


def search_table(summary: dict, paper: dict) -> list[str]:
    times = summary["t_s"]
    lines = ["| case | " + " | ".join(f"{t:g} s" for t in times) + " |", "|---|" + "---|" * len(times)]
    for case, row in zip(summary["case"], summary["mean"]):
        ref = paper.get(case)
        cells = [f"{m:.1f}" + ("" if ref is None else f" / {p:.1f} / {m - p:+.1f}") for m, p in
                 zip(row, ref or row)]
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return lines


def containment_table(summary: dict, paper: dict) -> list[str]:
    diff = fidelity.differences(summary, paper)
    lines = ["| d_r \\ d_c | " + " | ".join(f"{c:g}" for c in summary["dc"]) + " |",
             "|---|" + "---|" * len(summary["dc"])]
    for i, dr in enumerate(summary["dr"]):
        cells = ["" if summary["mean"][i][j] is None else f"{summary['mean'][i][j]:.2f} ({diff[i, j]:+.2f})"
                 for j in range(len(summary["dc"]))]
        lines.append(f"| {dr:g} | " + " | ".join(cells) + " |")
    return lines


def grid_table(study, grid: dict) -> list[str]:
    keys = list(study.grid)
    cont = [n for n in study.scored if n != study.fit][0]
    lines = ["| " + " | ".join(fidelity._short(k) for k in keys) + f" | {study.fit}: mean abs diff | largest | "
             f"{cont}: mean abs diff | largest |", "|---" * (len(keys) + 4) + "|"]
    for r in grid.values():
        vals = [str(r["set"][k]) for k in keys]
        f, c = r[study.fit]["score"], r[cont]["score"]
        lines.append("| " + " | ".join(vals) + f" | {_fmt(f['mean_abs'])} | {_fmt(f['max_abs'])} | "
                     f"{_fmt(c['mean_abs'], 3)} | {_fmt(c['max_abs'])} |")
    return lines


def moving_table(moving: dict) -> list[str]:
    if not moving:
        return []
    plain = moving["plain"]["final"]
    cases = list(plain)
    lines = ["| choice | variant | " + " | ".join(cases) + " |", "|---|---|" + "---|" * len(cases)]
    for label, r in moving.items():
        cells = [f"{r['final'][c]:.1f}" + ("" if label == "plain" else f" ({r['final'][c] - plain[c]:+.1f})")
                 for c in cases]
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
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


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
        axes[1].plot(xs, next(iter(cont_curves.values())), "o-", color="k",
                     label=f"every {fidelity._short(keys[1])} (no effect here)")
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
    fig.suptitle(f"Combinations with {', '.join(f'{fidelity._short(k)} = {v}' for k, v in study.grid_fixed.items())}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_search_fit(summaries: dict[str, dict], paper: dict, path: Path, reps: int, seed: int) -> Path:
    plt = _pyplot()
    first = next(iter(summaries.values()))
    cases = first["case"]
    fig, axes = plt.subplots(1, len(cases), figsize=(2.6 * len(cases), 3.8), sharey=True)
    styles = ["--", "-", ":", "-."]
    if len(summaries) > len(styles):
        raise ValueError(f"{len(summaries)} curves per panel, styles for {len(styles)}: add styles")
    for ax, case in zip(axes, cases):
        for (label, s), ls in zip(summaries.items(), styles):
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
    fig.suptitle(f"Targets found around a stationary nest: mean of {reps} runs per curve (seed {seed}) "
                 "against the paper's table", fontsize=10)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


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
            ax.text(j, i, f"{diffs[i, j]:+.1f}", ha="center", va="center", fontsize=6,
                    color="white" if dark else "black")
    fig.colorbar(im, ax=ax, label="targets found at the end minus plain")
    ax.set_title(f"Moving-nest search: change of targets found by the last time ({reps} runs per cell)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")  # the colour bar's label is the widest part
    plt.close(fig)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(fidelity.STUDY_FILE))
    ap.add_argument("--out", default="results/fidelity")
    ap.add_argument("--reps", type=int, default=None, help="runs per configuration of the scored experiments")
    ap.add_argument("--moving-reps", type=int, default=None)
    ap.add_argument("--skip-moving", action="store_true")
    ap.add_argument("--skip-grid", action="store_true")
    ap.add_argument("--from-json", default=None, metavar="FILE",
                    help="rewrite the tables and figures from a fidelity.json instead of running")
    args = ap.parse_args()
    study = fidelity.load_study(args.study)
    reps = args.reps or study.reps
    moving_reps = args.moving_reps or study.moving_reps
    names = [*study.scored, *([study.moving] if study.moving else [])]
    exps = {n: experiments.load_experiment(n) for n in names}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        write_outputs(study, exps, out, data["reps"], data["moving_reps"], data["one_at_a_time"], data["grid"],
                      data["best"], data["moving"])
        return 0

    rows: dict = {}
    for v in study.variants:
        if all(n in v.skip for n in study.scored):
            continue
        rows[v.label] = {"group": v.group, "set": v.set, **scored_runs(study, exps, v, reps)}
        s = rows[v.label].get(study.fit, {}).get("score", {})
        print(f"[{time.perf_counter() - t0:6.0f} s] {v.group}: {v.label}: {study.fit} mean abs diff "
              f"{_fmt(s.get('mean_abs'))}, largest {_fmt(s.get('max_abs'))}", flush=True)
    grid: dict = {}
    chosen = None
    if not args.skip_grid and study.grid:
        for v in fidelity.grid_variants(study):
            grid[v.label] = {"group": v.group, "set": v.set, **scored_runs(study, exps, v, reps)}
            s = grid[v.label][study.fit]["score"]
            print(f"[{time.perf_counter() - t0:6.0f} s] {v.label}: mean abs diff {s['mean_abs']:.2f}, "
                  f"largest {s['max_abs']:.2f}", flush=True)
        cont = [n for n in study.scored if n != study.fit][0]
        scores = {label: {n: r[n]["score"] for n in study.scored} for label, r in grid.items()}
        chosen = fidelity.best(scores, study.fit, cont, study.containment_limit)
    moving: dict = {}
    if study.moving and not args.skip_moving:
        candidates = [v for v in study.variants if study.moving not in v.skip]
        if chosen is not None:
            candidates.append(fidelity.for_moving(study, fidelity.Variant("best combination", chosen,
                                                                          grid[chosen]["set"])))
        for v in candidates:
            summary = run(fidelity.variant_experiment(exps[study.moving], study.plain, v), moving_reps, study.seed)
            moving[v.label] = {"group": v.group, "set": v.set, "final": fidelity.final_counts(summary)}
            print(f"[{time.perf_counter() - t0:6.0f} s] moving: {v.label}: {moving[v.label]['final']}", flush=True)

    write_outputs(study, exps, out, reps, moving_reps, rows, grid, chosen, moving)
    print(f"best combination: {chosen}")
    print(f"finished in {time.perf_counter() - t0:.0f} s")
    return 0


_PHRASES = {"swarm.targets.placement": "{} targets", "swarm.targets.radius_exponent": "p = {}",
            "robot.motion.heading_noise_rad_per_sqrt_s": "heading noise {} rad/sqrt(s)",
            "sound_model.sigma": "sigma = {}"}


def describe(keys: dict) -> str:
    """Keys a variant sets, in a few words for a legend or a table: every key, in words where known."""
    return ", ".join(_PHRASES.get(k, fidelity._short(k) + " = {}").format(v) for k, v in keys.items())


def write_outputs(study, exps, out: Path, reps, moving_reps, rows, grid, chosen, moving) -> None:
    paper = exps[study.fit].paper
    md = [f"# Fidelity study ({reps} runs per configuration, seed {study.seed}; moving nest {moving_reps} runs)", "",
          "## One open choice at a time", "", *one_at_a_time_table(study, rows), ""]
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
        fit_summaries[f"best combination ({describe(grid[chosen]['set'])})"] = \
            grid[chosen][study.fit]["summary"]
        cont = [n for n in study.scored if n != study.fit][0]
        md += [f"## {study.fit} with the best combination (ours / paper / difference)", "",
               *search_table(grid[chosen][study.fit]["summary"], paper), "",
               f"## {cont} with the best combination (difference from the paper)", "",
               *containment_table(grid[chosen][cont]["summary"], exps[cont].paper), ""]
    md += [f"## {study.fit}, plain (ours / paper / difference)", "",
           *search_table(rows["plain"][study.fit]["summary"], paper), ""]
    figures.append(plot_search_fit(fit_summaries, paper, out / "fidelity-search-fit.png", reps, study.seed))
    if moving:
        md += ["## Moving-nest search: targets found by the last time (change from plain)", "",
               *moving_table(moving), ""]
        figures.append(plot_moving(moving, out / "fidelity-moving.png", moving_reps))
    md += [f"![{p.stem}]({p.name})" for p in figures]
    (out / "fidelity.md").write_text("\n".join(md) + "\n")
    (out / "fidelity.json").write_text(json.dumps({"reps": reps, "moving_reps": moving_reps, "seed": study.seed,
                                                   "one_at_a_time": rows, "grid": grid, "best": chosen,
                                                   "moving": moving}, indent=1))
    print(f"wrote {out / 'fidelity.md'}, {out / 'fidelity.json'} and {len(figures)} figures")


if __name__ == "__main__":
    sys.exit(main())
