"""Config errors fail at start-up with a message naming the key, before any work."""

import subprocess
import sys

import pytest

from ber_torchrl.config import ConfigError
from ber_torchrl.envs.physics import PneumaticParams

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _train(*overrides: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "train.py", *overrides, "hydra.run.dir=/tmp/ber_torchrl_cfg_test"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_defaults_compose_to_dqn_on_the_8_bit_game(config_factory):
    config = config_factory()
    assert (config.algo.name, config.task.name, config.task.n_bits) == ("dqn", "bitflip", 8)


def test_public_overrides_reach_the_config(config_factory):
    config = config_factory("seed=3", "epochs=7", "task.n_bits=5", "algo=dqn", "task=bitflip")
    assert (config.seed, config.epochs, config.task.n_bits) == (3, 7, 5)


@pytest.mark.parametrize(
    "override, key",
    [
        ("epochs=0", "epochs"),
        ("task.n_bits=0", "task.n_bits"),
        ("seed=-1", "seed"),
        ("algo.ber.p_trial=1.5", "algo.ber.p_trial"),
        ("algo.her.ratio=-0.1", "algo.her.ratio"),
        ("algo.ber.schedule.horizon=-5", "algo.ber.schedule.horizon"),
        ("algo.base=ddpg", "algo.base"),
    ],
)
def test_bad_values_raise_an_error_naming_the_key(config_factory, override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        config_factory(override)


@pytest.mark.parametrize(
    "override, key",
    [
        ("task.robot.wiring=bogus", "task.robot.wiring"),
        ("task.robot.wirings.per_actuator=[[1,5],[1,3]]", "task.robot.wirings.per_actuator"),
        ("+task.robot.wirings.mine=" + str([[1, 1]] * 12).replace(" ", ""), "wirings.mine"),
        ("+task.robot.wirings.mine=" + str([[1, 3]] * 11).replace(" ", ""), "wirings.mine"),
        ("task.robot.k_b=0", "task.robot.k_b"),
        ("task.robot.mu_t=-0.3", "task.robot.mu_t"),
        ("task.robot.segments_per_section=0", "task.robot.segments_per_section"),
        ("task.success_radius=0", "task.success_radius"),
        ("task.w_1=0.15", "task.w_1"),
    ],
)
def test_bad_robot_and_reward_values_raise_an_error_naming_the_key(config_factory, override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        config_factory("task=random_target", "algo=ddpg", override)


def test_a_named_wiring_of_the_config_reaches_the_robot(config_factory):
    config = config_factory("task=random_target", "algo=ddpg", "task.robot.wiring=per_section")
    robot = PneumaticParams.from_config(config.task.robot)
    assert robot.wiring[:4] == ((1, 3), (2, 4), (3, 1), (4, 2))


def test_bad_value_on_the_command_line_is_one_line_without_traceback():
    result = _train("epochs=0")
    assert result.returncode == 2
    assert result.stderr.strip() == "error: epochs: must be >= 1, got 0"


def test_misspelt_key_fails_naming_the_key():
    result = _train("task.nbits=4")
    assert result.returncode != 0
    assert "task.nbits" in result.stderr and "Traceback" not in result.stderr


def test_wrong_type_fails_naming_the_key():
    result = _train("algo.lr=fast")
    assert result.returncode != 0 and "algo.lr" in result.stderr


def test_unknown_algo_lists_the_choices():
    result = _train("algo=nope")
    assert result.returncode != 0
    assert "Available options in 'algo'" in result.stderr and "dqn" in result.stderr


@pytest.mark.parametrize("group", ["algo", "task"])
def test_choices_list_no_schemas(group):
    result = _train(f"{group}=nope")
    choices = result.stderr.split(f"Available options in '{group}':")[1].split("Config search")[0]
    assert choices.split() and not [name for name in choices.split() if "schema" in name]
