"""One epoch of Algorithm 1 (BER), in the paper's order and with its line numbers (which
count every line of the paper's listing, its ``end``s too: line 20, "Repeat line 6 - line
16", runs a trial and stores it).

Given an off-policy learner 𝔸, a probability P_b of a backward trial and a strategy S_t of
drawing minibatches from R_f and R_b, epoch i runs a forward trial from a start s_0 to a
goal g (lines 4-10), stores each real transition in R_f and its back-stepped twin in R_b
(lines 11-16), runs with probability P_b a backward trial from g back to s_0 and stores it
the same way (lines 18-21), then takes N optimisation steps on minibatches that S_t draws
from R_b with probability P_{t,b} and from R_f otherwise (lines 22-25).

BER is the general case: every other algo runs this same epoch with R_b off. A replay
without R_b (``replay.base.Replay``'s defaults) asks for no backward trial, writes no twin
and draws from R_f alone, so DQN, DDPG, TD3 and SAC are Algorithm 1 with P_b = P_{t,b} = 0;
HER is that with an R_f that relabels goals as it samples; PPO's R_f holds only the current
policy's trials, and PPO sets N itself; ``ber_handoff`` sets both probabilities to 0 once
its success gate is reached (``replay.end_epoch``, which the loop calls). The run around
the epochs (resume, branch hand-over, signals, checkpoints, failures, logging) is
``training.py``'s.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ber_torchrl.envs.protocols import Curriculum
from ber_torchrl.episodes import SUCCESSES_COLUMN, success_string
from ber_torchrl.learners import Learner
from ber_torchrl.replay.base import Replay
from ber_torchrl.replay.transitions import MASK_KEY
from ber_torchrl.trials import run_trial, trial_stats


class NumericsError(RuntimeError):
    """A NaN or inf in the run; the message names the epoch and the quantity."""


def run_epoch(
    epoch: int,
    env: EnvBase,
    learner: Learner,
    replay: Replay,
    *,
    warmup_epochs: int,
    updates_per_epoch: int,
    backward_rows: str,
) -> tuple[TensorDictBase, dict[str, float], dict[str, float]]:
    """Epoch ``epoch`` (from 0) of Algorithm 1: its trials (``backward_rows``: see
    :func:`epoch_trials`), then its updates (none in the first ``warmup_epochs``).
    Returns the forward trial, the trials' figures and each loss term's mean."""
    # line 3: epoch i counts from 1; it sets P_{t,b} (S_t) and each episode's P_b
    replay.set_epoch(epoch + 1)
    if isinstance(env, Curriculum):  # and where line 4 samples the goals from
        env.set_epoch(epoch + 1)
    check = partial(_check_finite, epoch, env=env)
    # lines 4-21: the forward trial, then the backward trials P_b draws, all stored
    trajectory, figures = epoch_trials(env, learner.explore_policy, replay, check, backward_rows)
    # lines 22-25: N updates of 𝔸 on minibatches drawn by S_t
    losses = epoch_updates(epoch, learner, replay, warmup_epochs, updates_per_epoch)
    learner.end_epoch()  # the exploration noise's annealing
    return trajectory, figures, losses


def epoch_trials(
    env: EnvBase,
    policy: TensorDictModuleBase,
    replay: Replay,
    check: Callable[[TensorDictBase], None] = lambda trial: None,
    backward_rows: str = "drawn",
) -> tuple[TensorDictBase, dict[str, float | str]]:
    """Lines 4-21, for each of the B episodes of the env's batch side by side: the forward
    trial and the backward trials P_b draws, stored in ``replay``. Returns the forward trial
    and its figures (means over the batch, and each episode's success in episode order:
    ``SUCCESSES_COLUMN``).

    ``backward_rows`` (``algo.ber.backward_rows``): ``drawn`` steps the drawn rows alone
    (``run_trial``'s ``rows``); ``all`` steps the whole batch, as runs saved before the key
    did. The replay stores the drawn rows alone either way. ``check`` sees each trial before
    the replay does (the test for non-finite numbers).
    """
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        # lines 4-10: from a fresh start s_0 towards a goal g, a_t ← π(s_t ⊙ g) until T_end
        forward = run_trial(env, policy)
        check(forward)
        # lines 11-16: each (s_t ⊙ g, a_t, r_t, s_{t+1} ⊙ g) into R_f, and its twin
        # (s_{t+1} ⊙ s_0, ã_t, r_{b,t}, s_t ⊙ s_0) into R_b (``transforms.back_step``)
        replay.extend(forward)
        stats = trial_stats(forward, env)
        figures: dict[str, float | str] = {"env_steps": int(stats["length"].sum())}
        figures.update(replay.epoch_figures())  # here for metrics.csv's column order
        # line 18: a backward trial after each episode with probability P_b (None: no R_b)
        rows = replay.backward_trial_rows()
        if rows is not None:
            figures.update(backward_trials=0, backward_success=float("nan"))
        if rows is not None and rows.any():
            # line 19: s_0, g = g, s_0; line 20: lines 6-16 again, from there
            start = env.backward_start(forward[..., 0])
            backward = run_trial(env, policy, start, rows if backward_rows == "drawn" else None)
            backward[MASK_KEY] &= rows.reshape(*rows.shape, 1).to(backward.device)
            check(backward)
            replay.extend(backward)
            backward_stats = trial_stats(backward)
            figures["env_steps"] += int(backward_stats["length"].sum())
            figures["backward_trials"] = int(rows.sum())
            figures["backward_success"] = backward_stats["success"][rows].mean().item()
        figures.update(replay.epoch_figures())  # again after both trials' writes (twins_dropped)
    figures.update(
        {key: value.float().mean().item() for key, value in stats.items() if key != "length"}
    )
    # row b of the batch is the epoch's episode b + 1: the paper's window needs their order
    figures[SUCCESSES_COLUMN] = success_string(stats["success"].flatten().tolist())
    return forward, figures


def epoch_updates(
    epoch: int, learner: Learner, replay: Replay, warmup_epochs: int, updates_per_epoch: int
) -> dict[str, float]:
    """Lines 22-25: N optimisation steps of 𝔸 (none during warm-up; the replay may set N,
    as PPO's does); each loss term's mean over them."""
    losses: dict[str, list[torch.Tensor]] = {key: [] for key in learner.loss_keys}
    if epoch >= warmup_epochs:
        for _ in range(replay.updates(updates_per_epoch)):
            batch = replay.sample()  # line 23: S_t, each transition from R_b w.p. P_{t,b}
            for key, value in learner.update(batch).items():  # line 24
                losses[key].append(value)
    means = {k: torch.stack(v).mean().item() if v else float("nan") for k, v in losses.items()}
    for key, value in means.items():
        if not np.isfinite(value) and losses[key]:
            raise NumericsError(f"epoch {epoch}: non-finite {key}")
    return means


def _check_finite(epoch: int, trajectory: TensorDictBase, env) -> None:
    mask = trajectory[MASK_KEY]
    for key in (env.observation_key, "action", ("next", env.observation_key), ("next", "reward")):
        if not torch.isfinite(trajectory[key][mask].float()).all():
            raise NumericsError(f"epoch {epoch}: non-finite {key} in a trial")
