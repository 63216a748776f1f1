"""The calibration figure (like the paper's): raw walk-ins with the fitted curve, and the noise ratio.

Left panel: every run's samples (level against distance, one colour per run), the fitted
A(d) = A0 exp(-alpha d) + Ae, and the band A(d) (1 +- 1.96 sigma) in which 95 % of single samples
should fall if the noise model holds. Right panel: each 1 m segment's std/mean ratio against its
mean level, the overall sigma, and the fitted straight line of the constancy test (a flat line
means the paper's constant-ratio noise model fits this hardware). Drawn on a bare matplotlib
Figure (the Agg renderer, no pyplot), so it works without a display.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_calibration(path, runs, fit, noise, title: str | None = None) -> Path:
    """Write the figure to ``path`` (PNG, or any format matplotlib infers from the suffix)."""
    import matplotlib
    from matplotlib.figure import Figure  # a bare Figure renders with Agg and never opens a window

    fig = Figure(figsize=(11, 4.5), constrained_layout=True)
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1]})
    colours = matplotlib.colormaps["tab10"]
    dmax = 0.0
    for i, run in enumerate(runs):
        d, y = np.asarray(run.distance_m), np.asarray(run.level)
        if d.size == 0:
            continue
        dmax = max(dmax, float(d.max()))
        step = max(1, d.size // 4000)  # keep the file small; the shape is what matters
        ax.plot(
            d[::step],
            y[::step],
            ".",
            ms=1.5,
            alpha=0.35,
            color=colours(i % 10),
            label=f"run {i + 1} ({Path(run.path).name})",
            rasterized=True,
        )
    grid = np.linspace(0.0, max(dmax, fit.distance_max_m), 300)
    curve = fit.level(grid)
    ax.plot(
        grid,
        curve,
        "k-",
        lw=2,
        label=f"fit: {fit.A0.value:.4g} exp(-{fit.alpha_per_m.value:.4g} d) + {fit.Ae.value:.4g}",
    )
    if noise is not None:
        band = 1.96 * noise.sigma
        ax.plot(grid, curve * (1 + band), "k--", lw=0.8, label=f"95 % of samples (sigma = {noise.sigma:.3g})")
        ax.plot(grid, curve * (1 - band), "k--", lw=0.8)
    ax.axhline(fit.Ae.value, color="0.4", ls=":", lw=1, label=f"ambient Ae = {fit.Ae.value:.4g}")
    ax.set_xlabel("distance to the speaker d (m)")
    ax.set_ylabel("microphone level (linear units)")
    ax.set_title(title or f"walk-in calibration, R\u00b2 = {fit.r_squared:.3f}")
    ax.legend(fontsize=7, markerscale=6, loc="upper right")
    ax.set_xlim(left=0)

    if noise is not None and noise.segments:
        lv = np.array([s.mean_level for s in noise.segments])
        ratio = np.array([s.ratio for s in noise.segments])
        run_ids = np.array([s.run for s in noise.segments])
        for i in np.unique(run_ids):
            m = run_ids == i
            bx.plot(lv[m], ratio[m], "o", ms=4, color=colours(int(i) % 10), alpha=0.8)
        bx.axhline(noise.sigma, color="k", lw=1.5, label=f"sigma = {noise.sigma:.3g}")
        if np.isfinite(noise.slope_per_level):
            xs = np.linspace(lv.min(), lv.max(), 2)
            bx.plot(
                xs,
                noise.intercept + noise.slope_per_level * xs,
                "r--",
                lw=1,
                label=f"trend ({100 * noise.relative_change:+.0f} % across levels)",
            )
        bx.set_ylim(0, max(float(ratio.max()) * 1.2, noise.sigma * 2))
        bx.legend(fontsize=7)
    bx.set_xlabel(f"segment mean level ({noise.segment_m:g} m segments)" if noise else "mean level")
    bx.set_ylabel("std about the line / mean")
    bx.set_title("relative noise per segment")

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
