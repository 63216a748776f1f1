"""Writing an experiment's report: the JSON statistics with their provenance, markdown, figures.

``write_report`` takes the summary from ``experiments.summarise`` (already keyed by row and
column values) and writes, in this order, ``NAME.json`` (statistics, the paper's values,
``provenance``), then the figures (``figures``: each report's main figure, NAME-within for
containment, NAME-heatmaps, NAME-found for search, NAME-distance for distance, NAME-MEASURE for
generic; then the snapshots) and ``NAME.md`` (the tables, beside the paper's values where it has them). The tidy
tables (``results``) are written before any of this by the caller, so a report that fails never
loses a simulation; a figure that fails is reported after the rest is written.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from robot_runtime.core import provenance as prov
from robot_runtime.core.errors import RobotRuntimeError
from robot_runtime.swarm import claims, figures, world
from robot_runtime.swarm.figures import label


def _f(v, digits=2) -> str:
    return "" if v is None else f"{v:.{digits}f}"


def _pm(m, h) -> str:
    return "" if m is None else f"{m:.2f} ± {h:.2f}" if h is not None else f"{m:.2f}"


def containment_markdown(summary: dict, paper: dict) -> list[str]:
    dc, dr, mean, ci = summary["dc"], summary["dr"], summary["mean"], summary["ci95"]
    ref = paper.get("mean")
    lines = [
        "Robots within d_r of the nest (time average per run, mean ± 95 % CI over runs); "
        "each cell: ours / paper / difference.",
        "",
        "| d_r \\ d_c | " + " | ".join(f"{c:g}" for c in dc) + " |",
        "|---|" + "---|" * len(dc),
    ]
    worst = 0.0
    for i, r in enumerate(dr):
        cells = []
        for j in range(len(dc)):
            m, h = mean[i][j], ci[i][j]
            p = ref[i][j] if ref and i < len(ref) and j < len(ref[i]) else None
            if m is None:
                cells.append("")
            elif p is None:
                cells.append(_pm(m, h))
            else:
                worst = max(worst, abs(m - p))
                cells.append(f"{_pm(m, h)} / {p:.1f} / {m - p:+.2f}")
        lines.append(f"| {r:g} | " + " | ".join(cells) + " |")
    if ref:
        lines += ["", f"Largest difference from the paper: {worst:.2f} robots."]
    summary["max_abs_difference_from_paper"] = round(worst, 4) if ref else None
    return lines


def heatmap_markdown(summary: dict) -> list[str]:
    order = summary["order"]
    vn_name, row_name, col_name = order[0], order[2], order[3]
    lines = ["Robots within d_r of the nest (time average per run, mean ± 95 % CI over runs).", ""]
    for a, vn in enumerate(summary[vn_name]):
        for b, dr in enumerate(summary["dr"]):
            lines += [
                f"**{vn_name} = {label(vn)}, d_r = {dr:g} m** (rows {row_name}, columns {col_name})",
                "",
                f"| {row_name} \\ {col_name} | " + " | ".join(label(c) for c in summary[col_name]) + " |",
                "|---|" + "---|" * len(summary[col_name]),
            ]
            for i, m in enumerate(summary[row_name]):
                cells = [
                    _pm(summary["mean"][a][b][i][j], summary["ci95"][a][b][i][j]) for j in range(len(summary[col_name]))
                ]
                lines.append(f"| {label(m)} | " + " | ".join(cells) + " |")
            lines.append("")
    return lines + heatmap_claims_markdown(summary)


def heatmap_claims_markdown(summary: dict) -> list[str]:
    """The paper's qualitative claims about the heat maps, checked (``claims``) and kept in the JSON."""
    dr, d = min(summary["dr"]), max(summary[summary["order"][3]])
    found = claims.check(summary, dr)
    summary["claims"] = {"d_r_m": dr, "D": d, "checks": found}
    return ["## The paper's claims", "", *claims.markdown(found, dr, d), ""]


def generic_markdown(summary: dict) -> list[str]:
    """One table per d_r (or time): rows the first axis, columns the second (or one column)."""
    order = summary["order"]
    point_name, names = order[0], order[1:]
    rows = summary[names[0]]
    cols = summary[names[1]] if len(names) > 1 else [None]
    what = {
        "within": "Robots within d_r of the nest (time average per run)",
        "within_fraction": "Share of the swarm within d_r of the nest (time average per run, 0 to 1)",
        "found": "Targets found",
        "mean_distance": "Mean distance of the robots from the nest (m)",
    }
    lines = [f"{what[summary['measure']]}, mean ± 95 % CI over runs.", ""]
    for p, point in enumerate(summary[point_name]):
        if point_name == "dr":
            lines += [f"**d_r = {point:g} m**", ""]
        elif point_name == "t_s":
            lines += [f"**t = {point:g} s**", ""]
        head = (
            f"| {names[0]} \\ {names[1]} | " + " | ".join(label(c) for c in cols)
            if len(names) > 1
            else f"| {names[0]} | {summary['measure']}"
        )
        lines += [head + " |", "|---|" + "---|" * len(cols)]
        for i, r in enumerate(rows):
            if len(names) > 1:
                cells = [_pm(summary["mean"][p][i][j], summary["ci95"][p][i][j]) for j in range(len(cols))]
            else:
                cells = [_pm(summary["mean"][p][i], summary["ci95"][p][i])]
            lines.append(f"| {label(r)} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def search_markdown(summary: dict, paper: dict) -> list[str]:
    times = summary["t_s"]
    lines = [
        "Targets found (mean ± 95 % CI over runs).",
        "",
        "| case | " + " | ".join(f"t = {t:g} s" for t in times) + " |",
        "|---|" + "---|" * len(times),
    ]
    diffs = {}
    for k, case in enumerate(summary["case"]):
        row = [_pm(m, h) for m, h in zip(summary["mean"][k], summary["ci95"][k], strict=True)]
        lines.append(f"| {label(case)} | " + " | ".join(row) + " |")
        if case in paper:
            ref = paper[case]
            lines.append(f"| {case} (paper) | " + " | ".join(_f(v, 1) for v in ref) + " |")
            d = [m - p for m, p in zip(summary["mean"][k], ref, strict=True)]
            lines.append(f"| {case} (difference) | " + " | ".join(f"{v:+.2f}" for v in d) + " |")
            diffs[case] = [round(v, 4) for v in d]
    summary["difference_from_paper"] = diffs or None
    cells = [abs(v) for row in diffs.values() for v in row]
    summary["max_abs_difference_from_paper"] = round(max(cells), 4) if cells else None
    if cells:
        lines += [
            "",
            f"Largest difference from the paper: {max(cells):.2f} targets; mean absolute difference "
            f"{sum(cells) / len(cells):.2f} over {len(cells)} cells.",
        ]
    return lines


def distance_markdown(summary: dict, paper: dict) -> list[str]:
    lines = [
        "Mean distance of the explorers from the nest (m, mean ± 95 % CI over runs).",
        "",
        "| case | " + " | ".join(summary["window"]) + " |",
        "|---|" + "---|" * len(summary["window"]),
    ]
    for k, case in enumerate(summary["case"]):
        lines.append(
            f"| {case} | "
            + " | ".join(_pm(m, h) for m, h in zip(summary["mean"][k], summary["ci95"][k], strict=True))
            + " |"
        )
        if case in paper:
            lines.append(f"| {case} (paper, hardware) | " + " | ".join(_f(v, 1) for v in paper[case]) + " |")
    return lines


class ReportError(RobotRuntimeError):
    """A figure or the markdown could not be drawn; the results themselves are already written."""


def write_report(
    exp,
    summary: dict,
    out_dir: Path,
    *,
    recording: world.Recording | None = None,
    wall=None,
    provenance: dict | None = None,
    timing_s: float | None = None,
    tables: Sequence[Path] = (),
    fmt: str = "png",
    dpi: int = figures.DEFAULT_DPI,
    robots: int = 10,
    targets: int = 0,
    snapshot_title: str = "",
    targets_box=None,
    same_size: bool = True,
) -> list[Path]:
    """Write NAME.json, the figures and NAME.md into ``out_dir``; return the paths written.

    Raises ``ReportError`` after writing everything else if a figure fails.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kind = exp.report
    if exp.notes:
        summary["notes"] = list(exp.notes)
    body = {
        "containment": lambda: containment_markdown(summary, exp.paper),
        "heatmap": lambda: heatmap_markdown(summary),
        "search": lambda: search_markdown(summary, exp.paper),
        "distance": lambda: distance_markdown(summary, exp.paper),
        "generic": lambda: generic_markdown(summary),
    }[kind]()
    if timing_s is not None:
        summary["wall_time_s"] = round(timing_s, 3)
    if exp.paper:
        summary["paper"] = exp.paper
    summary["tables"] = [p.name for p in tables]
    json_path = prov.write_json(out_dir / f"{exp.name}.json", summary, provenance)

    axis_labels = {a.name: a.figure_label for a in exp.axes}
    title = f"{exp.name}: {exp.title}" if exp.title else exp.name
    drawn, failed = [], []
    plots = []
    if kind == "containment":
        plots.append(
            (
                "containment curves",
                lambda: figures.plot_containment(
                    summary,
                    out_dir / f"{exp.name}-within",
                    robots=robots,
                    paper=exp.paper,
                    title=title,
                    fmt=fmt,
                    dpi=dpi,
                ),
            )
        )
    if kind == "distance":
        plots.append(
            (
                "distance curves",
                lambda: figures.plot_distance(
                    summary,
                    out_dir / f"{exp.name}-distance",
                    window_s=exp.window_s,
                    paper=exp.paper,
                    title=title,
                    fmt=fmt,
                    dpi=dpi,
                ),
            )
        )
    if kind == "heatmap":
        plots.append(
            (
                "heat maps",
                lambda: figures.plot_heatmaps(
                    summary,
                    out_dir / f"{exp.name}-heatmaps",
                    axis_labels=axis_labels,
                    robots=robots,
                    title=title,
                    claims=list((exp.paper or {}).get("claims") or ()),
                    fmt=fmt,
                    dpi=dpi,
                ),
            )
        )
    if kind == "search":
        plots.append(
            (
                "search curves",
                lambda: figures.plot_search(
                    summary,
                    out_dir / f"{exp.name}-found",
                    paper=exp.paper,
                    targets=targets,
                    title=title,
                    fmt=fmt,
                    dpi=dpi,
                ),
            )
        )
    if kind == "generic":
        plots.append(
            (
                "generic plot",
                lambda: figures.plot_generic(
                    summary,
                    out_dir / f"{exp.name}-{summary['measure']}",
                    axis_labels=axis_labels,
                    title=title,
                    robots=robots if same_size else None,
                    fmt=fmt,
                    dpi=dpi,
                ),
            )
        )
    if recording is not None:
        plots.append(
            (
                "snapshots",
                lambda: figures.plot_snapshots(
                    recording,
                    out_dir / f"{exp.name}-snapshots",
                    wall,
                    title=snapshot_title or title,
                    targets_box=targets_box,
                    fmt=fmt,
                    dpi=dpi,
                ),
            )
        )
    for what, draw in plots:
        try:
            drawn.append(draw())
        except Exception as err:  # a figure must not cost the tables, the JSON or the other figures
            failed.append(f"{what}: {type(err).__name__}: {err}")
    notes = [line for note in exp.notes for line in (f"> {note}", "")]  # e.g. the inference the settings rest on
    md = [f"# {exp.name}: {exp.title}", "", f"{summary['reps']} runs per configuration.", "", *notes, *body, ""]
    md += [f"![{p.stem}]({p.name})" if p.suffix != ".pdf" else f"[{p.name}]({p.name})" for p in drawn]
    if tables:
        md += [
            "",
            "Tables (one row per configuration x run x measure, and per configuration x measure): "
            + ", ".join(f"[{p.name}]({p.name})" for p in tables if p.suffix == ".csv"),
        ]
    md_path = out_dir / f"{exp.name}.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    if failed:
        raise ReportError(f"{exp.name}: {'; '.join(failed)} (the results are written: {json_path})")
    return [json_path, md_path, *drawn]
