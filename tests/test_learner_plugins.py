"""Learners and replays as plug-ins: an algo names both by ``_target_``, each learner's own
settings are its own node, and runs saved with them flat and the replay by name still load."""

import dataclasses

import pytest
from omegaconf import OmegaConf

from ber_torchrl.build import learner_from_config
from ber_torchrl.checkpoint import learner_settings
from ber_torchrl.config import AlgoConfig, TD3Config
from ber_torchrl.envs import BitFlipEnv
from ber_torchrl.saved_config import load_run_config, run_identity, saved_identity
from tests.conftest import make_config
from tests.fakes import PointEnv

#: The state entries a branch took from its own config before learners declared their own.
FORMER_SETTINGS = (
    "gamma",
    "eps_init",
    "eps_end",
    "sigma_init",
    "sigma_end",
    "sigma",
    "mean",
    "std",
)


@pytest.mark.parametrize(
    "algo, learner, replay",
    [
        ("dqn", "learners.dqn.make_dqn", {"_target_": "ber_torchrl.build_replays.uniform"}),
        (
            "td3",
            "learners.actor_critic.make_td3",
            {"_target_": "ber_torchrl.build_replays.uniform"},
        ),
        ("ppo", "learners.ppo.make_ppo", {"_target_": "ber_torchrl.build_replays.on_policy"}),
        ("her", "learners.actor_critic.make_ddpg", {"_target_": "ber_torchrl.build_replays.her"}),
        (
            "ber_her",
            "learners.actor_critic.make_ddpg",
            {"_target_": "ber_torchrl.build_replays.ber", "relabel": True},
        ),
    ],
)
def test_each_algo_names_its_learner_and_its_replay_by_target(algo, learner, replay):
    task = "bitflip" if algo == "dqn" else "random_target"
    config = make_config(f"algo={algo}", f"task={task}")
    settings = config.algo.learner_settings(config.task.action_space)
    assert settings["_target_"] == f"ber_torchrl.{learner}"
    assert config.algo.replay == replay


def test_a_learners_own_key_reaches_it():
    algo = AlgoConfig(name="td3", base="td3", hidden_sizes=[8], td3=TD3Config(policy_delay=3))
    assert learner_from_config(PointEnv((2,)), algo, 10).policy_delay == 3


@pytest.mark.parametrize("base", ["dqn", "ddpg", "td3", "sac", "ppo"])
def test_the_settings_a_learner_declares_are_those_a_branch_took_before(base):
    env = BitFlipEnv(3, batch_size=(2,)) if base == "dqn" else PointEnv((2,))
    replay = {"_target_": "ber_torchrl.build_replays.on_policy"} if base == "ppo" else None
    algo = AlgoConfig(
        name=base, base=base, hidden_sizes=[8], **({"replay": replay} if replay else {})
    )
    learner = learner_from_config(env, algo, 10)
    declared = learner_settings(learner)["tensors"]
    former = learner_settings(dataclasses.replace(learner, settings=FORMER_SETTINGS))["tensors"]
    assert declared.keys() == former.keys()


def _saved_before_plug_ins(config) -> dict:
    """``config`` as runs wrote it before: the learners' keys flat, the replay by name."""
    saved = OmegaConf.to_container(OmegaConf.structured(config))
    algo = saved["algo"]
    for name in ("dqn", "ddpg", "td3", "sac", "learner"):
        algo.pop(name)
    algo["ppo"].pop("_target_")
    algo |= {"eps_start": 1.0, "eps_end": 0.1, "eps_decay_epochs": 300, "actor_lr": 1e-4}
    algo |= {"noise_sigma": 0.3, "policy_delay": 3, "replay": "ber_her"}
    return saved


def test_a_run_saved_with_flat_learner_keys_loads_with_each_under_its_learners(tmp_path):
    saved = _saved_before_plug_ins(make_config("algo=ber_her", "task=random_target"))
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    algo = load_run_config(tmp_path).algo
    assert (algo.dqn.eps_end, algo.ddpg.noise_sigma, algo.td3.noise_sigma) == (0.1, 0.3, 0.3)
    assert (algo.td3.policy_delay, algo.sac.actor_lr, algo.ddpg.actor_lr) == (3, 1e-4, 1e-4)
    assert algo.replay == {"_target_": "ber_torchrl.build_replays.ber", "relabel": True}


def test_a_checkpoints_identity_from_before_plug_ins_matches_its_run(tmp_path):
    saved = _saved_before_plug_ins(make_config("algo=ber_her", "task=random_target"))
    (tmp_path / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    identity = {key: saved[key] for key in run_identity(make_config("algo=ber"))}
    assert saved_identity(identity) == run_identity(load_run_config(tmp_path))
