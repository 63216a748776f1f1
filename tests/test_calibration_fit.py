"""The pure calibration code: the sound-model fit, the noise analysis, the walk-in CSV, the model file.

Synthetic walk-ins are drawn straight from ``SoundModel.sample`` (the same noise the simulator
uses), one sample per 25 ms control step at 0.1 m/s from 15 m to 0.3 m, as the paper recorded.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from robot_runtime.calibration.errors import CalibrationError
from robot_runtime.calibration.fit import FitOptions, fit_sound_model, initial_guess, parse_initial
from robot_runtime.calibration.model_file import fit_section, load_sound_model, read_model_file, write_sound_model
from robot_runtime.calibration.noise import analyse_noise
from robot_runtime.calibration.walkin_csv import WalkinWriter, read_walkin, read_walkins
from robot_runtime.core.errors import ConfigError
from robot_runtime.model.sound_model import SoundModel

PAPER_FIT = SoundModel()
OTHER_MODELS = [
    SoundModel(A0=80.0, alpha_per_m=0.3, Ae=20.0, sigma=0.04),
    SoundModel(A0=300.0, alpha_per_m=0.06, Ae=100.0, sigma=0.1),
]


def walkins(model, seed, runs=5, start=15.0, stop=0.3, speed=0.1, dt=0.025):
    """(distance, level) arrays of ``runs`` simulated walk-ins."""
    rng = np.random.default_rng(seed)
    d = np.arange(start, stop, -speed * dt)
    return [(d.copy(), model.sample(d, rng)) for _ in range(runs)]


def pooled(runs):
    return np.concatenate([d for d, _ in runs]), np.concatenate([y for _, y in runs])


def test_paper_values_are_recovered_within_two_percent_and_sigma_within_ten():
    runs = walkins(PAPER_FIT, seed=11)
    fit = fit_sound_model(*pooled(runs))
    for est in fit.estimates:
        true = getattr(PAPER_FIT, est.name)
        assert abs(est.value - true) / true < 0.02, (est, true)
        assert est.ci_low < est.value < est.ci_high
    noise = analyse_noise(runs)
    assert abs(noise.sigma - PAPER_FIT.sigma) / PAPER_FIT.sigma < 0.10
    assert len(noise.segments) == 5 * 15  # 0.3..15 m -> segments [0,1) .. [14,15) per run
    assert noise.constant
    assert fit.r_squared > 0.9
    # residuals of multiplicative noise: about sigma of the level
    assert 0.8 * PAPER_FIT.sigma < fit.relative_rms < 1.2 * PAPER_FIT.sigma


@pytest.mark.parametrize("model", OTHER_MODELS, ids=["steep-quiet", "shallow-loud"])
def test_true_values_lie_in_the_95_percent_intervals(model):
    fit = fit_sound_model(*pooled(walkins(model, seed=5)))
    for est in fit.estimates:
        assert est.contains(getattr(model, est.name)), (est, getattr(model, est.name))
        assert est.stderr > 0
    noise = analyse_noise(walkins(model, seed=6))
    assert noise.sigma_ci_low < model.sigma * 1.05 and noise.sigma_ci_high > model.sigma * 0.95


def test_unweighted_fit_and_given_starting_values_also_work():
    d, y = pooled(walkins(PAPER_FIT, seed=2, runs=2))
    fit = fit_sound_model(d, y, FitOptions(weighting="none", initial={"A0": 100, "alpha_per_m": 0.5, "Ae": 10}))
    assert fit.weighting == "none"
    assert abs(fit.alpha_per_m.value - PAPER_FIT.alpha_per_m) / PAPER_FIT.alpha_per_m < 0.03
    assert fit.initial == {"A0": 100.0, "alpha_per_m": 0.5, "Ae": 10.0}


def test_initial_guess_lands_near_the_truth():
    d, y = pooled(walkins(OTHER_MODELS[0], seed=3, runs=1))
    g = initial_guess(d, y)
    assert abs(g["alpha_per_m"] - 0.3) < 0.05 and abs(g["Ae"] - 20) < 3


def test_robust_loss_resists_outliers():
    d, y = pooled(walkins(PAPER_FIT, seed=8))
    rng = np.random.default_rng(0)
    bad = rng.random(y.size) < 0.03  # 3 % of samples are bangs three times too loud
    y = np.where(bad, 3.0 * y, y)
    plain = fit_sound_model(d, y)
    robust = fit_sound_model(d, y, FitOptions(loss="soft_l1"))
    err = {
        name: [
            abs(getattr(f, name).value - getattr(PAPER_FIT, name)) / getattr(PAPER_FIT, name) for f in (plain, robust)
        ]
        for name in ("A0", "Ae")
    }
    assert err["Ae"][1] < 0.05 < err["Ae"][0]
    assert err["A0"][1] < err["A0"][0]


def test_error_no_data():
    with pytest.raises(CalibrationError, match="no samples"):
        fit_sound_model([], [])


def test_error_too_few_samples():
    with pytest.raises(CalibrationError, match="runs too short to fit: 10 samples, at least 30"):
        fit_sound_model(np.linspace(10, 1, 10), PAPER_FIT.level(np.linspace(10, 1, 10)))


def test_error_distance_range_too_small_says_how_much_is_needed():
    d = np.linspace(3.0, 1.0, 800)
    with pytest.raises(CalibrationError, match=r"cover only 2.00 m .*at least 5 m"):
        fit_sound_model(d, PAPER_FIT.sample(d, np.random.default_rng(0)))


def test_error_levels_not_falling_suggests_the_speaker():
    d = np.linspace(15, 0.3, 3000)
    flat = SoundModel(A0=1e-6, Ae=50.0).sample(d, np.random.default_rng(1))
    with pytest.raises(CalibrationError, match="do not fall with distance.*speaker"):
        fit_sound_model(d, flat)
    with pytest.raises(CalibrationError, match="do not fall"):
        fit_sound_model(d, PAPER_FIT.level(15.3 - d))  # rising: the distance column is reversed


def test_error_non_convergence_names_the_reason_and_suggests_starting_values():
    d = np.linspace(15, 0.3, 3000)
    straight = 200.0 - 10.0 * d  # a straight-line fall has no exponential floor
    with pytest.raises(CalibrationError, match=r"did not converge.*bound.*--initial A0=.*alpha_per_m="):
        fit_sound_model(d, straight)
    y = PAPER_FIT.sample(d, np.random.default_rng(2))
    with pytest.raises(CalibrationError, match=r"did not converge: .*maximum number.*--initial"):
        fit_sound_model(d, y, FitOptions(max_evaluations=1, initial={"A0": 5, "alpha_per_m": 3, "Ae": 1}))


def test_parse_initial():
    assert parse_initial("A0=1,alpha=0.2,Ae=3") == {"A0": 1.0, "alpha_per_m": 0.2, "Ae": 3.0}
    for bad, msg in (("A0=1,alpha=0.2", "missing Ae"), ("A0=x,alpha=1,Ae=1", "not a number"), ("B=1", "NAME=VALUE")):
        with pytest.raises(CalibrationError, match=msg):
            parse_initial(bad)


def test_noise_detects_a_ratio_that_is_not_constant():
    # additive noise of fixed size: the ratio falls as the level rises
    rng = np.random.default_rng(4)
    runs = []
    for _ in range(5):
        d = np.arange(15, 0.3, -0.0025)
        runs.append((d, PAPER_FIT.level(d) + 5.0 * rng.standard_normal(d.size)))
    noise = analyse_noise(runs)
    assert noise.slope_ci_high < 0
    assert not noise.constant
    assert noise.verdict().startswith("no:")


def test_noise_needs_segments():
    with pytest.raises(CalibrationError, match="no 1 m segment holds 10 samples"):
        analyse_noise([(np.array([1.0, 2.0, 3.0]), np.array([5.0, 4.0, 3.0]))])


def test_walkin_csv_round_trip(tmp_path):
    path = tmp_path / "run.csv"
    with WalkinWriter(path, {"config": "configs/sim.yaml", "base": "sim"}) as w:
        w.write(0.0, 15.0, 52.5)
        w.write(0.025, 14.9975, 53.25)
        w.close(stopped="min_distance")
    run = read_walkin(path)
    assert run.metadata == {"config": "configs/sim.yaml", "base": "sim", "stopped": "min_distance"}
    np.testing.assert_allclose(run.distance_m, [15.0, 14.9975])
    np.testing.assert_allclose(run.level, [52.5, 53.25])
    assert len(run) == 2


@pytest.mark.parametrize(
    "body, message",
    [
        ("time_s,distance_m,level\n0,1,2\n0,1\n", r"run.csv, line 3: expected 3 values"),
        ("time_s,distance_m,level\n0,1,2\n0.1,abc,2\n", r"run.csv, line 3: distance_m 'abc' is not a number"),
        ("# x: y\n0,1,2\n", r"run.csv, line 2: expected the column header"),
        ("time_s,distance_m,level\n0,1,nan\n", r"line 2: level 'nan' is not a finite number"),
        ("time_s,distance_m,level\n0,-1,5\n", r"line 2: distance_m -1 is negative"),
        ("", r"run.csv: no column header"),
    ],
)
def test_walkin_csv_malformed_names_file_and_line(tmp_path, body, message):
    path = tmp_path / "run.csv"
    path.write_text(body)
    with pytest.raises(CalibrationError, match=message):
        read_walkin(path)


def test_walkin_csv_missing_files(tmp_path):
    with pytest.raises(CalibrationError, match="no walk-in files given"):
        read_walkins([])
    with pytest.raises(CalibrationError, match="walk-in file not found"):
        read_walkin(tmp_path / "absent.csv")


def test_model_file_round_trip_and_fit_section(tmp_path):
    runs = walkins(PAPER_FIT, seed=1, runs=2)
    fit = fit_sound_model(*pooled(runs))
    noise = analyse_noise(runs)
    model = SoundModel(A0=fit.A0.value, alpha_per_m=fit.alpha_per_m.value, Ae=fit.Ae.value, sigma=noise.sigma)
    path = write_sound_model(
        tmp_path / "sound_model.yaml",
        model,
        fit_section(fit, noise, ["a.csv", "b.csv"], date="2026-01-01T00:00:00+00:00"),
    )
    loaded, section = read_model_file(path)
    assert loaded == pytest.approx(model) or abs(loaded.A0 - model.A0) < 1e-3 * model.A0
    assert abs(loaded.alpha_per_m - model.alpha_per_m) < 1e-6 and abs(loaded.sigma - model.sigma) < 1e-5
    assert section["sources"] == ["a.csv", "b.csv"]
    assert section["parameters"]["A0"]["ci95"][0] < loaded.A0 < section["parameters"]["A0"]["ci95"][1]
    assert section["noise"]["segments"] == len(noise.segments)
    raw = yaml.safe_load(path.read_text())
    assert list(raw)[:4] == ["A0", "alpha_per_m", "Ae", "sigma"]
    assert load_sound_model(path) == loaded


@pytest.mark.parametrize(
    "text, message",
    [
        ("A0: 100\nalpha_per_m: 0.1\nAe: 40\n", "required key.*sigma"),
        ("A0: -1\nalpha_per_m: 0.1\nAe: 40\nsigma: 0.05\n", r"A0: -1(\.0)? is out of range"),
        ("A0: 100\nalpha: 0.1\nAe: 40\nsigma: 0.05\n", "alpha.*did you mean 'alpha_per_m'"),
        ("A0: [1\n", "invalid YAML"),
    ],
)
def test_model_file_errors_name_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "m.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as info:
        load_sound_model(path)
    assert "m.yaml" in str(info.value)
