"""The trial series' figure: distance from the nest against time, trials beside simulation.

One curve per condition: the trials' mean with its 95 % band (solid) and the same set-up simulated
(dashed, lighter band); the distance source of the trials is printed on the figure. Saved through
``swarm.figures``' one save routine (formats, fixed metadata).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_runtime.swarm.figures import _pyplot, _save

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def distance_figure(rows: list[dict], *, title: str, source_text: str, dc_m: float | None = None):
    """The figure from the tidy rows of ``trial_analysis.curves`` and ``sim_curves``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.8))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    for i, condition in enumerate(conditions):
        colour = COLOURS[i % len(COLOURS)]
        for source, style, alpha in (("trials", "-", 0.25), ("simulation", "--", 0.12)):
            part = [r for r in rows if r["condition"] == condition and r["source"] == source]
            if not part:
                continue
            t = np.array([r["t_s"] for r in part])
            mean = np.array([r["mean_m"] for r in part])
            ci = np.nan_to_num(np.array([r["ci95_m"] for r in part], float))
            n = part[0]["n"]
            what = f"{condition}: trials (n = {n})" if source == "trials" else f"{condition}: simulated (n = {n})"
            ax.plot(t, mean, style, color=colour, lw=1.6, label=what)
            ax.fill_between(t, mean - ci, mean + ci, color=colour, alpha=alpha, lw=0)
    if dc_m is not None:
        ax.axhline(dc_m, color="0.4", lw=0.8, ls=":", label=f"d_c = {dc_m:.2f} m")
    _finish(
        ax,
        xlabel="time since the trial's start (s)",
        ylabel="explorer's distance from the nest (m)",
        title=title,
        source_text=source_text,
        spread="bands",
        ncol=2,
    )
    return fig


def plot_distance(rows: list[dict], path: Path, *, fmt: str = "png", dpi: int = 200, **kwargs) -> Path:
    return _save(distance_figure(rows, **kwargs), path, fmt, dpi)


def segment_figure(rows: list[dict], *, title: str, source_text: str):
    """The moving-nest panel: distance by segment of the nest's journey, trials beside simulation."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.8))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    for i, condition in enumerate(conditions):
        colour = COLOURS[i % len(COLOURS)]
        for source, style, marker in (("trials", "-", "o"), ("simulation", "--", "s")):
            part = [r for r in rows if r["condition"] == condition and r["source"] == source]
            if not part:
                continue
            x = np.array([(r["segment_start_m"] + r["segment_end_m"]) / 2 for r in part])
            mean = np.array([r["mean_m"] for r in part])
            ci = np.nan_to_num(np.array([r["ci95_m"] for r in part], float))
            n = max(r["n"] for r in part)
            ax.errorbar(
                x,
                mean,
                yerr=ci,
                fmt=style,
                marker=marker,
                color=colour,
                capsize=3,
                lw=1.4,
                ms=4,
                label=f"{condition}: {'trials' if source == 'trials' else 'simulated'} (n = {n})",
            )
    _finish(
        ax,
        xlabel="segment of the nest's journey: its distance from its start (m)",
        ylabel="explorer's mean distance from the nest (m)",
        title=title,
        source_text=source_text,
        spread="error bars",
        ncol=1,
    )
    return fig


def _finish(ax, *, xlabel: str, ylabel: str, title: str, source_text: str, spread: str, ncol: int) -> None:
    """What both trial figures state the same way: axes from 0, the legend, where the distances came from."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left", ncol=ncol, framealpha=0.9)
    ax.text(
        0.99,
        0.02,
        f"distance source (trials): {source_text}\n{spread}: 95 % CI of the mean (Student's t)",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=7.5,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9},
    )
    ax.grid(alpha=0.3)


def plot_segments(rows: list[dict], path: Path, *, fmt: str = "png", dpi: int = 200, **kwargs) -> Path:
    return _save(segment_figure(rows, **kwargs), path, fmt, dpi)
