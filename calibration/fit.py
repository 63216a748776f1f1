"""Fitting the nest's sound model A(d) = A0 exp(-alpha d) + Ae to walk-in samples (pure: no I/O).

``fit_sound_model(distance_m, level)`` checks that the data can carry a fit (enough samples, a
long enough walk, levels that fall with distance), finds starting values from the data, runs a
bounded non-linear least-squares fit with ``scipy.optimize.least_squares`` and returns each
parameter with its standard error and confidence interval (from the Jacobian at the solution and
Student's t), R^2 and the residual RMS.

Weighting. The paper's noise is multiplicative (a sample is A(d) (1 - e), e ~ N(0, sigma)), so
samples near the speaker scatter several times more than far ones. With ``weighting="relative"``
(the default) a first unweighted fit gives A(d) and a second fit minimises the residuals divided
by that A(d): every sample then carries the same weight of information and the confidence
intervals are honest. The weights are held fixed in the second fit (dividing by the model being
fitted would bias the levels upwards by about sigma^2). ``weighting="none"`` is the paper's plain
fit. A robust ``loss`` (``soft_l1``, ``huber``) limits the pull of outliers (a door banging, a
person talking); its scale is the robust spread (1.4826 MAD) of the first fit's residuals, and
its intervals use the Gauss-Newton approximation scipy provides, so they are approximate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from robot_runtime.calibration.errors import CalibrationError
from robot_runtime.model.sound_model import attenuation, mean_level

PARAMETERS = ("A0", "alpha_per_m", "Ae")
LOSSES = ("linear", "soft_l1", "huber")
WEIGHTINGS = ("relative", "none")

# Bounds keep the model physical: a positive source, a positive attenuation that is not absurd
# (20 per metre halves the level in 3.5 cm), and a non-negative ambient level.
LOWER = np.array([1e-9, 1e-4, 0.0])
UPPER = np.array([np.inf, 20.0, np.inf])


@dataclass(frozen=True)
class FitOptions:
    loss: str = "linear"
    weighting: str = "relative"
    initial: dict | None = None  # starting values by parameter name; None: found from the data
    min_samples: int = 30
    min_span_m: float = 5.0  # the distances must cover at least this much
    max_evaluations: int = 2000
    confidence: float = 0.95


@dataclass(frozen=True)
class Estimate:
    name: str
    value: float
    stderr: float
    ci_low: float
    ci_high: float

    def contains(self, value: float) -> bool:
        return self.ci_low <= value <= self.ci_high


@dataclass(frozen=True)
class FitResult:
    A0: Estimate
    alpha_per_m: Estimate
    Ae: Estimate
    r_squared: float
    residual_rms: float  # level units, unweighted
    relative_rms: float  # RMS of residual / fitted level
    n_samples: int
    dof: int
    distance_min_m: float
    distance_max_m: float
    loss: str
    weighting: str
    confidence: float
    initial: dict = field(default_factory=dict)
    evaluations: int = 0
    message: str = ""

    @property
    def estimates(self) -> tuple[Estimate, Estimate, Estimate]:
        return (self.A0, self.alpha_per_m, self.Ae)

    def level(self, distance_m):
        return model_level((self.A0.value, self.alpha_per_m.value, self.Ae.value), np.asarray(distance_m, float))


def model_level(params, distance_m):
    """A(d) of the parameters (A0, alpha_per_m, Ae): the sound model's own formula at full volume."""
    a0, alpha, ae = params
    return mean_level(distance_m, a0, alpha, ae, 1.0)


def _jacobian(params, distance_m):
    a0, alpha, _ = params
    e = attenuation(distance_m, alpha)
    return np.column_stack([e, -a0 * distance_m * e, np.ones_like(distance_m)])


def _check_data(d: np.ndarray, y: np.ndarray, opts: FitOptions) -> None:
    if d.size == 0:
        raise CalibrationError(
            "no samples to fit: the walk-in files contain no data rows "
            "(record some with `robot-runtime calibrate record`)"
        )
    if d.shape != y.shape:
        raise CalibrationError(f"{d.size} distances but {y.size} levels: they must pair up")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(y))):
        raise CalibrationError("the samples contain NaN or infinite distances or levels")
    if d.size < opts.min_samples:
        raise CalibrationError(
            f"runs too short to fit: {d.size} samples, at least {opts.min_samples} are needed "
            "(a 15 m walk-in at 0.1 m/s and 40 Hz gives 6000 per run)"
        )
    span = float(d.max() - d.min())
    if span < opts.min_span_m:
        raise CalibrationError(
            f"the distances cover only {span:.2f} m ({d.min():.2f} to {d.max():.2f} m); the fit needs "
            f"at least {opts.min_span_m:g} m to tell attenuation from ambient level: start the "
            "walk-in further away (the paper starts at 15 m, --start-distance 15)"
        )
    quarter = span / 4.0
    near = y[d <= d.min() + quarter]
    far = y[d >= d.max() - quarter]
    drop = near.mean() - far.mean()
    se = math.sqrt(near.var() / near.size + far.var() / far.size)
    if not drop > 3.0 * se:
        raise CalibrationError(
            f"the levels do not fall with distance: mean {near.mean():.4g} within {quarter:.1f} m of "
            f"the nearest point, {far.mean():.4g} in the farthest {quarter:.1f} m. Is the speaker "
            "playing (and loud enough), pointing up into the cone, and is the microphone on the "
            "explorer the one being recorded?"
        )


def rough_guess(d: np.ndarray, y: np.ndarray) -> dict:
    """Crude starting values from the near and far ends (quoted in error messages)."""
    order = np.argsort(d)
    k = max(1, d.size // 10)
    near, far = y[order[:k]].mean(), y[order[-k:]].mean()
    dn, df = d[order[:k]].mean(), d[order[-k:]].mean()
    ae = max(0.0, 0.9 * far)
    ratio = max((near - ae) / max(far - ae, 1e-9), 1.0 + 1e-6)
    alpha = float(np.clip(math.log(ratio) / max(df - dn, 1e-9), 1e-3, 10.0))
    a0 = max((near - ae) * math.exp(alpha * dn), 1e-6)
    return {"A0": a0, "alpha_per_m": alpha, "Ae": ae}


def initial_guess(d: np.ndarray, y: np.ndarray) -> dict:
    """Starting values by variable projection: for fixed alpha, A0 and Ae are a linear fit.

    Scanning alpha on a logarithmic grid and keeping the best physical (A0 > 0, Ae >= 0) linear
    solution finds the basin of the global minimum without any guess from the user.
    """
    if d.size > 3000:  # the guess needs the shape, not every sample
        idx = np.linspace(0, d.size - 1, 3000).astype(int)
        d, y = d[idx], y[idx]
    best = None
    for alpha in np.geomspace(2e-3, 10.0, 300):
        x = np.column_stack([np.exp(-alpha * d), np.ones_like(d)])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        if coef[0] <= 0 or coef[1] < 0:
            continue
        sse = float(np.sum((x @ coef - y) ** 2))
        if best is None or sse < best[0]:
            best = (sse, float(coef[0]), float(alpha), float(coef[1]))
    if best is None:
        return rough_guess(d, y)
    return {"A0": best[1], "alpha_per_m": best[2], "Ae": best[3]}


def _start_vector(initial: dict) -> np.ndarray:
    unknown = set(initial) - set(PARAMETERS)
    if unknown:
        raise CalibrationError(f"unknown starting value(s) {', '.join(sorted(unknown))}: use {', '.join(PARAMETERS)}")
    x0 = np.array([float(initial[p]) for p in PARAMETERS])
    if not np.all(np.isfinite(x0)):
        raise CalibrationError(f"starting values must be finite numbers, got {initial}")
    # trf needs a strictly feasible start; nudge values sitting on or beyond a bound inside.
    span = np.where(np.isfinite(UPPER), UPPER - LOWER, np.maximum(np.abs(x0), 1.0))
    return np.clip(x0, LOWER + 1e-6 * span, np.where(np.isfinite(UPPER), UPPER - 1e-6 * span, np.inf))


def _fmt_guess(g: dict) -> str:
    return ",".join(f"{k}={g[k]:.4g}" for k in PARAMETERS)


def fit_sound_model(distance_m, level, options: FitOptions | None = None) -> FitResult:
    """Fit A(d) = A0 exp(-alpha d) + Ae; raise ``CalibrationError`` when the data cannot support it."""
    from scipy import optimize, stats

    opts = options or FitOptions()
    if opts.loss not in LOSSES:
        raise CalibrationError(f"loss {opts.loss!r} is not allowed: choose one of {', '.join(LOSSES)}")
    if opts.weighting not in WEIGHTINGS:
        raise CalibrationError(f"weighting {opts.weighting!r} is not allowed: choose one of {', '.join(WEIGHTINGS)}")
    d = np.asarray(distance_m, float).ravel()
    y = np.asarray(level, float).ravel()
    _check_data(d, y, opts)

    guess = dict(opts.initial) if opts.initial else initial_guess(d, y)
    x0 = _start_vector(guess)
    hint = (
        f"try other starting values with --initial {_fmt_guess(rough_guess(d, y))} "
        "(rough values from the near and far ends)"
    )

    def run(x_start, weights, loss, f_scale):
        def residuals(p):
            return (model_level(p, d) - y) * weights

        def jac(p):
            return _jacobian(p, d) * weights[:, None]

        return optimize.least_squares(
            residuals,
            x_start,
            jac=jac,
            bounds=(LOWER, UPPER),
            method="trf",
            x_scale="jac",
            loss=loss,
            f_scale=f_scale,
            max_nfev=opts.max_evaluations,
        )

    ones = np.ones_like(d)
    first = run(x0, ones, "linear", 1.0)
    evaluations = int(first.nfev)
    result = first
    if first.status > 0 and (opts.weighting == "relative" or opts.loss != "linear"):
        fitted = model_level(first.x, d)
        if opts.weighting == "relative":
            weights = 1.0 / np.maximum(fitted, 1e-12 * np.max(np.abs(fitted)) + 1e-300)
        else:
            weights = ones
        scaled = (y - fitted) * weights
        f_scale = 1.4826 * float(np.median(np.abs(scaled - np.median(scaled)))) or 1.0
        result = run(first.x, weights, opts.loss, f_scale)
        evaluations += int(result.nfev)

    if result.status <= 0:
        raise CalibrationError(
            f"the fit did not converge: {result.message} (after {evaluations} evaluations, starting "
            f"from {_fmt_guess(guess)}); {hint}, or allow more with --max-evaluations"
        )
    p = result.x
    at_bound = [
        PARAMETERS[i]
        for i in range(3)
        if result.active_mask[i] != 0
        or abs(p[i] - LOWER[i]) <= 1e-6 * max(1.0, abs(LOWER[i]))
        or (np.isfinite(UPPER[i]) and abs(UPPER[i] - p[i]) <= 1e-6 * UPPER[i])
    ]
    if at_bound:
        values = ", ".join(f"{name}={p[PARAMETERS.index(name)]:.4g}" for name in at_bound)
        raise CalibrationError(
            f"the fit did not converge to a usable model: {values} ended on its bound (the levels do "
            "not follow an exponential fall to an ambient floor; a floor of 0 usually means the walk "
            f"did not reach the ambient level, an alpha at its minimum a straight-line fall); {hint}"
        )

    n, k = d.size, 3
    dof = n - k
    jac = np.asarray(result.jac)
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    keep = s > np.finfo(float).eps * max(jac.shape) * s[0]
    if keep.sum() < k:
        raise CalibrationError(
            "the fit did not converge to a unique model: A0, alpha and Ae cannot be told apart from "
            f"these data (singular Jacobian at {_fmt_guess(dict(zip(PARAMETERS, p, strict=True)))}); {hint}"
        )
    s_sq = 2.0 * float(result.cost) / dof
    cov = (vt.T / s**2) @ vt * s_sq
    stderr = np.sqrt(np.diag(cov))
    if not np.all(np.isfinite(stderr)):
        raise CalibrationError(f"the fit did not converge: standard errors are not finite; {hint}")
    tq = float(stats.t.ppf(0.5 + opts.confidence / 2.0, dof))
    estimates = [
        Estimate(name, float(p[i]), float(stderr[i]), float(p[i] - tq * stderr[i]), float(p[i] + tq * stderr[i]))
        for i, name in enumerate(PARAMETERS)
    ]

    fitted = model_level(p, d)
    raw = y - fitted
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return FitResult(
        A0=estimates[0],
        alpha_per_m=estimates[1],
        Ae=estimates[2],
        r_squared=1.0 - float(np.sum(raw**2)) / ss_tot if ss_tot > 0 else float("nan"),
        residual_rms=float(np.sqrt(np.mean(raw**2))),
        relative_rms=float(np.sqrt(np.mean((raw / fitted) ** 2))),
        n_samples=n,
        dof=dof,
        distance_min_m=float(d.min()),
        distance_max_m=float(d.max()),
        loss=opts.loss,
        weighting=opts.weighting,
        confidence=opts.confidence,
        initial={k_: float(v) for k_, v in guess.items()},
        evaluations=evaluations,
        message=str(result.message),
    )


def parse_initial(text: str) -> dict:
    """``"A0=140,alpha_per_m=0.12,Ae=48"`` -> dict (``alpha`` is accepted for ``alpha_per_m``)."""
    out = {}
    for part in filter(None, (t.strip() for t in text.split(","))):
        name, sep, value = part.partition("=")
        name = name.strip()
        if name == "alpha":
            name = "alpha_per_m"
        if not sep or name not in PARAMETERS:
            raise CalibrationError(f"--initial {text!r}: expected NAME=VALUE pairs for {', '.join(PARAMETERS)}")
        try:
            out[name] = float(value)
        except ValueError:
            raise CalibrationError(f"--initial {text!r}: {value.strip()!r} is not a number") from None
    missing = [p for p in PARAMETERS if p not in out]
    if missing:
        raise CalibrationError(f"--initial {text!r}: give all three starting values (missing {', '.join(missing)})")
    return out
