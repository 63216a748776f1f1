"""The sound-model YAML file written by ``calibrate fit`` and read by the runtime and the simulator.

Layout: the four keys of ``robot_runtime.model.sound_model.SoundModel`` at the top level, then a ``fit``
section the runtime ignores, which records where the numbers came from::

    A0: 140.52
    alpha_per_m: 0.1193
    Ae: 48.18
    sigma: 0.0601
    fit:
      date: 2026-05-01T10:30:00+00:00
      sources: [runs/walkin_01.csv, ...]
      n_samples: 29500
      distance_range_m: [0.3, 15.0]
      loss: linear
      weighting: relative
      confidence: 0.95
      parameters: {A0: {value: ..., stderr: ..., ci95: [lo, hi]}, ...}
      r_squared: 0.954
      residual_rms: 7.1
      noise: {segment_m: 1.0, segments: 75, sigma: ..., ratio_constant: true, ...}

A runtime config uses it with ``sound_model: {include: path/to/sound_model.yaml}`` or by copying
the four keys. Reading is the configuration loader's (``read_sound_model_file``), one reader with
one set of messages for ``include:`` and the calibration tools; this module writes the files.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

from robot_runtime.app.config import SOUND_MODEL_KEYS, read_sound_model_file
from robot_runtime.core.yaml_io import dump_yaml
from robot_runtime.model.sound_model import SoundModel

MODEL_KEYS = SOUND_MODEL_KEYS


def round_significant(x: float, digits: int = 6) -> float:
    """Round to ``digits`` significant figures so the file stays readable."""
    return float(f"{float(x):.{digits}g}")


def fit_section(fit, noise, sources, date: str | None = None) -> dict:
    """The ``fit`` section: provenance and statistics of a ``FitResult`` and a ``NoiseResult``."""
    level = int(round(100 * fit.confidence))
    section = {
        "date": date or _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        "sources": [str(s) for s in sources],
        "n_samples": int(fit.n_samples),
        "distance_range_m": [round_significant(fit.distance_min_m, 4), round_significant(fit.distance_max_m, 4)],
        "loss": fit.loss,
        "weighting": fit.weighting,
        "confidence": float(fit.confidence),
        "parameters": {
            e.name: {
                "value": round_significant(e.value),
                "stderr": round_significant(e.stderr, 3),
                f"ci{level}": [round_significant(e.ci_low), round_significant(e.ci_high)],
            }
            for e in fit.estimates
        },
        "r_squared": round_significant(fit.r_squared, 5),
        "residual_rms": round_significant(fit.residual_rms, 5),
        "relative_rms": round_significant(fit.relative_rms, 5),
    }
    if noise is not None:
        section["noise"] = {
            "segment_m": float(noise.segment_m),
            "segments": len(noise.segments),
            "sigma": round_significant(noise.sigma, 5),
            "sigma_mean_of_segments": round_significant(noise.sigma_mean, 5),
            f"sigma_mean_ci{level}": [
                round_significant(noise.sigma_ci_low, 5),
                round_significant(noise.sigma_ci_high, 5),
            ],
            "ratio_slope_per_level": round_significant(noise.slope_per_level, 4),
            f"ratio_slope_ci{level}": [
                round_significant(noise.slope_ci_low, 4),
                round_significant(noise.slope_ci_high, 4),
            ],
            "ratio_relative_change": round_significant(noise.relative_change, 3),
            "ratio_constant": bool(noise.constant),
            "verdict": noise.verdict(),
        }
    return section


def write_sound_model(path, model: SoundModel, fit: dict | None = None) -> Path:
    """Write the four model keys (and an optional ``fit`` section) as YAML; return the path."""
    p = Path(path)
    data: dict[str, object] = {k: round_significant(getattr(model, k)) for k in MODEL_KEYS}
    if fit:
        data["fit"] = fit
    text = (
        "# Sound model of the nest signal, A(d) = A0 exp(-alpha_per_m d) + Ae, noise sigma.\n"
        "# Written by `robot-runtime calibrate fit`. Use it in a runtime config with\n"
        "#   sound_model: {include: " + p.name + "}\n"
        "# The fit section is a record of where the numbers came from; the runtime ignores it.\n"
    )
    text += dump_yaml(data)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")
    return p


def read_model_file(path) -> tuple[SoundModel, dict]:
    """The model and its ``fit`` section (empty when the file has none)."""
    return read_sound_model_file(path)


def load_sound_model(path) -> SoundModel:
    """The model of a sound-model file (what ``calibrate threshold --model`` reads)."""
    return read_sound_model_file(path)[0]


__all__ = ["MODEL_KEYS", "fit_section", "load_sound_model", "read_model_file", "round_significant", "write_sound_model"]
