"""The reversibility diagnostic: K of Eq. 2 on the twins R_b stores, each re-stepped by the env."""

import math

import pytest
import torch

from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.envs.snake_state import com, heading
from ber_torchrl.replay.transitions import valid_transitions
from ber_torchrl.reversibility import figures, main, random_trials, twin_k, verdict
from ber_torchrl.transforms import BackStep
from ber_torchrl.validation.snake_reversibility import random_episodes


class NextBitFlip(BitFlipEnv):
    """A wrong f: flip the next bit, so that a twin lands two bits from s_t."""

    def back_step_action(self, transition):
        return (transition["action"] + 1) % self.n_bits


def _twins(env, seed=0):
    trajectory = random_trials(env, seed)
    return trajectory, BackStep(env).back_step(trajectory)


def test_the_bit_flip_is_reversible_k_is_zero_on_every_twin():
    env = BitFlipEnv(n_bits=6, batch_size=32, seed=0)
    _, twins = _twins(env)
    k = twin_k(env, twins)
    assert list(k) == ["goal"] and twins.shape[0] > 100
    assert torch.equal(k["goal"], torch.zeros_like(k["goal"]))
    assert verdict(k["goal"]).startswith("reversible:")


def test_k_of_float_rounding_alone_is_reversible():
    # f = -a on a float32 point mass without walls: the twins' K as measured (max 4.5e-6)
    k = torch.tensor([0.0, 0.0, 3.2e-7, 4.5e-6, float("nan")], dtype=torch.float64)
    assert verdict(k).startswith("reversible:")
    assert verdict(torch.full((4,), 0.01, dtype=torch.float64)).startswith("nearly reversible")


def test_a_wrong_back_step_map_gives_k_above_zero():
    env = NextBitFlip(n_bits=6, batch_size=32, seed=0)
    _, twins = _twins(env)
    k = twin_k(env, twins)["goal"]
    torch.testing.assert_close(k, torch.full_like(k, math.sqrt(2)))
    assert verdict(k).startswith("not reversible")


def test_the_re_step_is_the_real_step():
    env = BitFlipEnv(n_bits=5, batch_size=7, seed=1)  # transitions are not a multiple of 7
    trajectory, _ = _twins(env)
    forward = valid_transitions(trajectory)
    assert forward.shape[0] % 7
    assert torch.equal(env.restep(forward), forward["next", "state"])


def test_a_twin_that_does_not_move_has_no_k_and_is_counted_apart():
    env = BitFlipEnv(n_bits=4, batch_size=8, seed=0)
    _, twins = _twins(env)
    twins["next", "state"][0] = twins["state"][0]
    k = twin_k(env, twins)["goal"]
    assert k[0].isnan() and not k[1:].isnan().any()
    f = figures(k)
    assert (f["twins"], f["undefined"], f["median"], f["below_1"]) == (k.numel(), 1, 0.0, 1.0)


def _old_restep(twins):
    """The snake tool's re-step before this module: one env of the twins' batch, reset to
    their stored state, goal and history, stepped once."""
    env = SoftSnakeEnv(batch_size=twins.shape[0])
    td = env.reset(twins.select("state", "desired_goal", "action_history"))
    td["action"] = twins["action"]
    return env.step(td)["next", "state"]


def test_the_snakes_twins_give_the_k_of_the_old_tool():
    trajectory = random_episodes(batch=8, steps=6, seed=0)
    env = SoftSnakeEnv(batch_size=8)
    twins = BackStep(env).back_step(trajectory)
    s_b = env.restep(twins)
    assert twins.shape[0] % 8 and torch.equal(s_b, _old_restep(twins))
    s_from, s_to = twins["state"], twins["next", "state"]

    def pose(s):
        return torch.cat([com(s), 0.5 * env.params.length * heading(s)[..., None]], -1)

    k = twin_k(env, twins)
    for space, view in (("goal", com), ("pose", pose)):
        old = (view(s_b) - view(s_to)).norm(dim=-1) / (view(s_from) - view(s_to)).norm(dim=-1)
        torch.testing.assert_close(k[space], old.double(), rtol=1e-5, atol=0)


def test_the_command_prints_k_and_the_verdict(capsys):
    main(["task=bitflip", "task.n_bits=4", "episodes=8", "seed=3"])
    out = capsys.readouterr().out
    assert "| goal, twins |" in out and "8 random-action episodes of up to 4 steps (seed 3)" in out
    for twins in ("twins", "time-reversed twins"):
        assert f"verdict, {twins}: reversible:" in out


@pytest.mark.parametrize(
    "argv, key",
    [
        (["task=no_such_task"], "task: no option 'no_such_task'"),
        (["episodes=0"], "episodes: must be an integer >= 1"),
        (["epsiodes=3"], "epsiodes: not a config key"),
        (
            [
                "task=plugin",
                "task.action_space=discrete",
                "+task.env._target_=tests.fakes.WithoutBackStep",
            ],
            "task.env._target_: tests.fakes.WithoutBackStep has no back_step_action",
        ),
        (
            [
                "task=plugin",
                "task.action_space=continuous",
                "+task.env._target_=tests.fakes.PointEnv",
            ],
            "task.env._target_: tests.fakes.PointEnv has no restep",
        ),
        (["resume=outputs/a_run"], "resume: not read by this command (it measures K and"),
        (["algo.lr=0.1"], "algo.lr: not read by this command"),
        (["--cfg", "job"], "--cfg: not an option of this command (it takes --config-dir)"),
        (["--config-dir"], "--config-dir: needs a directory"),
        (["--config-dir", "no/such/dir"], "--config-dir: "),
        (["policy="], "policy: must be a run directory, got ''"),
        (["policy=no/such/run"], "policy: no/such/run: not a directory"),
        (["policy=tests", "task.n_bits=4"], "task.n_bits: not read by this command with policy"),
        (["policy=tests", "--config-dir", "conf"], "--config-dir: not read with policy=<run dir>"),
    ],
    ids=[
        "unknown task",
        "episodes",
        "unknown key",
        "no f",
        "no restep",
        "a run's key",
        "a learner's key",
        "another option",
        "config dir without a folder",
        "config dir not a folder",
        "empty policy",
        "policy not a folder",
        "a task key with policy",
        "config dir with policy",
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(capsys, argv, key):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    out, err = capsys.readouterr()
    assert stop.value.code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {key}"), err
