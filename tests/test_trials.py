"""Trials: a backward trial steps the rows P_b drew and no other, and stores, and reports, what
stepping the whole batch did (``trials.run_trial``'s ``rows``, ``envs.partial_steps``)."""

import pytest
import torch
from torchrl.envs.utils import ExplorationType, RandomPolicy, set_exploration_type

from ber_torchrl.algorithm import epoch_trials
from ber_torchrl.build import env_from_config, learner_from_config, replay_from_config
from ber_torchrl.config import AlgoConfig, DDPGConfig
from ber_torchrl.envs import BitFlipEnv, snake
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.replay.transitions import MASK_KEY, valid_transitions
from ber_torchrl.trials import run_trial

ROWS = torch.tensor([False, True, True, False, False, True])  # episodes of 2-5 periods


class EveryRowSnake(SoftSnakeEnv):
    """The snake as it was before it honoured TorchRL's partial steps: every row, every step."""

    def _step(self, tensordict):
        return super()._step(tensordict.exclude("_step"))


def _snake(env_class=SoftSnakeEnv):
    """Six snakes 0.1 m from a 0.08 m goal under full exploration noise: the forward episodes
    run to the cap, the backward ones (from the goal to the start) end at 2-30 periods."""
    torch.manual_seed(0)
    env = env_class(batch_size=6, target=(0.0, 0.1), success_radius=0.08, max_steps=30, seed=0)
    config = AlgoConfig(name="ddpg", ddpg=DDPGConfig(noise_sigma=0.5))
    return env, learner_from_config(env, config, 1).explore_policy


def _trials(env_class=SoftSnakeEnv, rows=None):
    """A forward trial, then a backward trial of ``rows`` (None: all of them)."""
    env, policy = _snake(env_class)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        forward = run_trial(env, policy)
        return forward, run_trial(env, policy, env.backward_start(forward[..., 0]), rows)


@pytest.fixture
def robots_simulated(monkeypatch):
    """The robots that the snake's physics integrated over a period, call by call."""
    counts = []
    period = snake.PERIODS["fused"]

    def counted(b_a, *args, **kwargs):
        counts.append(b_a.shape[0])
        return period(b_a, *args, **kwargs)

    monkeypatch.setitem(snake.PERIODS, "fused", counted)
    return counts


def test_the_rows_not_drawn_are_never_simulated(robots_simulated):
    forward, backward = _trials(rows=ROWS)
    lengths = backward[MASK_KEY].sum(-1)
    assert lengths[~ROWS].tolist() == [0, 0, 0] and lengths[ROWS].min() > 0
    assert sum(robots_simulated) == int(forward[MASK_KEY].sum() + lengths.sum())


def test_a_row_that_has_ended_is_not_simulated_and_its_trial_is_unchanged(robots_simulated):
    forward, backward = _trials()
    simulated = sum(robots_simulated) - int(forward[MASK_KEY].sum())
    assert simulated == int(backward[MASK_KEY].sum()) < backward.numel()
    assert (backward == _trials(EveryRowSnake)[1]).all()


@pytest.mark.parametrize("env_class", [SoftSnakeEnv, EveryRowSnake])
def test_the_drawn_rows_store_what_the_whole_batch_stored(env_class):
    whole = _trials(EveryRowSnake)[1]
    whole[MASK_KEY] &= ROWS.unsqueeze(-1)
    drawn = _trials(env_class, ROWS)[1]
    assert drawn.shape[-1] < whole.shape[-1]  # the trial ends with its longest drawn row
    assert (valid_transitions(drawn) == valid_transitions(whole)).all()


def test_a_trial_of_every_row_is_torchrls_rollout():
    torch.manual_seed(0)
    env = BitFlipEnv(3, batch_size=5, seed=0)
    reference = env.rollout(
        env.max_steps,
        RandomPolicy(env.action_spec),
        auto_reset=False,
        tensordict=env.reset(),
        break_when_any_done=False,
        break_when_all_done=True,
    )
    torch.manual_seed(0)
    env = BitFlipEnv(3, batch_size=5, seed=0)
    trajectory = run_trial(env, RandomPolicy(env.action_spec))
    done = reference["next", "done"].squeeze(-1).long()
    assert (trajectory[MASK_KEY] == (done.cumsum(-1) - done == 0)).all()
    assert trajectory.names == reference.names
    assert (trajectory.exclude("collector") == reference).all()
    assert trajectory[MASK_KEY].sum(-1).unique().numel() > 1  # rows ended at several steps


def test_a_row_not_stepped_comes_back_as_it_went_in():
    env, policy = _snake()
    with torch.no_grad():
        given = policy(env.reset())
    given["done"] = ROWS.unsqueeze(-1)  # as a row that has ended: it stays so
    out = env.step(given.clone().set("_step", ~ROWS))["next"]
    kept = out[ROWS].exclude("reward")
    assert (kept == given[ROWS].select(*kept.keys())).all()
    assert (out[ROWS]["reward"] == 0).all() and (out[~ROWS]["step_count"] == 1).all()


def test_an_epochs_figures_and_replays_are_those_of_the_whole_batch(
    config_factory, robots_simulated
):
    overrides = ("task.target=[0,0.1]", "task.success_radius=0.08", "task.max_steps=30")
    config = config_factory("algo=ber", "task=fixed_target", "task.num_envs=6", *overrides)

    def epoch(backward_rows):
        torch.manual_seed(0)
        env = env_from_config(config.task, 6, seed=0)
        learner = learner_from_config(env, config.algo, config.epochs)
        replay = replay_from_config(env, config.algo, seed=0)
        replay.backward_trial_rows = lambda: ROWS
        robots_simulated.clear()
        figures = epoch_trials(env, learner.explore_policy, replay, backward_rows=backward_rows)[1]
        return figures, replay.forward_replay[:], replay.backward_replay[:], sum(robots_simulated)

    (figures, forward, backward, simulated), whole = epoch("drawn"), epoch("all")
    assert figures == whole[0] and figures["backward_trials"] == 3
    assert simulated == figures["env_steps"] < whole[3]
    assert (forward == whole[1]).all() and (backward == whole[2]).all()


def test_goal_gym_steps_only_the_drawn_rows(monkeypatch):
    pytest.importorskip("gymnasium_robotics", reason="needs the robotics extra")
    from ber_torchrl.envs.goal_gym import GoalGymEnv

    maze = {"env_id": "PointMaze_UMaze-v3", "register": "gymnasium_robotics", "max_steps": 4}
    env = GoalGymEnv(batch_size=[3], **maze)
    env.set_seed(0)
    steps = [0, 0, 0]

    def counted(i, step):
        def counted_step(tensordict):
            steps[i] += 1
            return step(tensordict)

        return counted_step

    for i, row in enumerate(env._rows):
        monkeypatch.setattr(row, "step", counted(i, row.step))
    trajectory = run_trial(env, RandomPolicy(env.action_spec), rows=torch.tensor([1, 0, 1]) > 0)
    assert steps == trajectory[MASK_KEY].sum(-1).tolist() == [4, 0, 4]
