"""The run's parts from its config: the one floor that reads the schema (``ber_torchrl.config``).

The envs, the learners and the replays take plain arguments; what each key of ``task.*`` and
``algo.*`` means to them is decided here, once, for ``training``, ``evaluation`` and the tests.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import EnvBase

from ber_torchrl.config import (
    AlgoConfig,
    BitFlipTaskConfig,
    RobotConfig,
    ScheduleConfig,
    SnakeTaskConfig,
    TaskConfig,
)
from ber_torchrl.envs.bitflip import BitFlipEnv
from ber_torchrl.envs.physics.params import PneumaticParams
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible
from ber_torchrl.envs.snake import SoftSnakeEnv
from ber_torchrl.learners import Learner, action_space, make_learner
from ber_torchrl.replay.base import Replay
from ber_torchrl.replay.ber_replay import BERReplay, make_backward_replay
from ber_torchrl.replay.forward import ForwardReplay
from ber_torchrl.replay.her import make_her_replay
from ber_torchrl.replay.on_policy import OnPolicyReplay
from ber_torchrl.replay.schedules import Constant, Schedule, make_schedule

# -- the env ------------------------------------------------------------------------


def robot_from_config(robot: RobotConfig) -> PneumaticParams:
    """The robot that ``task.robot`` describes (a mirror of the params, its wiring by name)."""
    names = ("p_m", "b_m", "k_b", "period", "segments_per_section", "length", "density")
    values = {name: getattr(robot, name) for name in (*names, "mu_f", "mu_b", "mu_t", "v_reg")}
    return PneumaticParams(wiring=robot.wiring_table(), **values)


def env_from_config(
    task: TaskConfig,
    batch_size: int,
    seed: int,
    device: str = "cpu",
    epochs: int = 1,
    evaluation: bool = False,
) -> EnvBase:
    """One batched env of ``batch_size`` copies of the task, seeded.

    ``epochs`` is the training length (the random-target curriculum spans it);
    ``evaluation`` draws test targets from the whole task (the snake's whole half ring).
    """
    if isinstance(task, BitFlipTaskConfig):
        return BitFlipEnv(
            task.n_bits, batch_size=batch_size, max_steps=task.max_steps, seed=seed, device=device
        )
    if isinstance(task, SnakeTaskConfig):
        return SoftSnakeEnv(
            batch_size=batch_size,
            task=task.name,
            target=tuple(task.target),
            params=robot_from_config(task.robot),
            dt=task.dt,
            max_steps=task.max_steps,
            w_1=task.w_1,
            w_2=task.w_2,
            success_reward=task.success_reward,
            success_radius=task.success_radius,
            total_epochs=epochs,
            evaluation=evaluation,
            seed=seed,
            physics=task.physics,
            device=device,
        )
    raise NotImplementedError(f"task={task.name} has no env")


# -- the learner --------------------------------------------------------------------

#: The ``algo.*`` keys each learner's factory takes, beyond ``hidden_sizes`` and ``gamma``.
LEARNER_KEYS = {
    "dqn": ("lr", "tau", "eps_start", "eps_end"),
    "ddpg": ("lr", "actor_lr", "tau", "noise_sigma"),
    "td3": ("lr", "actor_lr", "tau", "noise_sigma", "policy_delay"),
    "sac": ("lr", "actor_lr", "tau"),
    "ppo": (),
}


def learner_arguments(algo: AlgoConfig, base: str, epochs: int) -> dict[str, Any]:
    """The keyword arguments of ``base``'s factory from ``algo``; ``epochs`` (the run's
    length) bounds DQN's ε annealing, and PPO's own keys are ``algo.ppo``'s."""
    arguments: dict[str, Any] = {"hidden_sizes": list(algo.hidden_sizes), "gamma": algo.gamma}
    arguments |= {key: getattr(algo, key) for key in LEARNER_KEYS[base]}
    if base == "dqn":
        arguments["eps_decay_epochs"] = max(1, min(algo.eps_decay_epochs, epochs))
    if base == "ppo":
        ppo = algo.ppo
        arguments |= {
            "lr": ppo.lr,
            "clip_epsilon": ppo.clip_epsilon,
            "entropy_coef": ppo.entropy_coef,
            "gae_lambda": ppo.gae_lambda,
        }
    return arguments


def learner_from_config(env: EnvBase, algo: AlgoConfig, epochs: int) -> Learner:
    """The learner ``algo.base`` names for ``env`` (``auto``: by the env's action space)."""
    base = algo.resolved_base(action_space(env))
    return make_learner(env, base, algo.compile, **learner_arguments(algo, base, epochs))


# -- the replay ---------------------------------------------------------------------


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


def replay_from_config(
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
    schedule = schedule_from_config(ber.schedule)
    trial_schedule = schedule if ber.p_trial is None else Constant(ber.p_trial)
    if not ber.backward_trials:
        trial_schedule = Constant(0.0)
    backward = make_backward_replay(
        env, algo.buffer_size, cut_at_goal=ber.cut_at_goal, exact_action=ber.back_step == "exact"
    )
    return BERReplay(
        forward,
        backward,
        schedule if ber.backward_draws else Constant(0.0),
        trial_schedule=trial_schedule,
        episodes_per_epoch=env.batch_size.numel(),
        count=ber.schedule.count,
        generator=torch.Generator().manual_seed(seed),
        batch_size=algo.batch_size,
    )
