"""The run's parts from its config: the one floor that reads the schema (``ber_torchrl.config``).

The envs, the learners and the replays take plain arguments; what each key of ``task.*`` and
``algo.*`` means to them is decided here, once, for ``training``, ``evaluation`` and the tests.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from ber_torchrl.build_replays import back_steps
from ber_torchrl.config import AlgoConfig, Config, ConfigError, TaskConfig
from ber_torchrl.envs.protocols import (
    CHECK_ARGUMENTS,
    Curriculum,
    Restep,
    env_factory,
    missing_trainable_members,
)
from ber_torchrl.envs.reversible import ReversibleEnv, check_reversible, missing_methods
from ber_torchrl.learners import Learner, action_space
from ber_torchrl.replay.base import Replay
from ber_torchrl.runlog.loggers import Loggers, open_loggers

# -- the env ------------------------------------------------------------------------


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
    if back_steps_replay(algo) and missing_methods(factory):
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


def back_steps_replay(algo: AlgoConfig) -> bool:
    """Whether ``algo.replay`` back-steps (``build_replays.back_steps``)."""
    return back_steps(_factory("algo.replay", algo.replay.get("_target_")))


def _filters_twins(algo: AlgoConfig) -> bool:
    return back_steps_replay(algo) and algo.ber.twin_filter is not None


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


# -- the learner and the replay ----------------------------------------------------


def _factory(key: str, target: Any) -> Callable[..., Any]:
    """What ``key``'s ``_target_`` names, imported; a one-line ``ConfigError`` naming the key
    if it does not import or is not a callable."""
    module_name, _, name = str(target).rpartition(".")
    if not isinstance(target, str) or not module_name:
        raise ConfigError(f"{key}._target_: {target!r} is not a dotted path such as mypkg.make_it")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # the module's own import errors too: the user's code
        why = f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
        raise ConfigError(
            f"{key}._target_: cannot import {target!r} ({why.rstrip(': ')})"
        ) from None
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ConfigError(f"{key}._target_: module {module_name!r} has no callable {name!r}")
    return factory


def _factory_and_names(
    key: str, node: dict[str, Any], strict: bool
) -> tuple[Callable[..., Any], set[str] | None]:
    """What ``node``'s ``_target_`` names, and the keywords it takes (None: any). ``strict``: a
    key of ``node`` it does not take stops the run (a typed node's other keys are read
    elsewhere: PPO's batch's)."""
    factory = _factory(key, node.get("_target_"))
    parameters = inspect.signature(factory).parameters.values()
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    names = None if takes_any else {p.name for p in parameters}
    unknown = [] if names is None else [k for k in node if k != "_target_" and k not in names]
    if unknown and strict:
        raise ConfigError(f"{key}.{unknown[0]}: not an argument of {node['_target_']}")
    return factory, names


def check_factories(algo: AlgoConfig) -> None:
    """Before any env is built: ``algo.learner`` (where set) and ``algo.replay`` name what
    imports and takes their keys; else a ``ConfigError`` naming the key."""
    if algo.learner:
        _factory_and_names("algo.learner", algo.learner, strict=True)
    _factory_and_names("algo.replay", algo.replay, strict=True)


def _call(key: str, node: dict[str, Any], offered: dict[str, Any], strict: bool = True) -> Any:
    """``node``'s ``_target_`` called with its own keys and those of ``offered`` that its
    signature names (all, if it takes ``**``)."""
    factory, names = _factory_and_names(key, node, strict)
    given = offered | {k: v for k, v in node.items() if k != "_target_"}
    return factory(**{k: v for k, v in given.items() if names is None or k in names})


def learner_from_config(env: EnvBase, algo: AlgoConfig, epochs: int) -> Learner:
    """The learner ``algo.base`` names for ``env`` (``auto``: by the env's action space), or
    ``algo.learner``, built from its settings and the shared ``algo.*`` keys its factory
    names; ``epochs`` (the run's length) bounds what anneals over the run."""
    own = bool(algo.learner)
    key = "algo.learner" if own else f"algo.{algo.resolved_base(action_space(env))}"
    shared = {"env": env, "hidden_sizes": list(algo.hidden_sizes), "gamma": algo.gamma}
    shared |= {"lr": algo.lr, "tau": algo.tau, "epochs": epochs, "fast": algo.fast}
    learner = _call(key, algo.learner_settings(action_space(env)), shared, strict=own)
    learner.compile = algo.compile
    return learner


def replay_from_config(
    env: ReversibleEnv,
    algo: AlgoConfig,
    seed: int,
    advantage: TensorDictModuleBase | None = None,
    keys: list | None = None,
    restep_env: EnvBase | None = None,
) -> Replay:
    """The replay ``algo.replay._target_`` names (``build_replays``); minibatches of ``keys``
    only (``learner.in_keys``), or of every entry; ``advantage`` is PPO's GAE
    (``learner.advantage``); with ``algo.ber.twin_filter``, R_b's twins are re-stepped in
    ``restep_env`` (:func:`restep_env_from_config`), never in ``env``."""
    offered = {"env": env, "algo": algo, "seed": seed, "advantage": advantage, "keys": keys}
    offered |= {"restep_env": restep_env, "capacity": algo.buffer_size}
    offered |= {"batch_size": algo.batch_size, "fast": algo.fast}
    return _call("algo.replay", algo.replay, offered)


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
