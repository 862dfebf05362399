"""Envs as plug-ins: a task names its env by ``task.env._target_`` (the bit flip and the snake
as any other), a bad one stops the run before any work, and runs saved before still load."""

import pytest
from omegaconf import OmegaConf

from ber_torchrl.build import env_from_config
from ber_torchrl.command_line import check_command_line
from ber_torchrl.config import SNAKE_TASKS, ConfigError
from ber_torchrl.saved_config import load_run_config, run_identity, saved_identity
from tests.cli import ROOT, train_cli
from tests.conftest import make_config

ARCHIVED = sorted(path.parent for path in (ROOT / "docs" / "results").rglob("config.yaml"))
#: A task of one's own, named on the command line (its env: one of tests/fakes.py's).
PLUGIN = ("task=plugin", "task.action_space=discrete")
BAD_PLUGINS = [
    (
        "no_such_module.Env",
        r"^task\.env\._target_: cannot import 'no_such_module\.Env' \(ModuleNotFoundError",
    ),
    ("tests.fakes.WithoutReward", r"^task\.env\._target_: tests\.fakes\.WithoutReward lacks "),
    ("tests.fakes.WithoutBackStep", r"^algo=ber: .*WithoutBackStep .* has no back_step_action"),
]


@pytest.mark.parametrize(
    "task, target",
    [
        ("bitflip", "ber_torchrl.envs.bitflip.BitFlipEnv"),
        ("fixed_target", "ber_torchrl.envs.snake.SoftSnakeEnv"),
        ("random_target", "ber_torchrl.envs.snake.SoftSnakeEnv"),
    ],
)
def test_each_task_of_the_package_names_its_env_by_target(config_factory, task, target):
    assert config_factory("algo=her", f"task={task}").task.env["_target_"] == target


def test_a_plugin_task_builds_the_class_its_target_names_with_its_arguments(config_factory):
    config = config_factory(
        *PLUGIN, "+task.env._target_=ber_torchrl.envs.bitflip.BitFlipEnv", "+task.env.n_bits=3"
    )
    env = env_from_config(config.task, 2, seed=0)
    assert (type(env).__name__, env.n_bits, tuple(env.batch_size)) == ("BitFlipEnv", 3, (2,))


def test_a_task_yaml_of_ones_own_needs_no_defaults_list(tmp_path):
    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "mine.yaml").write_text(
        "name: mine\naction_space: discrete\nenv:\n  _target_: tests.fakes.WithoutBackStep\n"
    )
    config = make_config("task=mine", f"hydra.searchpath=[file://{tmp_path}]")
    assert (type(config.task).__name__, config.task.schema) == ("TaskConfig", "task")


@pytest.mark.parametrize("task, found", [("mine", True), ("bitflip", False)])
def test_a_run_keeps_the_config_dir_its_task_came_from(tmp_path, task, found):
    from hydra import compose, initialize_config_dir

    from ber_torchrl.command_line import with_config_dir
    from ber_torchrl.launch import task_config_dir

    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "mine.yaml").write_text("name: mine\naction_space: discrete\n")
    overrides = with_config_dir([f"task={task}"], str(tmp_path))
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=overrides, return_hydra_config=True)
    assert task_config_dir(cfg.hydra) == (str(tmp_path) if found else None)


def test_config_dir_is_not_a_key_to_give(tmp_path):
    with pytest.raises(ConfigError, match=r"^config_dir: set from where .*--config-dir DIR"):
        check_command_line(["config_dir=elsewhere", f"hydra.run.dir={tmp_path}/run"])


def test_a_misspelt_key_of_a_task_yaml_of_ones_own_is_named(tmp_path):
    (tmp_path / "task").mkdir()
    (tmp_path / "task" / "mine.yaml").write_text("name: mine\naction_space: discrete\nnum_env: 4\n")
    with pytest.raises(ConfigError, match=r"^task\.num_env: not a config key"):
        make_config("task=mine", f"hydra.searchpath=[file://{tmp_path}]")


def test_a_plugin_task_without_its_action_space_is_refused_naming_the_key(config_factory):
    with pytest.raises(ConfigError, match=r"^task\.action_space: has no value"):
        config_factory("task=plugin", "+task.env._target_=tests.fakes.WithoutBackStep")


def test_only_a_curriculum_env_is_given_the_runs_length(config_factory):
    config = config_factory("algo=ddpg", "task=random_target")
    assert env_from_config(config.task, 1, seed=0, epochs=7).total_epochs == 7


# -- the snake's back-step map is its own option ------------------------------------------


def test_task_back_step_reaches_the_snake_env_as_its_option(config_factory):
    config = config_factory("algo=ber", "task=fixed_target", "task.back_step=exact")
    assert config.task.env_arguments()["back_step"] == "exact"


def test_algo_ber_back_step_still_sets_the_snakes_map(config_factory):
    config = config_factory("algo=ber", "task=fixed_target", "algo.ber.back_step=exact")
    assert config.task.back_step == "exact"


def test_a_run_given_algo_ber_back_step_resumes_with_it_given_again(tmp_path):
    from hydra import compose, initialize_config_dir

    from ber_torchrl.launch import resumed_config

    overrides = ["algo=ber", "task=fixed_target", "algo.ber.back_step=exact"]
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(make_config(*overrides)))
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, f"resume={tmp_path}"])
    assert resumed_config(tmp_path, cfg, overrides).task.back_step == "exact"


# -- bad plug-ins stop the run before any work, naming the key ------------------------------


@pytest.mark.parametrize("target, message", BAD_PLUGINS)
def test_a_bad_plugin_is_refused_naming_the_key_and_the_member(tmp_path, target, message):
    with pytest.raises(ConfigError, match=message):
        check_command_line(
            ["algo=ber", *PLUGIN, f"+task.env._target_={target}", f"hydra.run.dir={tmp_path}/run"]
        )


def test_an_env_without_a_back_step_map_is_accepted_for_her(tmp_path):
    target = "+task.env._target_=tests.fakes.WithoutBackStep"
    check_command_line(["algo=her", *PLUGIN, target, f"hydra.run.dir={tmp_path}/run"])


@pytest.mark.parametrize("target, message", BAD_PLUGINS)
def test_train_py_stops_a_bad_plugin_with_one_line_before_any_directory(tmp_path, target, message):
    run_dir = tmp_path / "run"
    result = train_cli(run_dir, "algo=ber", *PLUGIN, f"+task.env._target_={target}")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert result.stderr.startswith("error: ") and not run_dir.exists()


def test_an_env_that_sets_no_rng_is_refused_once_built_naming_it(config_factory):
    config = config_factory(*PLUGIN, "+task.env._target_=tests.fakes.WithoutRng")
    with pytest.raises(ConfigError, match=r"^task\.env\._target_: .*WithoutRng builds an env "):
        env_from_config(config.task, 1, seed=0)


# -- runs saved before envs were plug-ins ---------------------------------------------------


@pytest.mark.slow  # 55 s on 2 loaded cores: out of the fast lane
def test_every_archived_runs_config_loads_naming_its_env():
    """The snake's runs, saved before envs were plug-ins, and the gymnasium tasks' after."""
    assert len(ARCHIVED) > 20
    for run_dir in ARCHIVED:
        task = load_run_config(run_dir).task
        env = "snake.SoftSnakeEnv" if task.name in SNAKE_TASKS else "goal_gym.GoalGymEnv"
        assert task.env["_target_"] == f"ber_torchrl.envs.{env}", run_dir


def test_every_archived_runs_checkpoint_identity_upgrades_to_its_configs():
    for run_dir in ARCHIVED:
        saved = OmegaConf.to_container(OmegaConf.load(run_dir / "config.yaml"))
        assert saved_identity(saved) == run_identity(load_run_config(run_dir)), run_dir


def _saved_before_plug_ins(config, back_step: str) -> dict:
    """``config`` as runs wrote it before: no task schema nor env, f under algo.ber."""
    saved = OmegaConf.to_container(OmegaConf.structured(config))
    for key in ("schema", "env", "back_step"):
        saved["task"].pop(key, None)
    saved["algo"]["ber"]["back_step"] = back_step
    return saved


def test_a_snake_run_saved_with_the_exact_map_loads_with_it_as_the_tasks(tmp_path):
    saved = _saved_before_plug_ins(make_config("algo=ber", "task=fixed_target"), "exact")
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    assert load_run_config(tmp_path).task.back_step == "exact"


def test_a_bitflip_checkpoints_identity_from_before_plug_ins_matches_its_run(tmp_path):
    saved = _saved_before_plug_ins(make_config("algo=ber"), "paper")
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    identity = {key: saved[key] for key in run_identity(make_config("algo=ber"))}
    assert saved_identity(identity) == run_identity(load_run_config(tmp_path))
