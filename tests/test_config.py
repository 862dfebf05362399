"""Config errors fail at start-up with a message naming the key, before any work."""

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from ber_torchrl.config import ConfigError
from ber_torchrl.envs.physics.params import PneumaticParams
from ber_torchrl.saved_config import load_run_config

ROOT = Path(__file__).resolve().parents[1]
SNAKE = ("algo=ddpg", "task=fixed_target")


def _train(*overrides: str, run_dir: Path | str = "/tmp/ber_torchrl_cfg_test"):
    return subprocess.run(
        [sys.executable, "train.py", *overrides, f"hydra.run.dir={run_dir}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_defaults_compose_to_dqn_on_the_8_bit_game(config_factory):
    config = config_factory()
    assert (config.algo.name, config.task.name, config.task.n_bits) == ("dqn", "bitflip", 8)


def test_ber_distil_is_algo_ber_that_distils_at_half_success(config_factory):
    ber, distil = (config_factory(f"algo={a}", "task=random_target") for a in ("ber", "ber_distil"))
    assert (ber.algo.ber.distil_at, distil.algo.ber.distil_at) == (None, 0.5)
    assert dataclasses.replace(distil.algo.ber, distil_at=None) == ber.algo.ber
    assert distil.algo.name == "ber_distil" and distil.algo.replay == ber.algo.replay


def test_ber_handoff_is_ber_distil_whose_backward_trials_end_at_the_gate(config_factory):
    distil, handoff = (
        config_factory(f"algo={a}", "task=random_target") for a in ("ber_distil", "ber_handoff")
    )
    assert (distil.algo.ber.distil_trials, handoff.algo.ber.distil_trials) == (False, True)
    assert dataclasses.replace(handoff.algo.ber, distil_trials=False) == distil.algo.ber
    assert handoff.algo.name == "ber_handoff"


def test_ber_her_handoff_is_ber_her_handing_off_at_half_success(config_factory):
    ber_her, handoff = (
        config_factory(f"algo={a}", "task=random_target") for a in ("ber_her", "ber_her_handoff")
    )
    assert (handoff.algo.ber.distil_at, handoff.algo.ber.distil_trials) == (0.5, True)
    changed = dataclasses.replace(handoff.algo.ber, distil_at=None, distil_trials=False)
    assert changed == ber_her.algo.ber and handoff.algo.replay == ber_her.algo.replay


def test_ber_td3_is_algo_ber_with_td3_as_its_learner(config_factory):
    ber, ber_td3 = (config_factory(f"algo={a}", "task=random_target") for a in ("ber", "ber_td3"))
    assert (ber_td3.algo.name, ber_td3.algo.base) == ("ber_td3", "td3")
    assert ber_td3.algo.replay == ber.algo.replay and ber_td3.algo.ber == ber.algo.ber
    assert ber_td3.algo.td3.policy_delay == 2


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
        ("algo.ber.distil_at=1.5", "algo.ber.distil_at"),
        ("algo.ber.distil_trials=true", "algo.ber.distil_trials"),
        ("algo.her.ratio=-0.1", "algo.her.ratio"),
        ("algo.ber.schedule.horizon=-5", "algo.ber.schedule.horizon"),
        ("algo.base=ddpg", "algo.base"),
        # the catalogue of issue 15: values that crashed later or were silently accepted
        ((*SNAKE, "task.dt=10"), "task.dt"),
        ((*SNAKE, "task.dt=0.03"), "task.dt"),
        ((*SNAKE, "task.dt=0.5"), "task.dt"),
        ((*SNAKE, "task.target=[nan,0]"), "task.target"),
        (("algo=ddpg", "task=random_target", "task.target=[1,1]"), "task.target"),
        ("rerun.episode_every=0", "rerun.episode_every"),
        ("rerun.episode_every=-5", "rerun.episode_every"),
        (("algo=her", "algo.her.strategy=bogus"), "algo.her.strategy"),
        (("algo=ber", "algo.ber.schedule.rate=-1"), "algo.ber.schedule.rate"),
        (("algo=ber", "algo.ber.backward_rows=some"), "algo.ber.backward_rows"),
        ("device=bogus", "device"),
        ("seed=99999999999", "seed"),
        ("+epoch=5", "epoch: not a config key (did you mean epochs?)"),
        ("+algo.foo=1", "algo.foo"),
        ("algo.warmup_epochs=-1", "algo.warmup_epochs"),
        ("algo.dqn.eps_decay_epochs=-10", "algo.dqn.eps_decay_epochs"),
        ("algo.td3.policy_delay=0", "algo.td3.policy_delay"),
        ("algo.ddpg.noise_sigma=-1", "algo.ddpg.noise_sigma"),
        ("snapshot_epochs=[-5]", "snapshot_epochs"),
        ("algo.buffer_size=1", "algo.buffer_size"),
        ("algo.hidden_sizes=[]", "algo.hidden_sizes"),
        (("algo=ppo", "task=fixed_target", "algo.ppo.clip_epsilon=-1"), "algo.ppo.clip_epsilon"),
        ("checkpoint_minutes=0", "checkpoint_minutes"),
        ("progress_seconds=-1", "progress_seconds"),
        ("logger=tensorbord", "logger: no logger 'tensorbord' (did you mean tensorboard?)"),
        ("logger=[csv,csv]", "logger: each logger once"),
        ("wandb.mode=bogus", "wandb.mode"),
    ],
)
def test_bad_values_raise_an_error_naming_the_key(config_factory, override, key):
    overrides = (override,) if isinstance(override, str) else override
    with pytest.raises(ConfigError, match="^" + re.escape(key)):
        config_factory(*overrides)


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
    robot = PneumaticParams.from_values(config.task.env_arguments()["params"])
    assert robot.wiring[:4] == ((1, 3), (2, 4), (3, 1), (4, 2))


def test_a_device_this_machine_lacks_is_refused(config_factory):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(ConfigError, match="^device: 'cuda' is not available"):
        config_factory("device=cuda")


@pytest.mark.parametrize(
    "overrides",
    [
        ("epochs=0",),
        ("+epoch=5",),
        (*SNAKE, "task.dt=0.03"),
        ("rerun.episode_every=0",),
        ("logger=tensorbord",),
    ],
)
def test_bad_value_creates_no_directory(tmp_path, overrides):
    run_dir = tmp_path / "run"
    result = _train(*overrides, run_dir=run_dir)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert not run_dir.exists()


@pytest.mark.parametrize("blocker", ["read-only directory", "file"])
def test_unwritable_output_directory_is_refused_before_any_work(tmp_path, blocker):
    parent = tmp_path / "parent"
    if blocker == "file":
        parent.write_text("")
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only directories")
        parent.mkdir(mode=0o500)
    result = _train("epochs=1", run_dir=parent / "run")
    assert result.returncode == 2 and result.stderr.startswith("error: hydra.run.dir:")
    assert "cannot be made" in result.stderr


def test_help_names_the_main_keys_and_examples_but_no_internal_groups():
    result = subprocess.run(
        [sys.executable, "train.py", "--help"], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0
    assert "resume=<run dir>" in result.stdout and "Examples:" in result.stdout
    assert "schema" not in result.stdout and "tuning" not in result.stdout


def test_saved_config_has_no_defaults_list(tmp_path):
    assert _train("epochs=1", "task.n_bits=2", "eval_episodes=0", run_dir=tmp_path).returncode == 0
    assert not (tmp_path / "config.yaml").read_text().startswith("defaults")


@pytest.mark.parametrize(
    "task, meant",
    [("bitflip", "step"), ("fixed_target", "exponential"), ("random_target", "exponential")],
)
def test_a_saved_paper_schedule_loads_as_the_schedule_it_meant_for_the_task(
    tmp_path, config_factory, task, meant
):
    saved = OmegaConf.structured(config_factory("algo=ber", f"task={task}"))
    saved.algo.ber.schedule.name = "paper"  # what runs wrote before the choice moved to conf/
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    assert load_run_config(tmp_path).algo.ber.schedule.name == meant


def _saved_with_the_old_name_of_backward_draws(config) -> dict:
    saved = OmegaConf.to_container(OmegaConf.structured(config))
    saved["algo"]["ber"].pop("backward_draws")
    saved["algo"]["ber"]["backward_replay"] = False  # its name until R_b's draws were renamed
    return saved


def test_a_saved_backward_replay_key_loads_as_backward_draws(tmp_path, config_factory):
    saved = _saved_with_the_old_name_of_backward_draws(config_factory("algo=ber"))
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    assert load_run_config(tmp_path).algo.ber.backward_draws is False


def test_a_run_saved_before_backward_rows_loads_as_stepping_every_row(tmp_path, config_factory):
    saved = OmegaConf.to_container(OmegaConf.structured(config_factory("algo=ber")))
    assert saved["algo"]["ber"].pop("backward_rows") == "drawn"  # a new run's
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    assert load_run_config(tmp_path).algo.ber.backward_rows == "all"  # the trials it ran


def test_a_checkpoints_identity_with_the_old_key_matches_the_run_it_was_saved_by(config_factory):
    from ber_torchrl.saved_config import run_identity, saved_identity

    config = config_factory("algo=ber", "algo.ber.backward_draws=false")
    saved = _saved_with_the_old_name_of_backward_draws(config)
    identity = {key: saved[key] for key in run_identity(config)}
    assert saved_identity(identity) == run_identity(config)


def test_a_runs_identity_is_its_config_less_one_list_of_resumable_keys(config_factory):
    from dataclasses import fields

    from ber_torchrl.config import Config
    from ber_torchrl.saved_config import LAUNCH_KEYS, RESUMABLE_KEYS, run_identity

    identity = run_identity(config_factory("algo=ber"))
    assert set(identity) == {
        "algo",
        "task",
        "seed",
        "schedule_epochs",
        "branch",
        "branch_epoch",
        "branch_seed",
    }
    names = {field.name for field in fields(Config)}
    top = {key for key in RESUMABLE_KEYS if "." not in key}
    assert set(identity) | top | set(LAUNCH_KEYS) == names
    assert not set(identity) & top
    assert "fast" not in identity["algo"]  # algo.fast: resumable inside its section
