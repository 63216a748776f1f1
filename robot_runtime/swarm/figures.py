"""The figures of a study, drawn for a paper: labelled axes with units, titles, shared scales.

- ``plot_containment``: robots within d_r against d_r, one line per d_c with its 95 % band, as a
  count (left axis) and a share of the swarm (right axis), the paper's table as open markers;
- ``plot_heatmaps``: one panel per (first axis, d_r), the grid of the other two axes, one colour
  scale per d_r (0 to the robot count) shared by its row of panels, a labelled colour bar each;
  every cell shows its mean and 95 % CI half-width, the title n, and the paper's qualitative
  claims are stated under the panels;
- ``plot_search``: targets found against time, mean and shaded 95 % CI, the paper's values as
  markers where it gives them;
- ``plot_distance``: the explorers' mean distance from the nest against time with 95 % bands, the
  paper's two hardware values drawn over the windows they average;
- ``plot_generic``: any measure against one axis (x), one line per value of a second axis, error
  bars of the 95 % CI, one panel per d_r or time; ``within`` gets a share-of-the-swarm axis;

Legends sit outside the axes, so they never cover data.
- ``plot_snapshots``: one run at four times; the frame follows the work area around the nest's
  whole path and the target area, never lost robots, which are marked at the frame's edge.

Each ``*_figure`` returns the matplotlib figure (tests inspect it); each ``plot_*`` saves it with
``fmt`` (png, pdf, svg) and ``dpi`` and returns the path written. Matplotlib runs on the Agg
backend (no display needed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from robot_runtime.swarm import world

FORMATS = ("png", "pdf", "svg")
DEFAULT_DPI = 200
OUTER_MARGIN_M = 4.0  # the frame reaches d_c + 4 m around the nest: where the paper counts robots as lost


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, fmt: str, dpi: int) -> Path:
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    path = Path(path)
    # Append the format, replacing only a figure suffix: a stem such as "ss-h0.25-found" has no suffix
    # (with_suffix would cut it to "ss-h0.png", and two figures would overwrite each other).
    path = path.with_suffix(f".{fmt}") if path.suffix.lstrip(".") in FORMATS else path.with_name(f"{path.name}.{fmt}")
    # Fixed metadata: the same results give the same file (no creation date in PDF and SVG).
    meta = {
        "png": {"Software": "robot-runtime"},
        "pdf": {"Creator": "robot-runtime", "CreationDate": None},
        "svg": {"Creator": "robot-runtime", "Date": None},
    }[fmt]
    fig.savefig(path, dpi=dpi, format=fmt, metadata=meta, bbox_inches="tight")
    _pyplot().close(fig)
    return path


def label(value) -> str:
    """An axis value as text: numbers without trailing zeros, anything else as it is."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    return f"{value:g}"


def _nan(rows) -> np.ndarray:
    return np.array(rows, dtype=float) if rows is not None else np.array([])


def plot_heatmaps(summary: dict, path: Path, *, fmt: str = "png", dpi: int = DEFAULT_DPI, **options) -> Path:
    return _save(heatmap_figure(summary, **options), path, fmt, dpi)


def heatmap_figure(summary: dict, *, axis_labels: dict, robots: int, title: str = "", claims=()):
    plt = _pyplot()
    order = summary["order"]
    panel_name, row_name, col_name = order[0], order[2], order[3]
    panels, drs, rows, cols = summary[panel_name], summary["dr"], summary[row_name], summary[col_name]
    fig, axes = plt.subplots(
        len(drs),
        len(panels),
        figsize=(3.3 * len(panels) + 1.2, 3.1 * len(drs) + 0.6),
        squeeze=False,
        layout="constrained",
    )
    cmap = plt.get_cmap("viridis")
    for b, dr in enumerate(drs):
        im = None
        for a, pv in enumerate(panels):
            ax = axes[b][a]
            data = np.array([[np.nan if v is None else v for v in row] for row in summary["mean"][a][b]], float)
            im = ax.imshow(data, origin="lower", aspect="auto", cmap=cmap, vmin=0.0, vmax=float(robots))
            ax.set_xticks(range(len(cols)), [label(c) for c in cols])
            ax.set_yticks(range(len(rows)), [label(r) for r in rows])
            ax.set_xlabel(axis_labels.get(col_name, col_name))
            ax.set_ylabel(axis_labels.get(row_name, row_name) if a == 0 else "")
            ax.set_title(
                f"{axis_labels.get(panel_name, panel_name).split(' (')[0]} = {label(pv)}, d_r = {dr:g} m", fontsize=9
            )
            half = (
                np.full_like(data, np.nan)
                if "ci95" not in summary
                else np.array([[np.nan if v is None else v for v in row] for row in summary["ci95"][a][b]], float)
            )
            for i in range(data.shape[0]):
                for j in range(data.shape[1]):
                    if np.isfinite(data[i, j]):
                        shade = cmap(data[i, j] / robots)
                        light = 0.299 * shade[0] + 0.587 * shade[1] + 0.114 * shade[2] > 0.5
                        ci = f"\n±{half[i, j]:.1f}" if np.isfinite(half[i, j]) else ""
                        ax.text(
                            j,
                            i,
                            f"{data[i, j]:.1f}{ci}",
                            ha="center",
                            va="center",
                            fontsize=6,
                            linespacing=0.95,
                            color="black" if light else "white",
                        )
        bar = fig.colorbar(im, ax=list(axes[b]), shrink=0.9, pad=0.01)
        bar.set_label(f"robots within d_r = {dr:g} m\n(mean of runs, of {robots})", fontsize=8)
    n = summary.get("reps")
    how = f"each cell: mean of n = {n} runs ± 95 % CI half-width (Student's t)" if n else ""
    if title or how:
        fig.suptitle("\n".join(t for t in (title, how) if t), fontsize=10)
    if claims:
        fig.text(
            0.01,
            -0.01,
            "The paper's qualitative claims: " + " ".join(claims),
            ha="left",
            va="top",
            fontsize=8,
            wrap=True,
        )
    return fig


def plot_search(summary: dict, path: Path, *, fmt: str = "png", dpi: int = DEFAULT_DPI, **options) -> Path:
    return _save(search_figure(summary, **options), path, fmt, dpi)


def search_figure(summary: dict, *, paper: dict | None = None, targets: int | None = None, title: str = ""):
    plt = _pyplot()
    curve = summary["curve"]
    t = np.asarray(curve["t_s"], float)
    fig, ax = plt.subplots(figsize=(8.6, 4.4), layout="constrained")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, case in enumerate(summary["case"]):
        colour = colours[k % len(colours)]
        m = _nan(curve["mean"][k])
        h = np.nan_to_num(_nan(curve["ci95"][k]))
        ax.plot(t, m, color=colour, label=str(case))
        top = float(targets) if targets else np.inf  # a band never claims more targets than there are
        ax.fill_between(t, np.clip(m - h, 0, top), np.clip(m + h, 0, top), color=colour, alpha=0.2, lw=0)
        ref = (paper or {}).get(case)
        if ref:
            ax.plot(
                summary["t_s"][: len(ref)],
                ref,
                ls="none",
                marker="o",
                mfc="white",
                mec=colour,
                mew=1.5,
                label=f"{case}, paper",
                clip_on=False,
            )  # a value at the last time sits on the frame
    ax.fill_between([], [], [], color="grey", alpha=0.2, lw=0, label="95 % CI of the mean")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"targets found (of {targets})" if targets else "targets found")
    ax.set_xlim(0, t[-1] if len(t) else None)
    ax.set_ylim(0, targets * 1.04 if targets else None)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)  # beside, not over
    n = summary.get("reps")
    ax.set_title((f"{title}\n" if title else "") + (f"mean of n = {n} runs" if n else ""), fontsize=10)
    return fig


def plot_containment(summary: dict, path: Path, *, fmt: str = "png", dpi: int = DEFAULT_DPI, **options) -> Path:
    return _save(containment_figure(summary, **options), path, fmt, dpi)


def _fraction_axis(ax, robots: int, what: str) -> None:
    """A right-hand axis reading the left one's robot count as a share of a swarm of ``robots``."""
    sec = ax.secondary_yaxis("right", functions=(lambda c: c / robots, lambda f: f * robots))
    sec.set_ylabel(what)


def containment_figure(summary: dict, *, robots: int, paper: dict | None = None, title: str = ""):
    """Robots within d_r against d_r, one line per d_c (d_r >= d_c), count and share, paper as markers."""
    plt = _pyplot()
    dr = np.asarray(summary["dr"], float)
    mean, ci = _nan(summary["mean"]), np.nan_to_num(_nan(summary["ci95"]))
    ref = (paper or {}).get("mean")
    fig, ax = plt.subplots(figsize=(7.4, 4.8), layout="constrained")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, dc in enumerate(summary["dc"]):
        colour = colours[j % len(colours)]
        m, h = mean[:, j], ci[:, j]
        ax.plot(dr, m, marker="o", ms=3.5, color=colour, label=f"d_c = {dc:g} m")
        ax.fill_between(dr, m - h, m + h, color=colour, alpha=0.2, lw=0)
        if ref:
            p = np.array([np.nan if j >= len(row) or row[j] is None else row[j] for row in ref[: len(dr)]], float)
            ax.plot(dr[: len(p)], p, ls="none", marker="s", ms=6, mfc="none", mec=colour, mew=1.2)
    ax.fill_between([], [], [], color="grey", alpha=0.2, lw=0, label="95 % CI of the mean")
    if ref:
        ax.plot([], [], ls="none", marker="s", ms=6, mfc="none", mec="k", label="the paper's table")
    ax.set_xlabel("d_r: distance from the nest (m)")
    ax.set_ylabel(f"robots within d_r (of {robots})")
    ax.set_ylim(0, robots * 1.04)
    ax.set_xticks(dr, [label(float(d)) for d in dr])
    _fraction_axis(ax, robots, "share of the swarm within d_r")
    ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncol=min(4, len(summary["dc"]) + 2), fontsize=8)
    ax.set_title(
        (f"{title}\n" if title else "") + f"time average per run, mean of n = {summary.get('reps')} "
        "runs; lines start at d_r = d_c",
        fontsize=10,
    )
    return fig


def plot_distance(summary: dict, path: Path, *, fmt: str = "png", dpi: int = DEFAULT_DPI, **options) -> Path:
    return _save(distance_figure(summary, **options), path, fmt, dpi)


def distance_figure(summary: dict, *, window_s: float, paper: dict | None = None, title: str = ""):
    """Mean distance from the nest against time per case, 95 % bands; the paper's window means as bars."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 4.8), layout="constrained")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    end = 0.0
    for k, case in enumerate(summary["case"]):
        colour = colours[k % len(colours)]
        curve = summary["curve"][k]
        t, m = np.asarray(curve["t_s"], float), _nan(curve["mean"])
        h = np.nan_to_num(_nan(curve["ci95"]))
        ax.plot(t, m, color=colour, lw=1.0, label=str(case))
        ax.fill_between(t, m - h, m + h, color=colour, alpha=0.2, lw=0)
        end = max(end, float(t[-1]) if len(t) else 0.0)
        ref = (paper or {}).get(case)
        if ref:
            stop = float(t[-1]) if len(t) else window_s
            for (a, b), v in zip(((0.0, window_s), (stop - window_s, stop)), ref, strict=True):
                ax.plot([a, b], [v, v], color=colour, lw=3.0, ls=(0, (1, 1)), solid_capstyle="butt")
            ax.plot(
                [],
                [],
                color=colour,
                lw=3.0,
                ls=(0, (1, 1)),
                label=f"{case}: the paper (hardware), mean of the first / last {window_s:g} s",
            )
    ax.fill_between([], [], [], color="grey", alpha=0.2, lw=0, label="95 % CI of the mean")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("explorers' mean distance from the nest (m)")
    ax.set_xlim(0, end or None)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    fig.legend(loc="outside lower center", ncol=2, fontsize=8)
    ax.set_title(
        (f"{title}\n" if title else "") + f"one sample per control block, mean of n = {summary.get('reps')} runs",
        fontsize=10,
    )
    return fig


def _measure_label(measure: str, point_name: str, point) -> str:
    if measure == "within":
        return f"robots within d_r = {point:g} m"
    if measure == "within_fraction":
        return f"share of the swarm within d_r = {point:g} m"
    if measure == "found":
        return f"targets found by t = {point:g} s"
    return "mean distance from the nest (m)"


def plot_generic(summary: dict, path: Path, *, fmt: str = "png", dpi: int = DEFAULT_DPI, **options) -> Path:
    return _save(generic_figure(summary, **options), path, fmt, dpi)


def generic_figure(summary: dict, *, axis_labels: dict, title: str = "", robots: int | None = None):
    """Mean ± 95 % CI of the measure against the first axis; one line per value of the second.

    ``robots``: the swarm size when every cell has the same, for a share axis beside ``within``.
    """
    plt = _pyplot()
    order = summary["order"]
    point_name, names = order[0], order[1:]
    points = summary[point_name]
    xs = summary[names[0]]
    numeric = all(isinstance(x, int | float) and not isinstance(x, bool) for x in xs)
    xpos = np.asarray(xs, float) if numeric else np.arange(len(xs), dtype=float)
    series = summary[names[1]] if len(names) > 1 else [None]
    cols = min(len(points), 3)
    rows = math.ceil(len(points) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.4 * rows), squeeze=False, layout="constrained")
    for p, point in enumerate(points):
        ax = axes[p // cols][p % cols]
        mean = np.array(summary["mean"][p], dtype=float)
        ci = np.array(summary["ci95"][p], dtype=float)
        width = 0.04 * (np.ptp(xpos) / max(1, len(xpos) - 1) if len(xpos) > 1 else 1.0)
        for s, sv in enumerate(series):
            m = mean if sv is None else mean[:, s]
            h = ci if sv is None else ci[:, s]
            shift = (s - (len(series) - 1) / 2) * width if len(series) > 1 else 0.0  # bars side by side
            name = None if sv is None else f"{axis_labels.get(names[1], names[1]).split(' (')[0]} = {label(sv)}"
            ax.errorbar(xpos + shift, m, yerr=np.nan_to_num(h), marker="o", ms=4, capsize=3, lw=1.2, label=name)
        ax.set_xticks(xpos, [label(x) for x in xs], rotation=20 if len(xs) > 6 else 0)
        ax.set_xlabel(axis_labels.get(names[0], names[0]))
        ax.set_ylabel(_measure_label(summary["measure"], point_name, point))
        ax.grid(alpha=0.3)
        if summary["measure"] == "within" and robots:
            _fraction_axis(ax, robots, "share of the swarm")
        if point_name != "window":
            ax.set_title(_measure_label(summary["measure"], point_name, point), fontsize=9)
    for p in range(len(points), rows * cols):
        axes[p // cols][p % cols].set_visible(False)
    handles, labels = axes[0][0].get_legend_handles_labels()
    n = summary.get("reps")
    note = "error bars: 95 % CI of the mean" + (f" of n = {n} runs" if n else "")
    if handles:  # below the panels: a legend inside one would cover its points
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            ncol=min(4, len(handles)),
            fontsize=7,
            title=note,
            title_fontsize=7,
        )
    else:
        fig.supxlabel(note, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def snapshot_frame(
    rec: world.Recording, targets_box: tuple | None = None, margin_m: float = OUTER_MARGIN_M
) -> tuple[np.ndarray, np.ndarray]:
    """(lower-left, upper-right) of the snapshot frame: the nest's whole path widened by d_c + 4 m,
    and the targets' area; the robots never stretch it."""
    reach = rec.work_area_radius_m + margin_m
    lo = rec.nest_xy.min(axis=0) - reach
    hi = rec.nest_xy.max(axis=0) + reach
    if targets_box is not None:
        lo = np.minimum(lo, np.asarray(targets_box[0], float))
        hi = np.maximum(hi, np.asarray(targets_box[1], float))
    pad = 0.03 * (hi - lo)
    return lo - pad, hi + pad


def plot_snapshots(
    rec: world.Recording, path: Path, wall=None, *, fmt: str = "png", dpi: int = DEFAULT_DPI, **options
) -> Path:
    return _save(snapshot_figure(rec, wall, **options), path, fmt, dpi)


def snapshot_figure(rec: world.Recording, wall=None, *, title: str = "", targets_box=None):
    """Four frames of one run; ``wall`` (a ``walls.Wall``) is drawn when given."""
    plt = _pyplot()
    frames = len(rec.times_s)
    picks = np.unique(np.linspace(0, frames - 1, 4).round().astype(int))
    lo, hi = snapshot_frame(rec, targets_box)
    aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])  # height / width of the frame
    n = len(picks)
    grids = [(1, n), (n, 1)] + ([(2, 2)] if n == 4 else [])
    # The grid whose whole figure is closest to a page's 4:3 landscape, whatever the frame's shape.
    shape = min(grids, key=lambda g: abs(math.log(g[0] * aspect / g[1] / 0.75)))
    width = 10.0 if shape[0] * aspect <= shape[1] else min(10.0, 7.0 * shape[1] / (shape[0] * aspect) + 1.0)
    panel = width / shape[1] - 0.8  # less the tick labels and the y label
    size = (width, shape[0] * (panel * aspect + 0.7) + 1.1)  # plus the titles, x labels and the legend
    fig, axes = plt.subplots(*shape, figsize=size, squeeze=False, layout="constrained")
    flat = axes.ravel()
    for ax, f in zip(flat, picks, strict=False):  # the grid may hold more panels than frames: hidden below
        t = rec.times_s[f]
        if rec.targets_xy is not None:
            found = rec.target_found_time_s <= t
            ax.scatter(*rec.targets_xy[~found].T, s=6, c="tab:green", label="targets remaining")
            ax.scatter(*rec.targets_xy[found].T, s=6, c="lightgrey", label="targets found")
        trail = slice(max(0, f - 60), f + 1)
        for i in range(rec.robots_xy.shape[1]):
            ax.plot(rec.robots_xy[trail, i, 0], rec.robots_xy[trail, i, 1], lw=0.6, alpha=0.6)
        xy = rec.robots_xy[f]
        inside = np.all((xy >= lo) & (xy <= hi), axis=1)
        ax.scatter(*xy[inside].T, s=12, c="tab:blue", label="robots", zorder=3)
        outside = int((~inside).sum())
        if outside:
            edge = np.clip(xy[~inside], lo, hi)
            ax.scatter(
                *edge.T,
                s=30,
                marker="D",
                facecolors="none",
                edgecolors="tab:purple",
                zorder=3,
                label="robot outside the frame (drawn at its edge)",
                clip_on=False,
            )
        ax.plot(*rec.nest_xy[: f + 1].T, color="tab:red", lw=0.8, alpha=0.5)
        ax.scatter(*rec.nest_xy[f], s=60, c="tab:red", marker="*", label="nest (and its path)", zorder=4)
        ax.add_patch(
            plt.Circle(
                rec.nest_xy[f],
                rec.work_area_radius_m,
                fill=False,
                ls="--",
                color="tab:red",
                label=f"work area d_c = {rec.work_area_radius_m:.3g} m",
            )
        )
        if wall is not None and wall.kind == "circle":
            ax.add_patch(plt.Circle(wall.center, wall.radius_m, fill=False, color="k", lw=1.5, label="wall"))
        elif wall is not None and wall.kind == "rectangle":
            (x0, y0), (x1, y1) = wall.min_xy, wall.max_xy
            ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="k", lw=1.5, label="wall"))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"t = {t:.0f} s" + (f" ({outside} outside the frame)" if outside else ""), fontsize=9)
    for ax in flat[len(picks) :]:
        ax.set_visible(False)
    handles: dict = {}
    for ax in flat[: len(picks)]:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=min(4, len(handles)), fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
