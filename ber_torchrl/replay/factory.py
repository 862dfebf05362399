"""Build the replay that ``algo.replay`` names: uniform, HER, BER or BER over HER."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer

from ber_torchrl.config import AlgoConfig, ScheduleConfig
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible
from ber_torchrl.replay.base import Replay
from ber_torchrl.replay.ber_replay import BERReplay, make_backward_replay
from ber_torchrl.replay.forward import ForwardReplay
from ber_torchrl.replay.her import make_her_replay
from ber_torchrl.replay.on_policy import OnPolicyReplay
from ber_torchrl.replay.schedules import Constant, Schedule, make_schedule


def make_p_backward_schedule(config: ScheduleConfig) -> Schedule:
    """P_{t,b} from ``algo.ber.schedule``; unset fields keep the schedule's defaults."""
    fields = {
        "exponential": {"p0": config.p0, "rate": config.rate, "horizon": config.horizon},
        "step": {"p0": config.p0, "horizon": config.horizon},
        "constant": {"p": config.p0},
        "linear": {"p0": config.p0, "p_end": config.p_end, "horizon": config.horizon},
    }
    set_fields = {k: v for k, v in fields[config.name].items() if v is not None}
    return make_schedule(config.name, **set_fields)


def _forward_replay(
    env: ReversibleEnv, algo: AlgoConfig, her: bool, batch_size: int | None
) -> ReplayBuffer:
    if her:
        return make_her_replay(
            env,
            algo.buffer_size,
            her_ratio=algo.her.ratio,
            strategy=algo.her.strategy,
            batch_size=batch_size,
        )
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(algo.buffer_size), batch_size=batch_size
    )


def make_replay(
    env: ReversibleEnv,
    algo: AlgoConfig,
    seed: int,
    advantage: TensorDictModuleBase | None = None,
) -> Replay:
    """R_f alone (``uniform``, ``her``), BER's R_f + R_b (``ber``, ``ber_her``) or PPO's batch
    (``on_policy``, whose ``advantage`` is PPO's GAE: ``learner.advantage``)."""
    if algo.replay == "on_policy":
        if advantage is None:
            raise ValueError("the on_policy replay needs the learner's advantage module")
        # The warm-up's epochs add up in the batch (the policy has not moved yet).
        capacity = env.batch_size.numel() * env.max_steps * (algo.warmup_epochs + 1)
        return OnPolicyReplay(advantage, capacity, algo.ppo.minibatch_size, algo.ppo.passes)
    her = algo.replay in ("her", "ber_her")
    if algo.replay in ("uniform", "her"):
        return ForwardReplay(_forward_replay(env, algo, her, algo.batch_size))
    # BER's members get no batch size of their own: each sample asks them for its share.
    forward = _forward_replay(env, algo, her, batch_size=None)
    check_reversible(env)
    ber = algo.ber
    schedule = make_p_backward_schedule(ber.schedule)
    trial_schedule = schedule if ber.p_trial is None else Constant(ber.p_trial)
    if not ber.backward_trials:
        trial_schedule = Constant(0.0)
    backward = make_backward_replay(
        env, algo.buffer_size, cut_at_goal=ber.cut_at_goal, exact_action=ber.back_step == "exact"
    )
    return BERReplay(
        forward,
        backward,
        schedule if ber.backward_replay else Constant(0.0),
        trial_schedule=trial_schedule,
        episodes_per_epoch=env.batch_size.numel(),
        count=ber.schedule.count,
        generator=torch.Generator().manual_seed(seed),
        batch_size=algo.batch_size,
    )
