"""Configuration loading: shipped files load, bad files exit 2 with one line naming the key.

One loader reads runtime files, swarm files and experiment files, and one reader reads sound-model
files, so the same bad file gets the same message through every command that reads it.
"""

from __future__ import annotations

import pytest

from robot_runtime.app import config
from robot_runtime.cli import main
from robot_runtime.core.errors import ConfigError
from robot_runtime.swarm import config as swarm_config


@pytest.mark.parametrize("name", ["sim.yaml", "turtlebot2.yaml", "nest.yaml"])
def test_shipped_configs_load(repo_root, name):
    cfg = config.load(repo_root / "configs" / name)
    assert cfg.control.dt_s == pytest.approx(0.025)


def test_sim_yaml_is_the_papers_setting(repo_root):
    cfg = config.load(repo_root / "configs" / "sim.yaml")
    assert cfg.work_area_radius_m == 10 and cfg.control.multiplier_M == 10 and cfg.control.divisor_D == 1000
    assert cfg.robot.speed_m_s == 0.605 and cfg.control.turn_mode == "instant"
    assert cfg.world.start_distance_m == (0.5, 3.0)
    assert cfg.threshold_level == pytest.approx(140.5193 * 2.718281828 ** (-1.193) + 48.1824, rel=1e-6)


def test_turtlebot2_uses_a_level_threshold(repo_root):
    cfg = config.load(repo_root / "configs" / "turtlebot2.yaml")
    assert cfg.threshold_level == 180 and cfg.control.multiplier_M == 6
    assert cfg.work_area_radius_m == pytest.approx(0.54, abs=0.01)
    assert cfg.control.turn_mode == "rotate" and cfg.backends.base.name == "kobuki"


BAD = {
    "wrong_type": ("control:\n  multiplier_M: lots\n", "control.multiplier_M", "not a number"),
    "out_of_range": ("robot:\n  speed_m_s: -1\n", "robot.speed_m_s", "out of range"),
    "unknown_key": ("control:\n  multiplier_m: 6\n", "control.multiplier_m", "did you mean 'multiplier_M'"),
    "unknown_section": ("contrl:\n  multiplier_M: 6\n", "contrl", "did you mean 'control'"),
    "invalid_yaml": ("control:\n  multiplier_M: [1, 2\n", "invalid YAML", "line"),
    "unknown_backend": ("backends:\n  base: {backend: kobuky}\n", "backends.base.backend", "did you mean 'kobuki'"),
    "bad_choice": ("control:\n  turn_mode: spin\n", "control.turn_mode", "instant, rotate"),
    "both_thresholds": ("control:\n  work_area_radius_m: 5\n  threshold_level: 180\n", "control", "exactly one"),
    "instant_on_hardware": ("backends:\n  base: {backend: kobuki}\n", "control.turn_mode", "only possible"),
    "threshold_below_ambient": ("control:\n  threshold_level: 10\n", "control.threshold_level", "ambient"),
    "not_a_mapping": ("- 1\n- 2\n", "mapping", "list"),
    "bad_sound_include": ("sound_model: {include: nowhere.yaml}\n", "sound-model file not found", "nowhere"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_messages(tmp_path, case):
    text, key, hint = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        config.load(path)
    message = str(info.value)
    assert key in message and hint in message, message
    assert "\n" not in message


@pytest.mark.parametrize(
    "case", ["wrong_type", "out_of_range", "unknown_key", "invalid_yaml", "unknown_backend", "bad_choice"]
)
def test_bad_config_exits_2_with_one_line(tmp_path, cli, case):
    text, key, _ = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    result = cli("run", "--config", str(path), "--duration", "1")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and str(path) in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def test_missing_file_exits_2(cli, tmp_path):
    result = cli("run", "--config", str(tmp_path / "absent.yaml"))
    assert result.returncode == 2
    assert "configuration file not found" in result.stderr and "absent.yaml" in result.stderr


def test_bad_override_is_validated_like_the_file(cli):
    result = cli("run", "--set", "control.block_size=0", "--duration", "1")
    assert result.returncode == 2 and "control.block_size" in result.stderr and ">= 1" in result.stderr


def test_sound_model_include(tmp_path):
    (tmp_path / "model.yaml").write_text("A0: 100.0\nalpha_per_m: 0.2\nAe: 30.0\nsigma: 0.05\nfit: {r2: 0.99}\n")
    (tmp_path / "robot.yaml").write_text(
        "sound_model: {include: model.yaml, sigma: 0.07}\ncontrol: {work_area_radius_m: 3}\n"
    )
    cfg = config.load(tmp_path / "robot.yaml")
    assert (cfg.sound_model.A0, cfg.sound_model.alpha_per_m, cfg.sound_model.Ae) == (100.0, 0.2, 30.0)
    assert cfg.sound_model.sigma == 0.07  # a key beside include overrides the fitted value
    assert cfg.threshold_level == pytest.approx(100 * 2.718281828459045 ** (-0.6) + 30)


def test_overrides_parse_yaml_values():
    assert config.parse_override("nest.start_xy_m=[1, 2]") == (["nest", "start_xy_m"], [1, 2])
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        config.parse_override("nonsense")


def test_overrides_are_read_as_yaml_with_the_files_message():
    with pytest.raises(ConfigError) as info:
        config.parse_override("control.block_size=[1, 2")
    assert str(info.value).startswith("--set 'control.block_size=[1, 2': invalid YAML: line 1, column")


def stderr_of(capsys, *args: str) -> str:
    """The one stderr line of a command that must refuse its input with exit status 2."""
    capsys.readouterr()
    assert main(list(args)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.strip()


MODEL_FILES = {
    "missing_key": ("A0: 100\nalpha_per_m: 0.1\nAe: 40\n", "required key(s) missing: sigma"),
    "out_of_range": ("A0: -1\nalpha_per_m: 0.1\nAe: 40\nsigma: 0.05\n", "A0: -1.0 is out of range: must be > 0"),
    "unknown_key": ("A0: 100\nalpha: 0.1\nAe: 40\nsigma: 0.05\n", "alpha: unknown key; did you mean 'alpha_per_m'"),
    "invalid_yaml": ("A0: [1\n", "invalid YAML: line 2, column 1"),
    "not_a_mapping": ("- 1\n", "expected a mapping with the keys A0, alpha_per_m, Ae, sigma, got a list"),
    "bad_fit": ("A0: 100\nalpha_per_m: 0.1\nAe: 40\nsigma: 0.05\nfit: 3\n", "fit: expected a mapping"),
    "absent": (None, "sound-model file not found"),
}


@pytest.mark.parametrize("case", sorted(MODEL_FILES))
def test_a_bad_sound_model_file_gets_one_message_from_every_command(tmp_path, capsys, case):
    text, expected = MODEL_FILES[case]
    model = (tmp_path / "model.yaml").resolve()
    if text is not None:
        model.write_text(text)
    robot = tmp_path / "robot.yaml"
    robot.write_text("sound_model: {include: model.yaml}\ncontrol: {work_area_radius_m: 3}\n")
    experiment = tmp_path / "exp.yaml"
    experiment.write_text(
        "name: exp\nreport: containment\naxes: []\n"
        "base: {sound_model: {include: model.yaml}, swarm: {duration_s: 10}}\n"
    )
    messages = {
        "run": stderr_of(capsys, "run", "--config", str(robot)),
        "swarm": stderr_of(capsys, "swarm", "--config", str(robot)),
        "reproduce": stderr_of(capsys, "reproduce", str(experiment), "--out", str(tmp_path / "out")),
        "calibrate": stderr_of(capsys, "calibrate", "threshold", "--model", str(model), "--dc", "3"),
    }
    assert len(set(messages.values())) == 1, messages
    assert messages["run"].startswith(f"robot-runtime: configuration error: {model}: ")
    assert expected in messages["run"]


@pytest.mark.parametrize("case", sorted(set(BAD) - {"invalid_yaml", "not_a_mapping", "bad_sound_include"}))
def test_a_bad_section_gets_one_message_from_every_loader(tmp_path, capsys, case):
    text, key, hint = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    run = stderr_of(capsys, "run", "--config", str(path))
    assert stderr_of(capsys, "swarm", "--config", str(path)) == run
    # The same sections as the base of an experiment: the same key and text, in the experiment file.
    experiment = tmp_path / "exp.yaml"
    indented = "".join(f"  {line}\n" for line in text.splitlines())
    experiment.write_text(f"name: exp\nreport: containment\naxes: []\nbase:\n{indented}")
    reproduced = stderr_of(capsys, "reproduce", str(experiment), "--out", str(tmp_path / "out"))
    assert reproduced.replace(str(experiment), str(path)) == run
    assert key in run and hint in run


def test_unknown_section_lists_every_section_once():
    with pytest.raises(ConfigError) as runtime:
        config.from_mapping({"zzz": {}}, source="x.yaml")
    with pytest.raises(ConfigError) as swarm:
        swarm_config.load_config({"zzz": {}}, source="x.yaml")
    assert str(runtime.value).endswith("sections are robot, control, sound_model, nest, world, run, backends")
    assert str(swarm.value) == str(runtime.value) + ", swarm"


@pytest.mark.parametrize(
    "nest",
    [
        {},
        {"motion": "stationary", "speed_fraction": 0.5},
        {"motion": "line", "speed_fraction": 0.0},
        {"motion": "line", "speed_fraction": 0.25},
    ],
)
@pytest.mark.parametrize("control", [{"work_area_radius_m": 6}, {"threshold_level": 100}])
def test_derived_values_have_one_meaning_for_one_robot_and_for_the_swarm(nest, control):
    data = {"nest": nest, "control": control, "robot": {"speed_m_s": 0.4}}
    robot = config.from_mapping(data)
    swarm = swarm_config.load_config({**data, "swarm": {"duration_s": 10}})
    moving = nest.get("motion", "stationary") != "stationary" and nest.get("speed_fraction", 0) > 0
    assert robot.nest_moving == swarm.nest_moving == moving
    assert robot.nest_speed_m_s == swarm.nest_speed_m_s == (nest["speed_fraction"] * 0.4 if moving else 0.0)
    assert robot.threshold_level == swarm.threshold_level == swarm.controller_params().threshold_level
    assert robot.work_area_radius_m == swarm.work_area_radius_m
    assert robot.threshold_level == pytest.approx(robot.sound_model.level(robot.work_area_radius_m))


def test_one_close_match_rule_for_every_unknown_name():
    from robot_runtime.core.schema import did_you_mean

    assert did_you_mean("contrl", ("robot", "control")) == "; did you mean 'control'?"
    assert did_you_mean("kobki", {"kobuki": 1, "sim": 2}, brackets=True) == " (did you mean 'kobuki'?)"
    assert (
        did_you_mean("xyz", ("robot", "control"), otherwise="sections are robot, control")
        == "; sections are robot, control"
    )
    assert did_you_mean(3, (1.5, "abc")) == "" and did_you_mean("xyz", (), brackets=True) == ""


def test_one_dotted_key_setter_for_overrides_axes_and_variants():
    data = {"control": None, "backends": {"base": "kobuki"}, "run": 3}
    config.set_dotted(data, "control.multiplier_M", 6)  # an empty section is a section
    config.set_dotted(data, "backends.base.port", "/dev/x")  # the shorthand becomes a mapping
    config.set_dotted(data, "nest.motion", "line")
    assert data == {
        "control": {"multiplier_M": 6},
        "backends": {"base": {"backend": "kobuki", "port": "/dev/x"}},
        "run": 3,
        "nest": {"motion": "line"},
    }
    with pytest.raises(ConfigError, match=r"cannot set 'run.seed': 'run' is not a section"):
        config.set_dotted(data, "run.seed", 1)
    with pytest.raises(ConfigError, match=r"--set 'run.seed=1': 'run' is not a section"):
        config.apply_overrides(data, ["run.seed=1"])
