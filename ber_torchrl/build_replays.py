"""The replays that ``algo.replay._target_`` names in ``conf/algo/*.yaml``, from the config.

A replay builder is called with the keyword arguments its signature names, out of
``env``, ``seed``, ``keys`` (``learner.in_keys``: what the update reads), ``fast``
(``algo.fast``: minibatches drawn from the storage), ``advantage``
(PPO's GAE: ``learner.advantage``), ``restep_env`` (the twin filter's env), ``capacity``
(``algo.buffer_size``), ``batch_size`` (``algo.batch_size``) and ``algo`` (the builders
here read ``algo.her``, ``algo.ber`` and ``algo.ppo``), and with ``algo.replay``'s other keys.
It returns a :class:`~ber_torchrl.replay.base.Replay` built from plain arguments. One that
back-steps says so (``back_steps = True``): its env must have f before anything is built.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data import ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import EnvBase

from ber_torchrl.config import AlgoConfig, ScheduleConfig
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible
from ber_torchrl.replay.base import Replay, lazy_storage
from ber_torchrl.replay.ber_replay import BERReplay, make_backward_replay
from ber_torchrl.replay.forward import ForwardReplay
from ber_torchrl.replay.her import make_her_replay
from ber_torchrl.replay.on_policy import OnPolicyReplay
from ber_torchrl.replay.schedules import Constant, Schedule, make_schedule
from ber_torchrl.transforms.twin_filter import TwinFilter


def back_steps(builder: Callable[..., Replay]) -> bool:
    """Whether the replay ``builder`` builds back-steps, and so calls the env's f."""
    return getattr(builder, "back_steps", False)


def uniform(
    capacity: int, batch_size: int, keys: list[NestedKey] | None, fast: bool = True
) -> Replay:
    """R_f alone, sampled uniformly (DQN, DDPG, TD3, SAC)."""
    buffer = TensorDictReplayBuffer(storage=lazy_storage(capacity), batch_size=batch_size)
    return ForwardReplay(buffer, keys, fast)


def her(
    env: ReversibleEnv, algo: AlgoConfig, keys: list[NestedKey] | None, fast: bool = True
) -> Replay:
    """R_f relabelled by HER (``algo.her``)."""
    return ForwardReplay(_her_buffer(env, algo, algo.batch_size), keys, fast)


def on_policy(env: EnvBase, algo: AlgoConfig, advantage: TensorDictModuleBase | None) -> Replay:
    """PPO's batch: each epoch's trials with ``advantage``'s GAE (``algo.ppo``)."""
    if advantage is None:
        raise ValueError("the on_policy replay needs the learner's advantage module")
    # The warm-up's epochs add up in the batch (the policy has not moved yet).
    capacity = env.batch_size.numel() * env.max_steps * (algo.warmup_epochs + 1)
    return OnPolicyReplay(advantage, capacity, algo.ppo.minibatch_size, algo.ppo.passes)


def ber(
    env: ReversibleEnv,
    algo: AlgoConfig,
    seed: int,
    keys: list[NestedKey] | None,
    restep_env: EnvBase | None,
    relabel: bool = False,
    fast: bool = True,
) -> Replay:
    """BER's R_f + R_b (``algo.ber``); ``relabel``: R_f is a HER buffer (``algo.her``). With
    ``algo.ber.twin_filter``, R_b's twins are re-stepped in ``restep_env``, never in ``env``."""
    # BER's members get no batch size of their own: each sample asks them for its share.
    if relabel:
        forward = _her_buffer(env, algo, batch_size=None)
    else:
        forward = TensorDictReplayBuffer(storage=lazy_storage(algo.buffer_size))
    check_reversible(env)
    config = algo.ber
    schedule = schedule_from_config(config.schedule)
    trial_schedule = schedule if config.p_trial is None else Constant(config.p_trial)
    if not config.backward_trials:
        trial_schedule = Constant(0.0)
    twin_filter = None
    if config.twin_filter is not None:
        if restep_env is None or restep_env is env:
            raise ValueError("algo.ber.twin_filter needs an env of its own (restep_env)")
        twin_filter = TwinFilter(restep_env, config.twin_filter)
    # S_t's draws, the backward trials' and the twins' future goals: one generator, which
    # the checkpoint keeps
    generator = torch.Generator().manual_seed(seed)
    backward = make_backward_replay(
        env,
        algo.buffer_size,
        cut_at_goal=config.cut_at_goal,
        twin_filter=twin_filter,
        time_reversal=config.time_reversal,
        future_share=config.future_goal_share(),
        twin_generator=generator,
    )
    return BERReplay(
        forward,
        backward,
        schedule if config.backward_draws else Constant(0.0),
        trial_schedule=trial_schedule,
        episodes_per_epoch=env.batch_size.numel(),
        count=config.schedule.count,
        generator=generator,
        batch_size=algo.batch_size,
        keys=keys,
        distil_at=config.distil_at,
        distil_trials=config.distil_trials,
        fast=fast,
    )


ber.back_steps = True


def schedule_from_config(config: ScheduleConfig) -> Schedule:
    """P_{t,b} from ``algo.ber.schedule``; unset fields keep the schedule's defaults."""
    fields = {
        "exponential": {"p0": config.p0, "rate": config.rate, "horizon": config.horizon},
        "step": {"p0": config.p0, "horizon": config.horizon},
        "constant": {"p": config.p0},
        "linear": {"p0": config.p0, "p_end": config.p_end, "horizon": config.horizon},
    }
    set_fields = {k: v for k, v in fields[config.name].items() if v is not None}
    return make_schedule(config.name, **set_fields)


def _her_buffer(env: ReversibleEnv, algo: AlgoConfig, batch_size: int | None) -> ReplayBuffer:
    return make_her_replay(
        env,
        algo.buffer_size,
        her_ratio=algo.her.ratio,
        strategy=algo.her.strategy,
        batch_size=batch_size,
    )
