"""The heat map's qualitative claims, checked on a heat-map summary: holds or does not, with the numbers.

The paper states the shape of its M x D heat maps in words: larger M holds more robots up to
about M = 10, M = 50 is worse, larger D helps a little, and faster nests prefer a smaller M.
``check`` reads those claims off a summary from ``experiments.summarise`` (axes: nest speed, d_r,
M rows, D columns) at the paper's D (the largest in the grid, 1000 by default) and returns one
record per claim and nest speed: whether it holds and the numbers it rests on. A difference
counts only when it is larger than the two cells' 95 % half-widths together, so a claim "holds"
on the runs when the data support it and "does not" when they contradict it; where the
intervals overlap it is "not resolved".
"""

from __future__ import annotations

import numpy as np


def _verdict(diff: float, half: float) -> str:
    return "holds" if diff > half else "does not hold" if diff < -half else "not resolved"


def check(summary: dict, work_dr: float | None = None) -> list[dict]:
    """The claims at d_r = ``work_dr`` (default: the smallest d_r, the work area's edge)."""
    order = summary["order"]
    vn_name, m_name, d_name = order[0], order[2], order[3]
    speeds, drs, ms, ds = summary[vn_name], summary["dr"], list(summary[m_name]), list(summary[d_name])
    b = drs.index(work_dr) if work_dr is not None else int(np.argmin(drs))
    j = int(np.argmax(ds))
    mean = np.array(summary["mean"], float)[:, b]  # (speed, M, D)
    ci = np.array(summary["ci95"], float)[:, b]
    out = []
    best_m = []
    for a, vn in enumerate(speeds):
        col, half = mean[a, :, j], ci[a, :, j]
        upto = [i for i, m in enumerate(ms) if m <= 10]
        i1, i10 = upto[0], upto[-1]
        # Each M with the next one: the shifted copy is one shorter, so the pairs end at the last M.
        falls = [
            f"{ms[i]:g} -> {ms[k]:g}"
            for i, k in zip(upto, upto[1:], strict=False)
            if col[k] < col[i] - (half[i] + half[k])
        ]
        rise = col[i10] - col[i1]
        verdict = _verdict(rise, half[i1] + half[i10])
        if verdict == "holds" and falls:
            verdict = "does not hold"
        out.append(
            {
                "claim": "larger M holds more robots up to about 10",
                "speed": vn,
                "verdict": verdict,
                "values": {f"M = {ms[i]:g}": round(float(col[i]), 2) for i in upto},
                "falls": falls,
            }
        )
        if 50 in ms:
            i50 = ms.index(50)
            ib = int(np.argmax(col[:i50]))
            out.append(
                {
                    "claim": "M = 50 is worse",
                    "speed": vn,
                    "verdict": _verdict(col[ib] - col[i50], half[ib] + half[i50]),
                    "values": {f"best M = {ms[ib]:g}": round(float(col[ib]), 2), "M = 50": round(float(col[i50]), 2)},
                }
            )
        d_gain = mean[a, :, j] - mean[a, :, 0]
        out.append(
            {
                "claim": "larger D helps a little",
                "speed": vn,
                "verdict": _verdict(float(np.mean(d_gain)), float(np.mean(ci[a, :, j] + ci[a, :, 0]))),
                "values": {f"mean over M of D = {ds[j]:g} minus D = {ds[0]:g}": round(float(np.mean(d_gain)), 2)},
            }
        )
        best_m.append((vn, ms[int(np.argmax(col))], col))
    # Faster nests prefer smaller M: the best M (the one holding most robots) does not grow with
    # speed and is smaller at the fastest nest than at the slowest; resolved when, at the fastest
    # nest, its best M holds more robots than the slowest nest's best M by more than the intervals.
    firsts = [m for _, m, _ in best_m]
    # Each speed with the next one (the shifted copy is one shorter).
    order_ok = all(b2 <= b1 for b1, b2 in zip(firsts, firsts[1:], strict=False)) and firsts[-1] < firsts[0]
    fast = mean[-1, :, j]
    i_fast, i_slow = ms.index(firsts[-1]), ms.index(firsts[0])
    gap = float(fast[i_fast] - fast[i_slow])
    if not order_ok:
        verdict = "does not hold"
    else:
        verdict = _verdict(gap, float(ci[-1, i_fast, j] + ci[-1, i_slow, j]))
    values = {f"best M at {vn_name} = {vn:g}": m for vn, m, _ in best_m}
    values[f"at {vn_name} = {speeds[-1]:g}: M = {firsts[-1]:g} minus M = {firsts[0]:g}"] = round(gap, 2)
    out.append({"claim": "faster nests prefer smaller M", "speed": None, "verdict": verdict, "values": values})
    return out


def markdown(claims: list[dict], dr: float, d: float) -> list[str]:
    """The claims as a table for a report."""
    lines = [
        f"The paper's qualitative claims, checked on these runs (d_r = {dr:g} m, D = {d:g}; a difference "
        "counts when it exceeds the two cells' 95 % half-widths together):",
        "",
        "| claim | nest speed | verdict | numbers |",
        "|---|---|---|---|",
    ]
    for c in claims:
        nums = ", ".join(f"{k}: {v:g}" for k, v in c["values"].items())
        if c.get("falls"):
            nums += "; falls: " + ", ".join(c["falls"])
        speed = "all" if c["speed"] is None else f"{c['speed']:g}"
        lines.append(f"| {c['claim']} | {speed} | {c['verdict']} | {nums} |")
    return lines
