"""DQN learns the 4-bit game within a small fixed budget (seed 0)."""

from ber_torchrl.training import train


def test_dqn_solves_the_4_bit_game(tmp_path, config_factory):
    config = config_factory("task.n_bits=4", "epochs=300", "seed=0", "rerun.enabled=false")
    summary = train(config, tmp_path, "learn")
    assert summary["eval_success"] >= 0.9
