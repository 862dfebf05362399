"""The run's parts from its config: the one floor that reads the schema (``ber_torchrl.config``).

The envs, the learners and the replays take plain arguments; what each key of ``task.*`` and
``algo.*`` means to them is decided here, once, for ``training``, ``evaluation`` and the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from tensordict.nn import TensorDictModuleBase
from torchrl.data import ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import EnvBase

from ber_torchrl.config import AlgoConfig, Config, ConfigError, ScheduleConfig, TaskConfig
from ber_torchrl.envs.protocols import (
    CHECK_ARGUMENTS,
    Curriculum,
    Restep,
    env_factory,
    missing_trainable_members,
)
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible, missing_methods
from ber_torchrl.learners import Learner, action_space, make_learner
from ber_torchrl.replay.base import Replay, lazy_storage
from ber_torchrl.replay.ber_replay import BERReplay, make_backward_replay
from ber_torchrl.replay.forward import ForwardReplay
from ber_torchrl.replay.her import make_her_replay
from ber_torchrl.replay.on_policy import OnPolicyReplay
from ber_torchrl.replay.schedules import Constant, Schedule, make_schedule
from ber_torchrl.runlog.loggers import Loggers, open_loggers
from ber_torchrl.transforms.twin_filter import TwinFilter

# -- the env ------------------------------------------------------------------------

#: The replays that back-step, and so call the env's f.
BER_REPLAYS = ("ber", "ber_her")


def _env_factory(task: TaskConfig) -> tuple[str, Callable[..., EnvBase]]:
    """``task.env._target_`` and what it names, imported."""
    target = task.env_arguments().get("_target_")
    if target is None:
        raise ConfigError(
            "task.env._target_: missing; name the env's class, such as "
            "+task.env._target_=mypkg.MyEnv (docs/own_env.md)"
        )
    try:
        return target, env_factory(target)
    except (ImportError, TypeError) as error:
        raise ConfigError(f"task.env._target_: {error}") from None


def check_env_class(task: TaskConfig, algo: AlgoConfig) -> None:
    """Before any env is built (which can take seconds): the class that ``task.env`` names
    imports and has the contract's methods, f among them if ``algo`` back-steps; else a
    ``ConfigError`` naming the key and the member. A factory function is checked once built."""
    target, factory = _env_factory(task)
    if not isinstance(factory, type):
        return
    missing = missing_methods(factory, back_step=False)
    if missing:
        raise ConfigError(
            f"task.env._target_: {target} lacks {', '.join(missing)} (the env contract: "
            "ber_torchrl/envs/reversible.py, docs/own_env.md)"
        )
    if algo.replay in BER_REPLAYS and missing_methods(factory):
        raise ConfigError(
            f"algo={algo.name}: BER back-steps with the env's f, and {target} "
            "(task.env._target_) has no back_step_action; give it one (docs/own_env.md), "
            "or train it with algo=her or algo=ddpg"
        )
    if _filters_twins(algo) and not issubclass(factory, Restep):
        raise ConfigError(_NO_RESTEP.format(target=target, lacks="has no"))
    check = getattr(factory, CHECK_ARGUMENTS, None)
    if check is not None:
        arguments = {k: v for k, v in task.env_arguments().items() if k != "_target_"}
        try:
            check(**arguments)
        except ValueError as error:
            raise ConfigError(str(error)) from None


def env_from_config(
    task: TaskConfig,
    batch_size: int,
    seed: int,
    device: str = "cpu",
    epochs: int = 1,
    evaluation: bool = False,
) -> EnvBase:
    """One batched env of ``batch_size`` copies of the task, seeded: what ``task.env`` names,
    built as ``envs.protocols`` says. ``epochs`` (the training length, which a curriculum
    spans) and ``evaluation`` (test targets from the whole task) reach a ``Curriculum``."""
    target, factory = _env_factory(task)
    curriculum = isinstance(factory, type) and issubclass(factory, Curriculum)
    extra = {"total_epochs": epochs, "evaluation": evaluation} if curriculum else {}
    try:
        env = instantiate(
            task.env_arguments(),
            batch_size=[batch_size],
            device=device,
            **extra,
            _convert_="all",
            _recursive_=False,
        )
    except InstantiationException as error:
        cause = error.__cause__ or error
        raise ConfigError(f"task.env: building {target} failed ({cause!r})") from error
    env.set_seed(seed)
    missing = missing_trainable_members(env)
    if missing:
        raise ConfigError(
            f"task.env._target_: {target} builds an env without {', '.join(missing)} "
            "(ber_torchrl.envs.protocols.Trainable; docs/own_env.md)"
        )
    try:
        check_reversible(env, back_step=False)
    except TypeError as error:
        raise ConfigError(f"task.env._target_: {error}") from None
    return env


def _filters_twins(algo: AlgoConfig) -> bool:
    return algo.replay in BER_REPLAYS and algo.ber.twin_filter is not None


_NO_RESTEP = (
    "algo.ber.twin_filter: {target} (task.env._target_) {lacks} restep "
    "(ber_torchrl.envs.protocols.Restep), so its twins cannot be re-stepped; give it one "
    "(docs/reversibility.md) or leave the key null"
)


def restep_env_from_config(
    task: TaskConfig, algo: AlgoConfig, seed: int, device: str = "cpu", epochs: int = 1
) -> EnvBase | None:
    """The twin filter's own env (``algo.ber.twin_filter`` set), built as the training env
    is: a re-step moves the env it runs in, so it must not run in the one the trials use.
    None without the filter; a ``ConfigError`` naming the key for an env without a re-step."""
    if not _filters_twins(algo):
        return None
    env = env_from_config(task, task.num_envs, seed, device, epochs=epochs)
    if not isinstance(env, Restep):
        target = task.env_arguments()["_target_"]
        raise ConfigError(_NO_RESTEP.format(target=target, lacks="builds an env without"))
    return env


# -- the learner --------------------------------------------------------------------

#: The ``algo.*`` keys each learner's factory takes, beyond ``hidden_sizes`` and ``gamma``.
LEARNER_KEYS = {
    "dqn": ("lr", "tau", "eps_start", "eps_end", "fast"),
    "ddpg": ("lr", "actor_lr", "tau", "noise_sigma", "fast"),
    "td3": ("lr", "actor_lr", "tau", "noise_sigma", "policy_delay", "fast"),
    "sac": ("lr", "actor_lr", "tau", "fast"),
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
    return TensorDictReplayBuffer(storage=lazy_storage(algo.buffer_size), batch_size=batch_size)


def replay_from_config(
    env: ReversibleEnv,
    algo: AlgoConfig,
    seed: int,
    advantage: TensorDictModuleBase | None = None,
    keys: list | None = None,
    restep_env: EnvBase | None = None,
) -> Replay:
    """R_f alone (``uniform``, ``her``), BER's R_f + R_b (``ber``, ``ber_her``) or PPO's batch
    (``on_policy``, whose ``advantage`` is PPO's GAE: ``learner.advantage``); minibatches of
    ``keys`` only (``learner.in_keys``: what the update reads), or of every entry. With
    ``algo.ber.twin_filter``, R_b's twins are re-stepped in ``restep_env``
    (:func:`restep_env_from_config`), never in ``env``."""
    if algo.replay == "on_policy":
        if advantage is None:
            raise ValueError("the on_policy replay needs the learner's advantage module")
        # The warm-up's epochs add up in the batch (the policy has not moved yet).
        capacity = env.batch_size.numel() * env.max_steps * (algo.warmup_epochs + 1)
        return OnPolicyReplay(advantage, capacity, algo.ppo.minibatch_size, algo.ppo.passes)
    her = algo.replay in ("her", "ber_her")
    if algo.replay in ("uniform", "her"):
        return ForwardReplay(_forward_replay(env, algo, her, algo.batch_size), keys, algo.fast)
    # BER's members get no batch size of their own: each sample asks them for its share.
    forward = _forward_replay(env, algo, her, batch_size=None)
    check_reversible(env)
    ber = algo.ber
    schedule = schedule_from_config(ber.schedule)
    trial_schedule = schedule if ber.p_trial is None else Constant(ber.p_trial)
    if not ber.backward_trials:
        trial_schedule = Constant(0.0)
    twin_filter = None
    if ber.twin_filter is not None:
        if restep_env is None or restep_env is env:
            raise ValueError("algo.ber.twin_filter needs an env of its own (restep_env)")
        twin_filter = TwinFilter(restep_env, ber.twin_filter)
    # S_t's draws, the backward trials' and the twins' future goals: one generator, which
    # the checkpoint keeps
    generator = torch.Generator().manual_seed(seed)
    backward = make_backward_replay(
        env,
        algo.buffer_size,
        cut_at_goal=ber.cut_at_goal,
        twin_filter=twin_filter,
        time_reversal=ber.time_reversal,
        future_share=ber.future_goal_share(),
        twin_generator=generator,
    )
    return BERReplay(
        forward,
        backward,
        schedule if ber.backward_draws else Constant(0.0),
        trial_schedule=trial_schedule,
        episodes_per_epoch=env.batch_size.numel(),
        count=ber.schedule.count,
        generator=generator,
        batch_size=algo.batch_size,
        keys=keys,
        distil_at=ber.distil_at,
        distil_trials=ber.distil_trials,
        fast=algo.fast,
    )


# -- a run's parts ------------------------------------------------------------------


def build_parts(config: Config) -> tuple[Learner, Replay, EnvBase]:
    """The learner, the replay and the env of a run, fresh (torch's generator as it is); with
    ``algo.ber.twin_filter``, R_b's filter re-steps in an env of its own."""
    torch.set_num_threads(config.threads)
    task, algo, seed, device = config.task, config.algo, config.seed, config.device
    env = env_from_config(task, task.num_envs, seed, device, epochs=config.span)
    learner = learner_from_config(env, algo, config.span)
    restep_env = restep_env_from_config(task, algo, seed, device, config.span)
    replay = replay_from_config(env, algo, seed, learner.advantage, learner.in_keys, restep_env)
    return learner, replay, env


def loggers_from_config(
    config: Config, run_dir: Path, run_name: str, run_id: str, start_epoch: int
) -> Loggers | None:
    """TorchRL's loggers that ``logger`` names, for the run ``run_id`` in ``run_dir`` (from
    ``start_epoch`` on when resumed), with ``wandb.*``; None when it names none."""
    if not config.logger:
        return None
    wandb = config.wandb
    return open_loggers(
        config.logger,
        run_dir,
        run_name,
        run_id,
        start_epoch,
        wandb_project=wandb.project,
        wandb_mode_name=wandb.mode,
        hparams=asdict(config),
    )
