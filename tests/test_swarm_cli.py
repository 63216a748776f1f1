"""``reproduce``, ``swarm`` and ``design`` from the command line: files written, keys, errors."""

from __future__ import annotations

import json
import textwrap

import pytest

from robot_runtime.swarm import experiments
from tests.support import run_cli

CONTAINMENT = """\
name: tiny-containment
report: containment
reps: 3
base:
  swarm: {duration_s: 30, distances_m: [2, 3, 4]}
axes:
  - name: dc
    key: control.work_area_radius_m
    values: [2, 3]
paper:
  mean: [[1.0, null], [2.0, 3.0], [3.0, 4.0]]
"""

SEARCH = """\
name: tiny-search
report: search
reps: 3
times_s: [10, 20]
base:
  swarm:
    duration_s: 20
    distances_m: [3]
    targets: {count: 20, area: circle, radius_m: 3}
axes:
  - name: case
    values:
      - {value: Bounded, set: {world.walls.kind: circle, world.walls.radius_m: 3, control.multiplier_M: 1,
                               control.divisor_D: 1}}
      - {value: "d_c = 2", set: {control.work_area_radius_m: 2}}
paper:
  Bounded: [5.0, 8.0]
"""


def test_every_shipped_experiment_file_loads():
    for name in experiments.EXPERIMENT_NAMES:
        exp = experiments.load_experiment(name)
        assert experiments.cells(exp)


def test_reproduce_writes_json_markdown_and_figures(tmp_path):
    (tmp_path / "c.yaml").write_text(CONTAINMENT)
    (tmp_path / "s.yaml").write_text(SEARCH)
    out = tmp_path / "out"
    for f in ("c.yaml", "s.yaml"):
        res = run_cli("reproduce", str(tmp_path / f), "--reps", "3", "--seed", "2", "--out", str(out))
        assert res.returncode == 0, res.stderr
    c_dir, s_dir = out / "tiny-containment" / "seed-2", out / "tiny-search" / "seed-2"
    c = json.loads((c_dir / "tiny-containment.json").read_text())
    assert c["dc"] == [2.0, 3.0] and c["dr"] == [2.0, 3.0, 4.0]
    assert c["mean"][0][1] is None and c["ci95"][0][1] is None  # d_r = 2 < d_c = 3
    assert all(v is not None for v in c["mean"][1]) and len(c["mean"]) == 3
    assert 0 <= c["mean"][0][0] <= c["mean"][2][0] <= 10
    md = (c_dir / "tiny-containment.md").read_text()
    assert "/ 1.0 /" in md and "Largest difference from the paper" in md
    s = json.loads((s_dir / "tiny-search.json").read_text())
    assert s["case"] == ["Bounded", "d_c = 2"] and s["t_s"] == [10.0, 20.0]
    assert len(s["mean"]) == 2 and len(s["ci95"][0]) == 2 and s["mean"][0][0] <= s["mean"][0][1]
    assert "Bounded (paper)" in (s_dir / "tiny-search.md").read_text()
    for png in (
        s_dir / "tiny-search-found.png",
        s_dir / "tiny-search-snapshots.png",
        c_dir / "tiny-containment-snapshots.png",
    ):
        assert png.read_bytes()[:4] == b"\x89PNG"
    # Same seed, same numbers.
    again = run_cli(
        "reproduce", str(tmp_path / "c.yaml"), "--reps", "3", "--seed", "2", "--out", str(tmp_path / "again")
    )
    assert again.returncode == 0
    assert (
        json.loads((tmp_path / "again" / "tiny-containment" / "seed-2" / "tiny-containment.json").read_text())["mean"]
        == c["mean"]
    )


@pytest.mark.parametrize(
    "body, message",
    [
        ("name: x\nreport: containment\nbase: {swarm: {robot: 3}}\naxes: []\n", "did you mean 'robots'"),
        ("name: x\nreport: containment\nbase: {control: {multiplier_m: 3}}\naxes: []\n", "did you mean 'multiplier_M'"),
        ("name: x\nreport: tables\n", "choose one of"),
        (
            "name: x\nreport: containment\nbase: {swarm: {duration_s: 10}}\naxes: [{name: dc, values: [1]}]\n",
            "no 'key'",
        ),
        ("name: x\nreport: search\nbase: {swarm: {duration_s: 10}}\n", "times_s"),
        ("name: [x\n", "invalid YAML"),
    ],
)
def test_bad_experiment_file_exits_2_with_a_clear_message(tmp_path, body, message):
    path = tmp_path / "bad.yaml"
    path.write_text(body)
    res = run_cli("reproduce", str(path), "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    assert message in res.stderr and "Traceback" not in res.stderr


def test_unknown_experiment_name_exits_2():
    res = run_cli("reproduce", "containmant")
    assert res.returncode == 2 and "known experiments" in res.stderr


def test_swarm_command_with_overrides(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(
        textwrap.dedent("""\
        swarm:
          duration_s: 20
          distances_m: [2, 5]
          targets: {count: 10, radius_m: 3}
        """)
    )
    res = run_cli(
        "swarm",
        "--config",
        str(cfg),
        "--reps",
        "4",
        "--set",
        "control.multiplier_M=6",
        "--set",
        "swarm.robots=3",
        "--out",
        str(tmp_path),
    )
    assert res.returncode == 0, res.stderr
    assert "4 runs of 3 robots" in res.stdout and "targets found" in res.stdout
    data = json.loads((tmp_path / "swarm.json").read_text())
    assert data["within"]["dr"] == [2.0, 5.0] and max(data["within"]["mean"]) <= 3
    bad = run_cli("swarm", "--config", str(cfg), "--set", "control.multiplier_M=0.5")
    assert bad.returncode == 2 and "control.multiplier_M" in bad.stderr
    old = run_cli("swarm", "--config", str(cfg), "--set", "control.multiplier_m=6")
    assert old.returncode == 2 and "did you mean 'multiplier_M'" in old.stderr


def test_swarm_of_the_robot_a_runtime_config_describes(tmp_path):
    # A robot runtime config (backends, run and all) is a swarm config: same sections, same keys.
    from robot_runtime.app import config as runtime_config
    from robot_runtime.cli.swarm import load_swarm_config
    from robot_runtime.swarm import config as swarm_config

    sim = runtime_config.DEFAULT_CONFIG
    robot = runtime_config.load(sim, ["robot.speed_m_s=0.4", "control.multiplier_M=6", "run.seed=5"])
    cfg, seed = load_swarm_config(str(sim), ["robot.speed_m_s=0.4", "control.multiplier_M=6", "run.seed=5"])
    assert seed == 5
    assert (cfg.robot, cfg.control, cfg.sound_model, cfg.nest, cfg.world) == (
        robot.robot,
        robot.control,
        robot.sound_model,
        robot.nest,
        robot.world,
    )
    assert cfg.controller_params() == robot.controller_params()
    assert cfg.duration_s == robot.run.duration_s and cfg.n_steps == round(robot.run.duration_s * robot.control.rate_hz)
    assert cfg.nest_path().waypoints.tolist() == [list(robot.nest.start_xy_m)]
    # run.seed is the default seed: the command prints exactly what --seed 5 prints.
    args = [
        "swarm",
        "--config",
        str(sim),
        "--reps",
        "3",
        "--set",
        "swarm.robots=4",
        "--set",
        "run.duration_s=30",
        "--set",
        "run.seed=5",
    ]
    res, same = run_cli(*args), run_cli(*args[:-2], "--seed", "5")
    assert res.returncode == 0, res.stderr
    assert "3 runs of 4 robots, 30 s" in res.stdout
    body = [line for line in res.stdout.splitlines() if "d_r =" in line]
    assert body and body == [line for line in same.stdout.splitlines() if "d_r =" in line]
    # swarm.duration_s wins over run.duration_s; a bad runtime key is reported like the runtime does.
    data = runtime_config.read_yaml(sim)
    assert swarm_config.load_config({**data, "swarm": {"duration_s": 12}}).duration_s == 12
    bad = run_cli("swarm", "--config", str(sim), "--set", "nest.motion=circle")
    assert bad.returncode == 2 and "nest.motion" in bad.stderr and "Traceback" not in bad.stderr


def test_design_recommends_and_compares_with_the_paper_rule():
    res = run_cli("design", "--dw", "5", "--reps", "3", "--duration", "60")
    assert res.returncode == 0, res.stderr
    assert "recommended: d_c =" in res.stdout or "no candidate" in res.stdout
    assert "d_c = d_w - 4 = 1 m" in res.stdout


def test_swarm_records_one_run_for_the_viewer(tmp_path):
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    path = tmp_path / "run.rrd"
    res = run_cli(
        "swarm",
        "--reps",
        "3",
        "--set",
        "swarm.duration_s=20",
        "--set",
        "swarm.targets.count=15",
        "--set",
        "swarm.targets.radius_m=3",
        "--record",
        str(path),
        "--record-run",
        "2",
    )
    assert res.returncode == 0, res.stderr
    entities = {c.entity_path.lstrip("/") for c in RrdReader(str(path)).stream().to_chunks()}
    assert {"robots/robot_0/pose", "robots/robot_9/pose", "nest"} <= entities
    assert any(e.startswith("targets") for e in entities)
    bad = run_cli("swarm", "--reps", "3", "--record", str(tmp_path / "x.rrd"), "--record-run", "3")
    assert bad.returncode == 2 and "--record-run" in bad.stderr


ROBOT = """\
robot: {speed_m_s: 0.3, motion: {heading_noise_rad_per_sqrt_s: 0.1}}
control: {turn_mode: rotate, threshold_level: 150}
sound_model: {A0: 120.0, alpha_per_m: 0.2, Ae: 40.0, sigma: 0.05}
swarm: {robots: 4, engine: plain}
"""


def test_design_for_the_users_robot_says_which_set_up_it_assumed(tmp_path):
    from robot_runtime.app.config import read_config_data
    from robot_runtime.swarm import design

    (tmp_path / "robot.yaml").write_text(ROBOT)
    cfg = design.design_config(3.0, 0.0, 20.0, 2.0, 6.0, 100.0, base=read_config_data(tmp_path / "robot.yaml"))
    assert (cfg.robot.speed_m_s, cfg.control.turn_mode, cfg.sound_model.A0, cfg.swarm.robots) == (
        0.3,
        "rotate",
        120.0,
        4,
    )
    assert cfg.work_area_radius_m == 2.0 and cfg.control.multiplier_M == 6.0  # the search's, not the file's A_th
    res = run_cli(
        "design",
        "--dw",
        "3",
        "--duration",
        "20",
        "--reps",
        "2",
        "--config",
        tmp_path / "robot.yaml",
        "--set",
        "swarm.robots=3",
        "--json",
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    found = json.loads(res.stdout)
    assert found["setup"]["robots"] == 3 and found["setup"]["speed_m_s"] == 0.3
    assert found["setup"]["turn_mode"] == "rotate" and found["setup"]["sound_model"]["A0"] == 120.0
    assert not found["setup"]["config"].startswith("/")  # no machine path
    bad = run_cli("design", "--dw", "3", "--config", tmp_path / "robot.yaml", "--set", "robot.speed_m_s=-1")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "speed_m_s" in bad.stderr
