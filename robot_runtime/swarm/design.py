"""``design``: find d_c, M and D that keep a wanted share of the swarm within d_w, by simulation.

``recommend_study`` returns the search as plain data (the goal, the set-up it assumed, every
candidate that met it, the paper's rule d_c = d_w - 4 beside it), which ``design --out`` writes as
JSON with its provenance; ``format_recommendation`` turns it into the lines the command prints.

The robot is the paper's unless a ``base`` is given: the raw sections of a runtime or swarm
configuration (``design --config FILE --set ...``), so the sound model, speed, turn mode, motion
noise, robot count and walls are the user's; the search sets only d_c, M, D, the statistic's d_w,
the run length and, for a moving nest, its straight-line motion.
"""

from __future__ import annotations

import copy
from pathlib import Path

from robot_runtime.app import config as runtime_config
from robot_runtime.swarm import config as swarm_config
from robot_runtime.swarm.experiments import mean_ci

#: The M and D values ``recommend`` tries, for a stationary (False) and a moving (True) nest.
DESIGN_GRID = {False: ((4.0, 6.0, 10.0), (100.0, 1000.0)), True: ((2.0, 4.0, 6.0, 10.0), (100.0, 1000.0))}
#: The (M, D) candidates ``recommend`` evaluates together, for a stationary and a moving nest.
DESIGN_CANDIDATES = {
    moving: [(m, d) for m in grid_m for d in grid_d] for moving, (grid_m, grid_d) in DESIGN_GRID.items()
}


def design_config(
    dw: float,
    vn: float,
    duration_s: float,
    dc: float,
    m: float,
    d: float,
    *,
    base: dict | None = None,
    source: str = "design",
    base_dir: Path | None = None,
) -> swarm_config.SwarmConfig:
    """One candidate of ``recommend``: d_c, M and D, the statistic at d_w, a stationary or moving nest.

    ``base``: the user's configuration sections (raw data), which every candidate starts from.
    """
    moving = vn > 0
    data = copy.deepcopy(base or {})
    data.pop("backends", None)  # a runtime file's devices mean nothing to the swarm
    if isinstance(data.get("control"), dict):
        data["control"].pop("threshold_level", None)  # the search chooses d_c (A_th follows from it)
    if isinstance(data.get("run"), dict):
        data["run"].pop("duration_s", None)  # the search's run length, not the robot's
    sets: dict[str, object] = {
        "swarm.distances_m": [dw],
        "swarm.duration_s": None if moving else duration_s,
        "control.work_area_radius_m": dc,
        "control.multiplier_M": m,
        "control.divisor_D": d,
    }
    if moving:
        sets |= {"nest.motion": "line", "nest.speed_fraction": vn, "nest.line_length_m": 100.0}
    for key, value in sets.items():
        runtime_config.set_dotted(data, key, value)
    return swarm_config.load_config(data, source=source, base_dir=base_dir)


def setup(cfg: swarm_config.SwarmConfig, source: str | None) -> dict:
    """The set-up a search assumed (``design.json``'s ``setup``, the command's first lines)."""
    from robot_runtime.core import provenance
    from robot_runtime.core.schema import to_dict

    motion = cfg.robot.motion
    return {
        "config": provenance.portable_source(source) if source else "(the paper's robot: built-in defaults)",
        "robots": cfg.swarm.robots,
        "speed_m_s": cfg.robot.speed_m_s,
        "turn_mode": cfg.control.turn_mode,
        "sound_model": to_dict(cfg.sound_model),
        "motion": to_dict(motion),
        "walls": cfg.world.walls.kind,
        "rate_hz": cfg.control.rate_hz,
    }


def goal(dw: float, vn: float, *, reps: int, seed: int, duration_s: float, fraction: float) -> dict:
    """What the search is for (``design.json``'s ``goal``, and what a resumed search must share)."""
    return {
        "dw_m": dw,
        "vn": vn,
        "fraction": fraction,
        "reps": reps,
        "seed": seed,
        "duration_s": None if vn > 0 else duration_s,
    }


def recommend_study(
    dw: float,
    vn: float = 0.0,
    *,
    reps: int = 10,
    seed: int = 1,
    duration_s: float = 1500.0,
    fraction: float = 0.95,
    workers: int = 0,
    scheduler: str | None = None,
    chunk_reps: int = 30,
    store=None,
    progress=None,
    base: dict | None = None,
    source: str | None = None,
    base_dir: Path | None = None,
) -> dict:
    """Find d_c, M and D keeping ``fraction`` of the robots within ``dw`` (time average), by simulation.

    For each (M, D) candidate, d_c is scanned down from d_w - 0.5 m in 0.5 m steps and the first
    (largest) d_c whose fraction within d_w reaches the goal with 95 % confidence (the lower end of
    the interval) is kept; the recommendation is the largest such d_c over all (M, D). The paper's
    rule d_c = d_w - 4 is simulated beside it. With ``store`` (a ``checkpoint.ChunkStore``) every
    finished chunk is kept, and a resumed search reads the chunks it had finished.
    """
    from robot_runtime.swarm import distributed

    moving = vn > 0

    def config(dc: float, m: float, d: float) -> swarm_config.SwarmConfig:
        return design_config(dw, vn, duration_s, dc, m, d, base=base, source=source or "design", base_dir=base_dir)

    def evaluate(runner, candidates) -> list[tuple[float, ...]]:
        cfgs = [config(*c) for c in candidates]
        results = distributed.run_sweep(
            cfgs, seed, reps, runner=runner, chunk_reps=chunk_reps, store=store, progress=progress
        )
        return [
            tuple(float(v) for v in mean_ci(r.within[:, 0] / c.swarm.robots))
            for r, c in zip(results, cfgs, strict=True)
        ]

    paper_m = 6.0 if moving else 10.0
    rule_dc = dw - 4.0
    grid_m, grid_d = DESIGN_GRID[moving]
    found = []
    # Scan d_c downwards, all (M, D) still without a passing d_c evaluated together (one sweep).
    searching = list(DESIGN_CANDIDATES[moving])
    with distributed.Runner(workers, scheduler) as runner:
        dc = dw - 0.5
        while searching and dc >= 0.5:
            scores = evaluate(runner, [(dc, m, d) for m, d in searching])
            for (m, d), (mean, half) in zip(list(searching), scores, strict=True):
                if mean - half >= fraction:  # the goal is met with 95 % confidence
                    found.append({"dc_m": dc, "M": m, "D": d, "fraction_within": mean, "ci95": half})
                    searching.remove((m, d))
            dc -= 0.5
        rule = evaluate(runner, [(rule_dc, paper_m, 1000.0)])[0] if rule_dc > 0 else None
    found.sort(key=lambda f: (-f["dc_m"], -f["fraction_within"]))
    out = {
        "goal": goal(dw, vn, reps=reps, seed=seed, duration_s=duration_s, fraction=fraction),
        "setup": setup(config(dw - 0.5, paper_m, 1000.0), source),
        "grid": {"M": list(grid_m), "D": list(grid_d), "dc_step_m": 0.5},
        "recommended": found[0] if found else None,
        "candidates": found,
        "paper_rule": None,
    }
    if rule is not None:
        out["paper_rule"] = {
            "dc_m": rule_dc,
            "M": paper_m,
            "D": 1000.0,
            "fraction_within": rule[0],
            "ci95": rule[1],
            "meets_goal": rule[0] - rule[1] >= fraction,
        }
    return out


def format_recommendation(study: dict) -> list[str]:
    goal = study["goal"]
    dw, vn, fraction = goal["dw_m"], goal["vn"], goal["fraction"]
    nest = f"a nest moving at v_n = {vn:g}" if vn > 0 else "a stationary nest"
    lines = [
        f"goal: >= {fraction:.0%} of the robots within d_w = {dw:g} m of {nest} "
        f"({goal['reps']} runs per candidate, time average, met with 95 % confidence)"
    ]
    if study.get("setup"):
        st = study["setup"]
        sm, noise = st["sound_model"], st["motion"]["heading_noise_rad_per_sqrt_s"]
        lines.append(
            f"set-up assumed: {st['config']}: {st['robots']} robots at v_r = {st['speed_m_s']:g} m/s, "
            f"{st['turn_mode']} turns, sound model A0 = {sm['A0']:g}, alpha = {sm['alpha_per_m']:g}/m, "
            f"Ae = {sm['Ae']:g}, sigma = {sm['sigma']:g}, heading noise {noise:g} rad/sqrt(s), "
            f"walls: {st['walls']}"
        )
    best = study["recommended"]
    if best:
        lines.append(
            f"recommended: d_c = {best['dc_m']:g} m, M = {best['M']:g}, D = {best['D']:g} -> "
            f"{best['fraction_within']:.1%} ± {best['ci95']:.1%} within d_w"
        )
        for f in study["candidates"]:
            lines.append(
                f"  candidate d_c = {f['dc_m']:g} m, M = {f['M']:g}, D = {f['D']:g}: "
                f"{f['fraction_within']:.1%} ± {f['ci95']:.1%}"
            )
    else:
        lines.append("no candidate reached the goal: use a larger d_w, or a slower nest")
    rule = study["paper_rule"]
    if rule is not None:
        verdict = "meets" if rule["meets_goal"] else "misses"
        lines.append(
            f"paper's rule d_c = d_w - 4 = {rule['dc_m']:g} m (M = {rule['M']:g}, D = 1000): "
            f"{rule['fraction_within']:.1%} ± {rule['ci95']:.1%} within d_w, {verdict} the goal"
        )
    else:
        lines.append("paper's rule d_c = d_w - 4 gives no work area for this d_w")
    return lines


def recommend(dw: float, vn: float = 0.0, **options) -> list[str]:
    """The printed lines of ``recommend_study`` (same arguments)."""
    return format_recommendation(recommend_study(dw, vn, **options))
