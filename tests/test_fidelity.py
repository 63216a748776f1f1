"""The fidelity study's definitions and arithmetic (``swarm.fidelity``); the study itself is a script."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import experiments, fidelity
from tests.support import ROOT


def test_every_variant_of_the_shipped_study_is_a_valid_configuration_of_its_experiments():
    study = fidelity.load_study()
    names = [*study.scored, study.moving]
    exps = {n: experiments.load_experiment(n) for n in names}
    # A combination runs on the scored experiments, and without the disc-only keys on the moving one.
    variants = [*study.variants, *fidelity.grid_variants(study)]
    variants += [fidelity.for_moving(study, v) for v in fidelity.grid_variants(study)]
    assert {v.group for v in study.variants} >= {
        "placement",
        "heading noise",
        "speed noise",
        "acceleration",
        "start",
        "turn mode",
        "sensor noise",
        "samples per block",
        "sweep geometry",
        "pause region",
    }
    for v in variants:
        for n in names:
            if n not in v.skip and (
                v.group != "combination" or n in study.scored or not v.set.keys() & set(study.moving_drops)
            ):
                cells = experiments.cells(fidelity.variant_experiment(exps[n], study.plain, v))
                assert cells, (v.label, n)


def test_the_plain_keys_undo_the_fitted_combination_of_the_reproduction_files():
    study = fidelity.load_study()
    exp = experiments.load_experiment("search-stationary")
    plain = experiments.cells(fidelity.variant_experiment(exp, study.plain, fidelity.Variant("b", "plain")))[0].config
    assert plain.swarm.targets.placement == "uniform-area"
    assert not plain.robot.motion.active and plain.sound_model.sigma == 0.06


def test_a_variant_overrides_the_plain_keys_and_leaves_the_experiment_alone():
    exp = experiments.load_experiment("containment")
    before = repr(exp.base)
    v = fidelity.Variant("heading noise", "0.4", {"robot.motion.heading_noise_rad_per_sqrt_s": 0.4})
    out = fidelity.variant_experiment(exp, {"robot.motion.heading_noise_rad_per_sqrt_s": 0.0}, v)
    assert experiments.cells(out)[0].config.robot.motion.heading_noise_rad_per_sqrt_s == 0.4
    assert repr(exp.base) == before and out.source == exp.source


def test_grid_variants_are_every_combination_with_the_fixed_keys():
    study = fidelity.load_study()
    grid = fidelity.grid_variants(study)
    assert len(grid) == math.prod(len(v) for v in study.grid.values())
    assert len({v.label for v in grid}) == len(grid)
    assert all(v.set.items() >= study.grid_fixed.items() for v in grid)


def test_search_scores_compare_cases_by_label():
    summary = {"case": ["A", "B", "C"], "mean": [[10.0, 20.0], [5.0, 5.0], [1.0, 1.0]]}
    paper = {"A": [12.0, 19.0], "B": [5.0, 8.0]}  # no row for C
    s = fidelity.score(summary, paper)
    assert s["cells"] == 4
    assert s["mean_abs"] == pytest.approx((2 + 1 + 0 + 3) / 4) and s["max_abs"] == 3.0


def test_containment_scores_skip_the_cells_the_paper_leaves_empty():
    summary = {"dc": [6, 8], "dr": [6, 8], "mean": [[4.0, None], [8.5, 5.0]]}
    paper = {"mean": [[4.4, None], [7.9, 5.3]]}
    s = fidelity.score(summary, paper)
    assert s["cells"] == 3 and s["max_abs"] == pytest.approx(0.6)
    assert s["mean_abs"] == pytest.approx((0.4 + 0.6 + 0.3) / 3)


def test_best_is_the_closest_fit_among_the_combinations_that_keep_containment():
    scores = {
        "a": {"fit": {"mean_abs": 1.0}, "cont": {"max_abs": 0.9}},  # best fit, but containment too far
        "b": {"fit": {"mean_abs": 1.5}, "cont": {"max_abs": 0.5}},
        "c": {"fit": {"mean_abs": 2.0}, "cont": {"max_abs": 0.1}},
    }
    assert fidelity.best(scores, "fit", "cont", 0.75) == "b"
    assert fidelity.best(scores, "fit", "cont", 0.05) is None


def test_a_study_must_fit_a_scored_experiment(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text("scored: [containment]\nfit: search-stationary\n")
    with pytest.raises(ConfigError, match="must be one of the scored"):
        fidelity.load_study(path)


REPRODUCTION = ("containment", "heatmap", "search-stationary", "search-moving")


@pytest.mark.parametrize("name", REPRODUCTION)
def test_reproduction_files_use_the_inferred_combination_and_say_so(name):
    exp = experiments.load_experiment(name)
    cfg = experiments.cells(exp)[0].config
    noise = cfg.robot.motion.heading_noise_rad_per_sqrt_s
    assert noise > 0 and len(exp.notes) == 1
    note = " ".join(exp.notes[0].split())
    assert note.startswith("Inferred, not stated by the paper") and f"{noise:g} rad/sqrt(s)" in note
    assert f"sigma = {cfg.sound_model.sigma:g} per sample" in note
    disc = cfg.swarm.targets.count and cfg.swarm.targets.area == "circle"
    assert cfg.swarm.targets.placement == ("radial-power" if disc else "uniform-area")
    if disc:
        p = cfg.swarm.targets.radius_exponent
        assert 0.5 < p <= 1.0 and f"r = R u^{p:g}" in note and f"radius_exponent {p:g}" in note


def test_every_reproduction_file_simulates_the_same_robot():
    # One set-up for all of the paper's tables: the robot (motion and hearing) is the same in every file.
    robots = set()
    for name in REPRODUCTION:
        for cell in experiments.cells(experiments.load_experiment(name)):
            robots.add((cell.config.robot.motion, cell.config.sound_model.sigma))
    assert len(robots) == 1


def test_the_study_scores_the_runs_that_reproduce_reports():
    # The inferred combination's table in docs/fidelity.md is `reproduce search-stationary` itself.
    study = fidelity.load_study()
    assert study.seed == 1 and study.reps == experiments.load_experiment(study.fit).reps


def test_the_hardware_arena_note_states_the_noise_it_sets():
    exp = experiments.load_experiment("hardware-arena")
    m = experiments.cells(exp)[0].config.robot.motion
    note = " ".join(exp.notes[0].split())
    assert f"{m.heading_noise_rad_per_sqrt_s:g} rad/sqrt(s)" in note
    assert f"{m.speed_noise_rel:.0%}".replace("%", " %") in note and f"{m.max_linear_accel_m_s2:g} m/s^2" in note


def test_a_report_prints_the_notes_under_its_title_and_keeps_them_in_the_json(tmp_path):
    import json

    from robot_runtime.swarm import distributed, reporting

    path = tmp_path / "tiny.yaml"
    path.write_text(
        'name: tiny\nreport: containment\nreps: 2\nnotes: ["An inference, with its evidence."]\n'
        "base: {swarm: {duration_s: 5, distances_m: [2, 3]}}\n"
        "axes: [{name: dc, key: control.work_area_radius_m, values: [2]}]\n"
    )
    exp = experiments.load_experiment(path)
    cells = experiments.cells(exp)
    summary = experiments.summarise(exp, distributed.run_sweep([c.config for c in cells], 1, 2), cells)
    reporting.write_report(exp, summary, tmp_path / "out")
    md = (tmp_path / "out" / "tiny.md").read_text()
    assert "> An inference, with its evidence." in md.split("Robots within")[0]
    assert json.loads((tmp_path / "out" / "tiny.json").read_text())["notes"] == ["An inference, with its evidence."]


SMALL_STUDY = """\
scored: [search-stationary, containment]
fit: search-stationary
reps: 2
seed: 3
containment_limit: 5.0
plain: {swarm.targets.placement: uniform-area, swarm.targets.radius_exponent: null,
        robot.motion.heading_noise_rad_per_sqrt_s: 0.0}
variants:
  - {group: baseline, label: plain, set: {}}
  - {group: placement, label: uniform-radius targets, set: {swarm.targets.placement: uniform-radius}}
grid_fixed: {swarm.targets.placement: radial-power}
grid:
  robot.motion.heading_noise_rad_per_sqrt_s: [0.0, 0.2]
  swarm.targets.radius_exponent: [0.9, 1.0]
"""


def _script(*args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "fidelity_study.py"), *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_the_study_script_runs_a_small_study_and_redraws_it_from_its_json(tmp_path):
    study = tmp_path / "study.yaml"
    study.write_text(SMALL_STUDY)
    out = tmp_path / "out"
    res = _script("--study", study, "--out", out, "--skip-moving")
    assert res.returncode == 0, res.stderr
    data = json.loads((out / "fidelity.json").read_text())
    assert data["reps"] == 2 and data["seed"] == 3 and len(data["grid"]) == 4
    assert data["best"] in data["grid"] and f"best combination: {data['best']}" in res.stdout
    md = (out / "fidelity.md").read_text()
    assert "## One open choice at a time" in md and "| 0.2 | 0.9 |" in md
    figures = sorted(p.name for p in out.glob("*.png"))
    assert figures == ["fidelity-grid.png", "fidelity-one-at-a-time.png", "fidelity-search-fit.png"]
    redraw = tmp_path / "redraw"
    res = _script("--study", study, "--from-json", out / "fidelity.json", "--out", redraw)
    assert res.returncode == 0, res.stderr
    assert (redraw / "fidelity.md").read_text() == md


def test_a_verdict_is_the_worst_ratio_of_a_score_to_its_limit():
    limits = {"containment": {"max": 0.75}, "search-moving": {"max": 5.0, "mean": 2.5}}
    inside = {"containment": {"mean_abs": 0.2, "max_abs": 0.6}, "search-moving": {"mean_abs": 2.0, "max_abs": 4.0}}
    v = fidelity.verdict(inside, limits)
    assert v["meets"] and v["ratio"] == pytest.approx({"containment": 0.8, "search-moving": 0.8})
    # The moving table's mean over its limit fails it even with every cell within 5 targets.
    wide = {**inside, "search-moving": {"mean_abs": 3.0, "max_abs": 4.0}}
    v = fidelity.verdict(wide, limits)
    assert not v["meets"] and v["worst"] == pytest.approx(1.2) and v["ratio"]["containment"] == pytest.approx(0.8)
    assert fidelity.verdict({"containment": inside["containment"]}, limits)["worst"] == math.inf  # a table not run
    assert fidelity.best_joint({"a": {"worst": 1.3}, "b": {"worst": 0.9}, "c": {"worst": 1.0}}) == "b"
    assert fidelity.best_joint({}) is None


def test_limits_must_name_a_joint_table_and_give_positive_numbers(tmp_path):
    path = tmp_path / "study.yaml"
    for bad, message in (
        ("limits: {heatmap: {max: 1}}", "not one of joint_scored"),
        ("limits: {containment: {largest: 1}}", "positive numbers"),
        ("limits: {containment: {max: 0}}", "positive numbers"),
        ("joint: [{group: a, label: x}, {group: b, label: x}]", "distinct labels"),
    ):
        path.write_text(bad + "\n")
        with pytest.raises(ConfigError, match=message):
            fidelity.load_study(path)


def test_slugs_are_file_names():
    assert fidelity.slug("sigma = 0.03, lanes 18 m") == "sigma-0-03-lanes-18-m"
    assert fidelity.slug("?!") == "candidate"


def test_mechanism_counts_robots_near_the_nest_and_when_the_lost_ones_left():
    t = np.arange(5.0) * 100
    nest = np.column_stack([np.arange(5.0) * 10, np.zeros(5)])  # the nest drives along x, 10 m per frame
    # Robot 0 rides with the nest; robot 1 stays at the origin (lost once the nest is more than 16 m on);
    # robot 2 is 14 m away throughout (beyond d_c = 12, not lost).
    robots = np.stack([nest + [1.0, 0.0], np.zeros((5, 2)), nest + [0.0, 14.0]], axis=1)
    m = fidelity.mechanism(t, robots, nest, 12.0)
    assert m["within"].tolist() == [2, 2, 1, 1, 1]
    assert m["final_distance"] == pytest.approx([1.0, 40.0, 14.0])
    assert m["lost_at_s"].tolist() == [100.0]  # robot 1 was last within 16 m at t = 100 s (10 m away)


def test_the_shipped_joint_candidates_are_valid_set_ups_of_every_table():
    study = fidelity.load_study()
    assert set(study.limits) == set(study.joint_scored) == {"containment", "search-stationary", "search-moving"}
    assert study.limits["search-moving"] == {"max": 5.0, "mean": 2.5}
    assert study.limits["search-stationary"] == {"max": 3.0} and study.limits["containment"] == {"max": 0.75}
    assert study.joint
    for cand in study.joint:
        for n in study.joint_scored:
            v = fidelity.for_moving(study, cand) if n == study.moving else cand
            assert experiments.cells(fidelity.variant_experiment(experiments.load_experiment(n), study.plain, v))


JOINT_STUDY = """\
scored: [search-stationary, containment]
joint_scored: [containment, search-stationary]
joint_reps: 2
seed: 3
plain: {robot.motion.heading_noise_rad_per_sqrt_s: 0.0}
limits: {containment: {max: 0.75}, search-stationary: {max: 3.0}}
joint:
  - {group: current, label: straight, set: {}}
  - {group: sensor noise, label: quiet, set: {sound_model.sigma: 0.0}}
  - {group: sweep geometry, label: lanes, set: {nest.sweep_lane_spacing_m: 18.0}}
"""


def test_the_joint_study_writes_each_candidate_and_resumes_without_rerunning(tmp_path):
    study = tmp_path / "study.yaml"
    study.write_text(JOINT_STUDY)
    out = tmp_path / "out"
    res = _script("--study", study, "--out", out, "--joint", "--only", "quiet")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (out / "joint").iterdir()) == ["quiet.json"]
    quiet = (out / "joint" / "quiet.json").read_text()
    res = _script("--study", study, "--out", out, "--joint")
    assert res.returncode == 0, res.stderr
    assert "quiet:" not in res.stdout and "straight:" in res.stdout  # the finished one is skipped
    assert (out / "joint" / "quiet.json").read_text() == quiet
    # Lanes do not reach a stationary nest: that candidate's runs are the straight one's, not run again.
    lanes = json.loads((out / "joint" / "lanes.json").read_text())
    straight = json.loads((out / "joint" / "straight.json").read_text())
    assert {r.get("same_runs_as") for r in lanes["results"].values()} == {"straight"}
    assert lanes["results"] == {n: {**r, "same_runs_as": "straight"} for n, r in straight["results"].items()}
    data = json.loads((out / "joint.json").read_text())
    assert list(data["candidates"]) == ["straight", "quiet", "lanes"] and data["best"] in data["candidates"]
    worst = {k: v["verdict"]["worst"] for k, v in data["candidates"].items()}
    assert data["best"] == min(worst, key=worst.get)
    md = (out / "joint.md").read_text()
    assert "| sensor noise | quiet |" in md and "## containment, straight" in md
    assert (out / "fidelity-joint.png").stat().st_size > 0
    # The same label with other keys is an error, not a silent replacement.
    study.write_text(JOINT_STUDY.replace("sigma: 0.0", "sigma: 0.01"))
    res = _script("--study", study, "--out", out, "--joint")
    assert res.returncode == 2 and "other keys" in res.stderr and "Traceback" not in res.stderr
    assert (out / "joint" / "quiet.json").read_text() == quiet


def test_the_reproduction_files_are_one_candidate_of_the_joint_study():
    # The set-up the files use was chosen by the joint study: one of its candidates, set on the plain
    # keys, gives exactly the files' configurations in every table it scores (so its runs are theirs).
    study = fidelity.load_study()
    exps = {n: experiments.load_experiment(n) for n in study.joint_scored}

    def same(cand) -> bool:
        for n, exp in exps.items():
            v = fidelity.for_moving(study, cand) if n == study.moving else cand
            ours = [
                fidelity.run_identity(c.config)
                for c in experiments.cells(fidelity.variant_experiment(exp, study.plain, v))
            ]
            if ours != [fidelity.run_identity(c.config) for c in experiments.cells(exp)]:
                return False
        return True

    assert [c.label for c in study.joint if same(c)] == ["sigma 0.02, lanes 18 m"]
