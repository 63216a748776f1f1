"""``robot-runtime calibrate fit`` and ``calibrate threshold`` as a user runs them (subprocesses).

Walk-in CSVs are synthesised from ``SoundModel.sample`` and written with the project's own writer;
every error case must print its message and exit with status 2.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from robot_runtime.calibration.model_file import load_sound_model
from robot_runtime.calibration.walkin_csv import WalkinWriter
from robot_runtime.model.sound_model import SoundModel
from tests.support import run_cli as cli

PAPER_FIT = SoundModel()


def write_runs(directory: Path, model=PAPER_FIT, runs=5, seed=0, start=15.0, stop=0.3, level_fn=None):
    rng = np.random.default_rng(seed)
    d = np.arange(start, stop, -0.1 * 0.025)
    paths = []
    for i in range(runs):
        y = model.sample(d, rng) if level_fn is None else level_fn(d, rng)
        path = directory / f"walkin_{i + 1:02d}.csv"
        with WalkinWriter(path, {"config": "synthetic", "run": f"{i + 1} of {runs}"}) as w:
            for k, (dk, yk) in enumerate(zip(d, y, strict=True)):
                w.write(k * 0.025, dk, yk)
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """One successful fit of the paper's model, shared by the tests that read its outputs."""
    base = tmp_path_factory.mktemp("fit")
    write_runs(base / "runs", seed=21)
    out, png = base / "sound_model.yaml", base / "fit.png"
    res = cli("calibrate", "fit", *sorted((base / "runs").glob("*.csv")), "--out", out, "--plot", png)
    return res, out, png


def test_fit_writes_model_and_figure(fitted):
    res, out, png = fitted
    assert res.returncode == 0, res.stderr
    assert "95 % interval" in res.stdout and "R^2" in res.stdout and "sigma =" in res.stdout
    model = load_sound_model(out)
    for name in ("A0", "alpha_per_m", "Ae"):
        assert abs(getattr(model, name) - getattr(PAPER_FIT, name)) / getattr(PAPER_FIT, name) < 0.02
    assert abs(model.sigma - PAPER_FIT.sigma) / PAPER_FIT.sigma < 0.10
    fit = yaml.safe_load(out.read_text())["fit"]
    assert len(fit["sources"]) == 5 and fit["n_samples"] == 5 * 5880
    assert fit["noise"]["ratio_constant"] is True
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_fit_accepts_a_directory_and_robust_loss(tmp_path):
    write_runs(tmp_path / "runs", model=SoundModel(A0=80, alpha_per_m=0.3, Ae=20, sigma=0.04), runs=2)
    res = cli("calibrate", "fit", tmp_path / "runs", "--out", tmp_path / "m.yaml", "--loss", "soft_l1")
    assert res.returncode == 0, res.stderr
    assert "loss soft_l1" in res.stdout
    assert abs(load_sound_model(tmp_path / "m.yaml").alpha_per_m - 0.3) < 0.01


def test_threshold_with_dc_and_dw(fitted):
    _, out, _ = fitted
    model = load_sound_model(out)
    res = cli("calibrate", "threshold", "--model", out, "--dc", "0.54")
    assert res.returncode == 0, res.stderr
    assert f"= {model.threshold(0.54):.6g}" in res.stdout
    assert abs(model.threshold(0.54) - 180) < 2  # the paper's hardware threshold
    res = cli("calibrate", "threshold", "--model", out, "--dw", "14")
    assert res.returncode == 0, res.stderr
    assert "d_c = d_w - 4 = 10 m" in res.stdout and "stationary nest" in res.stdout
    assert "A(10 m) = " in res.stdout and f"{model.threshold(10):.6g}" in res.stdout


def flat(d, rng):
    return 50.0 * (1 - 0.06 * rng.standard_normal(d.size))


@pytest.mark.parametrize(
    "case, message",
    [
        ("no-files", "no walk-in files given"),
        ("empty", "no samples to fit"),
        ("short", "runs too short to fit"),
        ("span", r"cover only 1\.\d+ m .* at least 5 m"),
        ("flat", "do not fall with distance.*speaker"),
        ("straight", r"did not converge.*--initial A0="),
        ("no-convergence", r"did not converge: .*--max-evaluations"),
        ("malformed", r"walkin_01.csv, line 12: expected 3 values"),
    ],
)
def test_fit_errors_exit_2_with_a_message(tmp_path, case, message):
    runs = tmp_path / "runs"
    runs.mkdir()
    extra = []
    if case == "empty":
        WalkinWriter(runs / "walkin_01.csv", {"config": "x"}).close()
    elif case == "short":
        write_runs(runs, runs=1, start=1.0, stop=0.95)
    elif case == "span":
        write_runs(runs, runs=1, start=1.8, stop=0.3)
    elif case == "flat":
        write_runs(runs, runs=1, level_fn=flat)
    elif case == "straight":
        write_runs(runs, runs=1, level_fn=lambda d, rng: 200.0 - 10.0 * d)
    elif case == "no-convergence":
        write_runs(runs, runs=1)
        extra = ["--max-evaluations", "1", "--initial", "A0=5,alpha=3,Ae=1"]
    elif case == "malformed":
        path = write_runs(runs, runs=1)[0]
        lines = path.read_text().splitlines()
        lines[11] = "0.25,14.9"
        path.write_text("\n".join(lines) + "\n")
    files = [] if case == "no-files" else sorted(runs.glob("*.csv"))
    res = cli("calibrate", "fit", *files, "--out", tmp_path / "m.yaml", *extra)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert re.search(message, res.stderr), res.stderr
    assert not (tmp_path / "m.yaml").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--dw", "3"], "too small for the rule d_c = d_w - 4"),
        (["--dc", "-1"], "--dc must be a positive distance"),
    ],
)
def test_threshold_errors_exit_2(fitted, args, message):
    _, out, _ = fitted
    res = cli("calibrate", "threshold", "--model", out, *args)
    assert res.returncode == 2 and message in res.stderr, res.stderr


def test_threshold_with_a_bad_model_file_exits_2(tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text("A0: 100\nalpha_per_m: 0\nAe: 40\nsigma: 0.05\n")
    res = cli("calibrate", "threshold", "--model", bad, "--dc", "3")
    assert res.returncode == 2 and "alpha_per_m: 0" in res.stderr and "m.yaml" in res.stderr


def test_fit_records_its_provenance_and_walkins_load_with_one_argument(fitted, tmp_path):
    res, out, _ = fitted
    assert res.returncode == 0, res.stderr
    prov = yaml.safe_load(out.read_text())["fit"]["provenance"]
    assert prov["package"] == "robot-runtime" and prov["version"] and prov["machine"]["cores"] >= 1
    assert prov["command"][:3] == ["python", "-m", "robot_runtime"] and "fit" in prov["command"]
    assert prov["config"]["options"]["loss"] == "linear" and len(prov["config"]["sources"]) == 5
    pd = pytest.importorskip("pandas")
    (path,) = write_runs(tmp_path, runs=1)
    df = pd.read_csv(path, comment="#")  # the documented one-argument read (metadata lines are comments)
    assert list(df.columns) == ["time_s", "distance_m", "level"] and len(df) == 5880
